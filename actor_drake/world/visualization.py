"""Meshcat: the scene, hydroelastic contact forces, taxels coloured by force, tactile points.

``add_visualization`` adds Drake's ``MeshcatVisualizer`` (illustration geometry:
robot, gripper, table and the transparent object) and ``ContactVisualizer``
(hydroelastic forces and moments), plus :class:`TaxelPublisher`, which draws every
taxel as a small box on its pad and marks the taxels in contact in one of three
colours by force (see :func:`taxel_levels`), and the tactile contact points as they accrue.

Each kind of thing is one layer: a top-level path under Meshcat's ``/drake`` that a
user switches on and off in Meshcat's controls (:data:`LAYERS`). Everything sent is
keyed to simulation time, and only properties that a Meshcat recording can animate are
animated (transforms and visibility), so :func:`record_html` replays it without errors.
:func:`frame_camera` points the camera at the object.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Box, MeshcatVisualizer, MeshcatVisualizerParams, Rgba, Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.meshcat import ContactVisualizer, ContactVisualizerParams
from pydrake.systems.framework import LeafSystem

from actor_drake.tactile.sensor import PadSpec, TactileFrame

#: Meshcat paths of the layers (relative to ``/drake``), by what they show.
LAYERS = {
    "world": "world",                     # robot, gripper, table and object (MeshcatVisualizer)
    "contact_forces": "contact_forces",   # Drake's ContactVisualizer
    "taxels": "taxels",
    "tactile_points": "tactile_points",
    "occupancy_grid": "occupancy_grid",   # planning.visualization
    "reconstruction": "reconstruction",   # pipeline.replay
    "surface": "surface",
    "actions": "actions",                 # one label per action, shown while it runs
}
#: Contact points closer than this are drawn once.
POINT_MERGE_M = 0.002
MAX_DRAWN_POINTS = 3000
_IDLE = np.array([0.6, 0.6, 0.62])
_HOT = np.array([0.95, 0.1, 0.05])
#: Taxels in contact are drawn in one of this many colours, by force.
NUM_FORCE_LEVELS = 3


def taxel_colors(force_n: np.ndarray, full_scale_n: float) -> np.ndarray:
    """RGB per taxel, blending grey to red with the force magnitude (saturating)."""
    level = np.clip(np.asarray(force_n, float) / full_scale_n, 0.0, 1.0)[:, None]
    return (1.0 - level) * _IDLE + level * _HOT


def taxel_levels(force_n: np.ndarray, contact: np.ndarray, full_scale_n: float,
                 num_levels: int = NUM_FORCE_LEVELS) -> np.ndarray:
    """Which marker a taxel shows: 0 when not in contact, else 1 to ``num_levels`` by its
    force as a fraction of ``full_scale_n`` (equal bins, the last one open-ended)."""
    fraction = np.clip(np.asarray(force_n, float) / full_scale_n, 0.0, 1.0)
    level = 1 + np.minimum((fraction * num_levels).astype(int), num_levels - 1)
    return np.where(np.asarray(contact, bool), level, 0)


def level_colors(num_levels: int = NUM_FORCE_LEVELS) -> np.ndarray:
    """RGB of the markers of levels 1 to ``num_levels`` (the top of each force bin)."""
    return taxel_colors(np.arange(1, num_levels + 1) / num_levels, 1.0)


class TaxelPublisher(LeafSystem):
    """Draws the taxels and the accrued tactile points in Meshcat (a periodic publish).

    Inputs: ``tactile_frame`` (from :class:`~actor_drake.tactile.sensor.TactileSensor`)
    and ``body_poses`` (the plant's).

    Every taxel is a grey box on its pad; a taxel in contact also shows a coloured marker
    of its force level (:func:`taxel_levels`). Colours are switched by the markers'
    visibility, which Meshcat recordings replay (an animated ``color`` is not replayed).
    """

    def __init__(self, meshcat, pads: list[PadSpec], *, publish_rate_hz: float = 30.0,
                 full_scale_n: float = 2.0):
        super().__init__()
        self._meshcat = meshcat
        self._pads = tuple(pads)
        self._full_scale_n = full_scale_n
        self._frame_port = self.DeclareAbstractInputPort("tactile_frame",
                                                         AbstractValue.Make(TactileFrame.at_rest()))
        self._poses_port = self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        self.DeclarePeriodicPublishEvent(1.0 / publish_rate_hz, 0.0, self._publish)
        self.DeclareForcedPublishEvent(self._publish)
        colors = level_colors()
        self._marker_paths: list[list[str]] = []  # per taxel, the path of each level's marker
        for pad in self._pads:
            size = 0.8 * pad.layout.pitch_m
            for t, centre in enumerate(pad.layout.taxel_centers_P()):
                base = f"{self.pad_path(pad)}/taxel_{t}"
                meshcat.SetObject(base, Box(size, size, 0.0008), Rgba(*_IDLE, 1.0))
                # Just proud of the pad surface so that it shows.
                meshcat.SetTransform(base, RigidTransform(centre + [0.0, 0.0, 0.0005]))
                markers = []
                for level, rgb in enumerate(colors, start=1):
                    path = f"{self.pad_path(pad)}/contact_{t}/level_{level}"
                    meshcat.SetObject(path, Box(size, size, 0.0012), Rgba(*rgb, 1.0))
                    meshcat.SetTransform(path, RigidTransform(centre + [0.0, 0.0, 0.0009]))
                    meshcat.SetProperty(path, "visible", False, 0.0)
                    markers.append(path)
                self._marker_paths.append(markers)
        self._shown = np.zeros(len(self._marker_paths), dtype=int)
        self._point_keys: set[tuple[int, int, int]] = set()

    @staticmethod
    def pad_path(pad: PadSpec) -> str:
        return f"{LAYERS['taxels']}/{pad.finger}_{pad.layout.name}"

    def _publish(self, context):
        time = context.get_time()
        poses = self._poses_port.Eval(context)
        for pad in self._pads:
            X_WP = poses[pad.body_index] @ pad.X_BP
            self._meshcat.SetTransform(self.pad_path(pad), X_WP, time)
        frame: TactileFrame = self._frame_port.Eval(context)
        if len(frame.forces_P) != len(self._marker_paths):
            return
        levels = taxel_levels(np.linalg.norm(frame.forces_P, axis=1), frame.contact, self._full_scale_n)
        for i in np.flatnonzero(levels != self._shown):  # a few taxels per publish
            if self._shown[i]:
                self._meshcat.SetProperty(self._marker_paths[i][self._shown[i] - 1], "visible", False, time)
            if levels[i]:
                path = self._marker_paths[i][levels[i] - 1]
                # A recorded track holds its first keyframe before it: start hidden at 0.
                self._meshcat.SetProperty(path, "visible", False, 0.0)
                self._meshcat.SetProperty(path, "visible", True, time)
        self._shown = levels
        self._add_points(frame, time)

    def _add_points(self, frame: TactileFrame, time: float):
        points, _ = frame.touched_points_W()
        keys = np.floor(points / POINT_MERGE_M).astype(np.int64)
        for key, point in zip(map(tuple, keys), points):
            if key in self._point_keys or len(self._point_keys) >= MAX_DRAWN_POINTS:
                continue
            path = f"{LAYERS['tactile_points']}/p{len(self._point_keys)}"
            self._point_keys.add(key)
            self._meshcat.SetObject(path, Sphere(0.0015), Rgba(1.0, 0.85, 0.0, 1.0))
            self._meshcat.SetTransform(path, RigidTransform(point))
            # Hidden until it is found, so that a replay shows the points accruing.
            self._meshcat.SetProperty(path, "visible", False, 0.0)
            self._meshcat.SetProperty(path, "visible", True, time)


def camera_pose_for_box(lower_W, upper_W, *, azimuth_deg: float = -50.0, elevation_deg: float = 28.0,
                        distance_per_size: float = 3.5, min_distance_m: float = 0.42) -> tuple[np.ndarray, np.ndarray]:
    """Camera position and target that frame a box (the object's bounds): the target at its
    centre, the camera ``distance_per_size`` times its largest extent away (at least
    ``min_distance_m``), seen from ``azimuth_deg`` about W z (from W x) and ``elevation_deg``
    above the horizon. The default view is from the front right of the object with the UR5
    (behind it, at -x) and the gripper's approach in the picture."""
    lower, upper = np.asarray(lower_W, float), np.asarray(upper_W, float)
    target = (lower + upper) / 2.0
    distance = max(min_distance_m, distance_per_size * float(np.max(upper - lower)))
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    camera = target + distance * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    return camera, target


def frame_camera(meshcat, lower_W, upper_W) -> None:
    """Point Meshcat's camera at a box (see :func:`camera_pose_for_box`); a static replay
    opens with this view."""
    camera, target = camera_pose_for_box(lower_W, upper_W)
    meshcat.SetCameraPose(camera, target)


def add_visualization(builder, world, meshcat) -> list:
    """Add Meshcat visualisers for ``world``; returns the systems added."""
    v = world.scenario.visualization
    period = 1.0 / v.publish_rate_hz
    systems = [MeshcatVisualizer.AddToBuilder(builder, world.scene_graph, meshcat,
                                              MeshcatVisualizerParams(publish_period=period,
                                                                      prefix=LAYERS["world"]))]
    if v.contact_forces:
        params = ContactVisualizerParams()
        params.prefix = LAYERS["contact_forces"]
        params.publish_period = period
        params.newtons_per_meter = 100.0
        systems.append(ContactVisualizer.AddToBuilder(builder, world.plant, meshcat, params))
    if v.taxels and world.sensor is not None:
        publisher = builder.AddSystem(TaxelPublisher(meshcat, world.pads, publish_rate_hz=v.publish_rate_hz,
                                                     full_scale_n=v.taxel_full_scale_n))
        publisher.set_name("taxel_publisher")
        builder.Connect(world.sensor.GetOutputPort("tactile_frame"), publisher.GetInputPort("tactile_frame"))
        builder.Connect(world.plant.get_body_poses_output_port(), publisher.GetInputPort("body_poses"))
        systems.append(publisher)
    return systems


def record_html(meshcat, path: str | Path) -> Path:
    """Publish the recording started with ``meshcat.StartRecording`` and save the
    self-contained HTML replay."""
    meshcat.StopRecording()
    meshcat.PublishRecording()
    from actor_drake.files import write_text

    return write_text(path, meshcat.StaticHtml())
