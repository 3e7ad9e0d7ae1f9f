"""What the explore job adds to its Meshcat replay besides the simulation's own layers:
the camera framed on the object, a label per action shown while the action runs (its
number as in ``actions.json``, kind, outcome and points), and, from the end of the
episode, the reconstruction and its surface.

The labels are textured quads (a PNG of the text on an OBJ square), because Meshcat
has no text object; they stand above the object and face the initial camera.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from actor_drake.pipeline.results import ActionRecord, ExploreResult
from actor_drake.world.visualization import LAYERS, camera_pose_for_box

#: Label width as a fraction of the camera's distance to the object, and its aspect.
LABEL_WIDTH_PER_DISTANCE = 0.45
LABEL_ASPECT = 8.0
#: Where the label's centre is, per camera distance: above the object's box centre and to
#: the right of it on the screen (away from the arm, which comes from the left).
LABEL_HEIGHT_PER_DISTANCE = 0.36
LABEL_RIGHT_PER_DISTANCE = 0.22


def action_label(record: ActionRecord) -> str:
    """The text shown while an action runs, e.g. ``action 7  touch  contact  +5 pts (26)``."""
    result = record.result
    text = f"action {record.index + 1}  {result.action.kind}  {result.outcome.value}"
    if result.outcome.value != "rejected":
        text += f"  +{len(result.contact_points_W)} pts ({record.num_points})"
    return text


def action_windows(records: list[ActionRecord], end_time_s: float) -> list[tuple[float, float]]:
    """Simulated time span of each action: from its start (its end less its duration) to the
    start of the next one (the end of the episode for the last)."""
    starts = [r.end_time_s - r.result.sim_duration_s for r in records]
    ends = starts[1:] + [end_time_s]
    return [(start, max(start, end)) for start, end in zip(starts, ends)]


def _write_label_mesh(text: str, directory: Path, name: str, width_m: float) -> Path:
    """An OBJ quad in its x-z plane (facing -y), textured with ``text``; returns its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure = plt.figure(figsize=(LABEL_ASPECT, 1.0), dpi=64)
    figure.patch.set_facecolor((0.97, 0.97, 0.95))
    figure.text(0.5, 0.5, text, color=(0.08, 0.08, 0.1), ha="center", va="center", fontsize=21,
                family="monospace")
    figure.savefig(directory / f"{name}.png", facecolor=figure.get_facecolor())
    plt.close(figure)
    (directory / f"{name}.mtl").write_text(f"newmtl label\nKa 1 1 1\nKd 1 1 1\nmap_Kd {name}.png\n")
    w, h = width_m / 2.0, width_m / LABEL_ASPECT / 2.0
    vertices = "\n".join(f"v {x:.6f} 0 {z:.6f}" for x, z in ((-w, -h), (w, -h), (w, h), (-w, h)))
    (directory / f"{name}.obj").write_text(
        f"mtllib {name}.mtl\n{vertices}\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 -1 0\nusemtl label\n"
        "f 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n")
    return directory / f"{name}.obj"


def draw_action_labels(meshcat, records: list[ActionRecord], lower_W, upper_W, end_time_s: float) -> int:
    """One label per action under the ``actions`` layer, visible during the action's window
    (:func:`action_windows`); returns how many were drawn."""
    from pydrake.geometry import Mesh
    from pydrake.math import RigidTransform, RotationMatrix

    if not records:
        return 0
    camera, target = camera_pose_for_box(lower_W, upper_W)
    to_camera = camera - target
    distance = float(np.linalg.norm(to_camera))
    azimuth = float(np.arctan2(to_camera[1], to_camera[0]))
    elevation = float(np.arcsin(to_camera[2] / distance))
    right = np.array([-np.sin(azimuth), np.cos(azimuth), 0.0])  # the screen's right, in W
    # The quad faces -y in its frame: turn it, then tilt it up, to face the camera.
    R_WL = RotationMatrix.MakeZRotation(azimuth + np.pi / 2.0) @ RotationMatrix.MakeXRotation(-elevation)
    X_WL = RigidTransform(R_WL,
                          target + distance * (LABEL_HEIGHT_PER_DISTANCE * np.array([0.0, 0.0, 1.0])
                                               + LABEL_RIGHT_PER_DISTANCE * right))
    windows = action_windows(records, end_time_s)
    with tempfile.TemporaryDirectory() as scratch:
        for record, (start, end) in zip(records, windows):
            name = f"action_{record.index + 1:03d}"
            path = f"{LAYERS['actions']}/{name}"
            mesh = _write_label_mesh(action_label(record), Path(scratch), name,
                                     LABEL_WIDTH_PER_DISTANCE * distance)
            meshcat.SetObject(path, Mesh(str(mesh)))
            meshcat.SetTransform(path, X_WL)
            meshcat.SetProperty(path, "visible", False, 0.0)
            if end > start:
                meshcat.SetProperty(path, "visible", True, start)
                meshcat.SetProperty(path, "visible", False, end)
    return len(records)


def draw_reconstruction(meshcat, result: ExploreResult) -> None:
    """The reconstruction (points) and its surface, shown from the end of the episode."""
    from pydrake.geometry import Rgba
    from pydrake.perception import PointCloud

    if result.reconstruction_W is None:
        return
    cloud = PointCloud(len(result.reconstruction_W))
    cloud.mutable_xyzs()[:] = result.reconstruction_W.T
    paths = [LAYERS["reconstruction"]]
    meshcat.SetObject(paths[0], cloud, point_size=0.004, rgba=Rgba(0.95, 0.45, 0.1, 1.0))
    if result.surface is not None:
        paths.append(LAYERS["surface"])
        meshcat.SetTriangleMesh(paths[1], np.asarray(result.surface.vertices).T,
                                np.asarray(result.surface.faces).T, Rgba(0.95, 0.6, 0.2, 0.5))
    for path in paths:
        meshcat.SetProperty(path, "visible", False, 0.0)
        meshcat.SetProperty(path, "visible", True, result.sim_time_s)
