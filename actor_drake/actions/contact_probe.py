"""ContactProbe: the taxel reading and the unsensed force at a configuration of the robot,
from SceneGraph's contact queries alone (no dynamics, no time step).

Drake's hydroelastic pressure field, and so every taxel's force, contact point and
normal, is fixed by the poses of the pads and of what they touch. The probe holds its
own copy of a scenario's world (the UR5, the 2F-140 with its pads, the table and the
object, which stays where the scenario places it) in a context of its own; :meth:`read` places
the arm and the fingers, asks SceneGraph for the contact surfaces
(``ComputeContactSurfacesWithFallback``) and bins them with the tactile sensor's own code
(:func:`~actor_drake.tactile.sensor.gather_query_faces`,
:func:`~actor_drake.tactile.sensor.taxel_state`,
:func:`~actor_drake.tactile.sensor.frame_from_state`), so a reading is the one
:class:`~actor_drake.tactile.sensor.TactileSensor` makes of the same contact at rest.

What a configuration does not fix is left out: damping (the pads are at rest), friction
(the shear of a static contact depends on its history), and the object's motion (it stays
where the scenario put it). Point contacts (the gripper's rigid links on the object or the
table) carry ``point_stiffness_n_per_m`` times their depth.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from actor_drake.tactile.sensor import (TactileFrame, TactileSensorConfig, frame_from_state, gather_query_faces,
                                        pad_poses_W, taxel_state)
from actor_drake.tactile.taxels import TaxelGrid


@dataclass(frozen=True)
class ProbeReading:
    """What the gripper feels at one configuration."""

    frame: TactileFrame
    #: Sum of the contact force magnitudes on the gripper's parts without taxels (newtons).
    unsensed_force_n: float


def probe_scenario(scenario):
    """A copy of ``scenario`` for the probe: the UR5, no sensor system (the probe bins the
    contacts itself) and no contact-force drawing (it would run the plant's contact solver).
    The object keeps its free body (the replay draws it under the same name), which the
    probe never moves from its pose."""
    probe = copy.deepcopy(scenario)
    probe.robot = "ur5"
    probe.sensor.enabled = False
    probe.visualization.contact_forces = False
    probe.visualization.taxels = False
    return probe


class ContactProbe:
    """See the module docstring. ``meshcat``: the probe's world is drawn there by
    :meth:`publish` (the replay of a quasi-static episode)."""

    def __init__(self, scenario, *, sensor_config: TactileSensorConfig, point_stiffness_n_per_m: float,
                 meshcat=None):
        from pydrake.geometry import CollisionFilterDeclaration, GeometrySet
        from pydrake.systems.framework import DiagramBuilder

        from actor_drake.actions.contact_guard import unsensed_geometry_ids
        from actor_drake.world.builder import build_world

        builder = DiagramBuilder()
        self.world = build_world(probe_scenario(scenario), builder, meshcat)
        self.diagram = builder.Build()
        self.diagram.set_name("contact_probe")
        self._context = self.diagram.CreateDefaultContext()
        plant = self.world.plant
        self._plant = plant
        self._plant_context = plant.GetMyMutableContextFromRoot(self._context)
        # Only the gripper senses or blocks: the arm's links are kept clear of the object
        # by the motion planning, and their contacts would only cost queries; the object's
        # contact with the table (100 to 200 faces) is no reading of the gripper's.
        arm = plant.CollectRegisteredGeometries([plant.get_body(i) for i in plant.GetBodyIndices(self.world.robot)])
        table = GeometrySet(list(plant.GetCollisionGeometriesForBody(plant.world_body())))
        self.world.scene_graph.collision_filter_manager(
            self.world.scene_graph.GetMyMutableContextFromRoot(self._context)).Apply(
            CollisionFilterDeclaration().ExcludeBetween(arm, GeometrySet(self.world.object_geometry_id))
            .ExcludeBetween(table, GeometrySet(self.world.object_geometry_id)))
        self._config = sensor_config
        self._stiffness = float(point_stiffness_n_per_m)
        pads = self.world.pads
        self._grid = TaxelGrid(tuple(pad.layout for pad in pads))
        self._pad_of_geometry = {pad.geometry_id: i for i, pad in enumerate(pads)}
        self._pad_keys = tuple(pad.key for pad in pads)
        self._pad_slices = tuple(self._grid.pad_slice(i) for i in range(len(pads)))
        self._unsensed = unsensed_geometry_ids(plant, self.world.scene_graph, self.world.gripper)
        self._visualized = bool(self.world.visualizers)

    @property
    def plant_context(self):
        """The probe's plant context (the object at its pose; the robot where last placed)."""
        return self._plant_context

    def empty_frame(self, time_s: float = 0.0) -> TactileFrame:
        return TactileFrame.at_rest(self._pad_keys, self._pad_slices, self._grid.num_taxels, time_s)

    def place(self, q_arm: np.ndarray, q_fingers: np.ndarray) -> None:
        """Put the arm at joint angles ``q_arm`` (6) and the fingers at ``q_fingers`` (left,
        right: half an opening each)."""
        self._plant.SetPositions(self._plant_context, self.world.robot, np.asarray(q_arm, float))
        self._plant.SetPositions(self._plant_context, self.world.gripper, np.asarray(q_fingers, float))

    def body_poses(self) -> list:
        """The plant's body poses at the placed configuration."""
        return self._plant.get_body_poses_output_port().Eval(self._plant_context)

    def read(self, q_arm: np.ndarray, q_fingers: np.ndarray, time_s: float = 0.0) -> ProbeReading:
        """The reading at a configuration (see the module docstring)."""
        from pydrake.geometry import HydroelasticContactRepresentation

        self.place(q_arm, q_fingers)
        query = self._plant.get_geometry_query_input_port().Eval(self._plant_context)
        surfaces, pairs = query.ComputeContactSurfacesWithFallback(HydroelasticContactRepresentation.kPolygon)
        faces = gather_query_faces(surfaces, pairs, self._pad_of_geometry, self._stiffness)
        R_WP, p_WP = pad_poses_W(self.body_poses(), self.world.pads) if len(faces[0]) else (None, None)
        state = taxel_state(self._grid, R_WP, p_WP, faces)
        frame = frame_from_state(state, time_s=time_s, pad_keys=self._pad_keys, pad_slices=self._pad_slices,
                                 config=self._config)
        return ProbeReading(frame, self._unsensed_force_n(surfaces, pairs))

    def _unsensed_force_n(self, surfaces, pairs) -> float:
        total = 0.0
        for pair in pairs:
            if pair.id_A in self._unsensed or pair.id_B in self._unsensed:
                total += self._stiffness * float(pair.depth)
        for surface in surfaces:
            if surface.id_M() in self._unsensed or surface.id_N() in self._unsensed:
                faces = gather_query_faces([surface], [], {surface.id_M(): 0, surface.id_N(): 0}, self._stiffness)
                total += float(np.linalg.norm(faces[-1].sum(axis=0)))
        return total

    def publish(self, q_arm: np.ndarray, q_fingers: np.ndarray, time_s: float) -> None:
        """Draw the configuration in Meshcat at ``time_s`` (a frame of the replay)."""
        if not self._visualized:
            return
        self.place(q_arm, q_fingers)
        self._context.SetTime(time_s)
        self.diagram.ForcedPublish(self._context)
