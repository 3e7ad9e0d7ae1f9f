"""Build the world of a scenario: plant, scene graph, gripper on a rig or the UR5, table,
object, the tactile sensor and (optionally) Meshcat.

``build_world`` adds everything to a ``DiagramBuilder`` and leaves the command inputs
free for whoever drives the robot (the action executor, or the scripted keyframes of
:mod:`actor_drake.world.commands`):

- ``world.robot_desired_state_port()``: the rig's ``[x, y, z, yaw, vx, vy, vz, wyaw]``
  (G's origin in W and its yaw) or the UR5's 6 joint positions and velocities;
- ``world.gripper_desired_state_port()``: ``[q_left, q_right, v_left, v_right]``, each
  finger's position being half the commanded opening.

Both robot and fingers are position-controlled by in-plant PD (solved implicitly, so
stiff gains are stable at 1 ms); gravity is off for the rig, the gripper and the UR5,
which stands for their controllers' gravity compensation. The object is a free body
(mass from its volume and glass density, or ``object.mass_kg``) resting on the table,
so a touch that pushes it shows up as motion; ``object.fixed`` welds it instead.

Contact: the pads are compliant hydroelastic (see
:mod:`actor_drake.world.gripper_model`), the object rigid hydroelastic (its mesh as
is, non-convex allowed), the table a stiff compliant half-space at z = 0 drawn as a
box; the gripper's rigid bodies (housing, finger links) touch by point contact.
Collisions among the gripper's own bodies are filtered out.

Reading the sensor: ``world.sensor`` (a
:class:`~actor_drake.tactile.sensor.TactileSensor`, None when ``sensor.enabled`` is
false) has output ports ``taxel_forces``, ``taxel_signal``, ``contact``,
``contact_points_W``, ``contact_normals_W`` and ``tactile_frame``;
:func:`actor_drake.world.simulation.read_tactile` evaluates the last from a root context.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import (AddCompliantHydroelasticPropertiesForHalfSpace, AddContactMaterial,
                              AddRigidHydroelasticProperties, Box, CollisionFilterDeclaration, GeometryId,
                              GeometrySet, HalfSpace, Mesh, Meshcat, ProximityProperties, SceneGraph)
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import (BodyIndex, FixedOffsetFrame, ModelInstanceIndex, PdControllerGains,
                                    PrismaticJoint, RevoluteJoint, RotationalInertia, SpatialInertia, UnitInertia)
from pydrake.systems.framework import LeafSystem

from actor_drake.tactile.layout import DEFAULT_GRIPPER, FINGERS, PADS
from actor_drake.tactile.sensor import PadSpec, TactileSensor, TactileSensorConfig
from actor_drake.world import gripper_model
from actor_drake.world.scenario import Scenario, start_keyframes, validate
from actor_drake.world.scene_object import SceneObject, make_scene_object

RIG_JOINTS = ("rig_x", "rig_y", "rig_z", "rig_yaw")
RIG_MOUNT_FRAME = "rig_mount"
OBJECT_BODY = "object"
TABLE_RGBA = (0.55, 0.42, 0.3, 1.0)


@dataclass
class World:
    """What :func:`build_world` made (the plant is finalised)."""

    scenario: Scenario
    plant: MultibodyPlant
    scene_graph: SceneGraph
    #: The rig's or the UR5's model instance.
    robot: ModelInstanceIndex
    gripper: ModelInstanceIndex
    #: Body of the gripper frame G, and the finger bodies by finger name.
    gripper_body_index: BodyIndex
    finger_body_indices: dict[str, BodyIndex]
    #: Free object body, or None when the object is welded to the world.
    object_body_index: BodyIndex | None
    object_geometry_id: GeometryId
    table_geometry_id: GeometryId
    scene_object: SceneObject
    pads: list[PadSpec]
    sensor: TactileSensor | None = None
    meshcat: Meshcat | None = None
    visualizers: list[LeafSystem] = field(default_factory=list)

    def robot_desired_state_port(self):
        return self.plant.get_desired_state_input_port(self.robot)

    def gripper_desired_state_port(self):
        return self.plant.get_desired_state_input_port(self.gripper)

    def X_WG(self, plant_context) -> RigidTransform:
        """Pose of the gripper frame G in W."""
        return self.plant.get_body(self.gripper_body_index).EvalPoseInWorld(plant_context)

    def opening_m(self, plant_context) -> float:
        """Current gap between the inner pad surfaces."""
        q = self.plant.GetPositions(plant_context, self.gripper)
        return float(q.sum())

    def object_box_W(self) -> tuple[np.ndarray, np.ndarray]:
        """Corners ``(lower, upper)`` of the object's axis-aligned bounding box in W at its
        default pose."""
        X_WO = self.X_WO(self.plant.CreateDefaultContext())
        vertices = (np.asarray(self.scene_object.mesh.vertices, dtype=float) @ X_WO.rotation().matrix().T
                    + X_WO.translation())
        return vertices.min(axis=0), vertices.max(axis=0)

    def X_WO(self, plant_context) -> RigidTransform:
        """Pose of the object's mesh frame in W."""
        if self.object_body_index is None:
            return _object_pose(self.scenario)
        return self.plant.get_body(self.object_body_index).EvalPoseInWorld(plant_context)


def _object_pose(scenario: Scenario) -> RigidTransform:
    o = scenario.object
    return RigidTransform(RollPitchYaw(np.radians(o.rpy_deg)), np.asarray(o.position_m, float))


#: The table's top is a half-space in two versions. The object meets a stiff compliant
#: one: rigid against the rigid object, Drake would fall back to point contact, which
#: rocks flat-bottomed objects on one point, and a compliant box's few huge tetrahedra
#: would make every object triangle a candidate face at every step, while a half-space
#: only meets the triangles below its plane. The gripper meets a rigid one, so that a
#: pad on the table is hydroelastic too (compliant against compliant half-space is not).
TABLE_HYDROELASTIC_MODULUS_PA = 1.0e7
TABLE_DISSIPATION_S_PER_M = 10.0
#: The half-spaces sit this far below z = 0: Drake's mesh/half-space intersection
#: rejects vertices lying exactly on the plane, as every mesh resting on z = 0 has.
TABLE_PLANE_OFFSET_M = 1e-6


def _rigid_properties(friction: float) -> ProximityProperties:
    props = ProximityProperties()
    AddRigidHydroelasticProperties(props)
    AddContactMaterial(friction=CoulombFriction(friction, friction), properties=props)
    return props


def _add_table(plant: MultibodyPlant, scenario: Scenario):
    """The table's box drawing and its two collision half-spaces (for objects, for the gripper)."""
    t = scenario.table
    size = np.asarray(t.size_m, float)
    X_WT = RigidTransform([t.center_xy_m[0], t.center_xy_m[1], -size[2] / 2.0])
    plant.RegisterVisualGeometry(plant.world_body(), X_WT, Box(*size), "table_visual", np.array(TABLE_RGBA))
    X_WH = RigidTransform([0.0, 0.0, -TABLE_PLANE_OFFSET_M])
    props = ProximityProperties()
    AddCompliantHydroelasticPropertiesForHalfSpace(size[2], TABLE_HYDROELASTIC_MODULUS_PA, props)
    AddContactMaterial(dissipation=TABLE_DISSIPATION_S_PER_M,
                       friction=CoulombFriction(t.friction, t.friction), properties=props)
    for_objects = plant.RegisterCollisionGeometry(plant.world_body(), X_WH, HalfSpace(), "table", props)
    for_gripper = plant.RegisterCollisionGeometry(plant.world_body(), X_WH, HalfSpace(), "table_rigid",
                                                  _rigid_properties(t.friction))
    return for_objects, for_gripper


def _add_object(plant: MultibodyPlant, scenario: Scenario, scene_object: SceneObject):
    o = scenario.object
    shape = Mesh(str(scene_object.obj_path))
    X_WO = _object_pose(scenario)
    if o.fixed:
        body, X_BO = plant.world_body(), X_WO
    else:
        instance = plant.AddModelInstance(OBJECT_BODY)
        inertia = scene_object.inertia_kg_m2
        I = RotationalInertia(inertia[0, 0], inertia[1, 1], inertia[2, 2],
                              inertia[0, 1], inertia[0, 2], inertia[1, 2])
        M = SpatialInertia.MakeFromCentralInertia(scene_object.mass_kg, scene_object.com_m, I)
        body = plant.AddRigidBody(OBJECT_BODY, instance, M)
        plant.SetDefaultFloatingBaseBodyPose(body, X_WO)
        X_BO = RigidTransform()
    plant.RegisterVisualGeometry(body, X_BO, shape, "object_visual", np.asarray(o.rgba, float))
    geometry = plant.RegisterCollisionGeometry(body, X_BO, shape, OBJECT_BODY, _rigid_properties(o.friction))
    return (None if o.fixed else body.index()), geometry


def _add_rig(plant: MultibodyPlant, scenario: Scenario, gripper_base):
    """The gripper on x, y, z prismatic joints and a yaw joint, all PD-driven."""
    r = scenario.rig
    rig = plant.AddModelInstance("rig")
    # Light carriages; with gravity off only their inertia matters.
    carriage = SpatialInertia(0.2, np.zeros(3), UnitInertia.SolidCube(0.05))
    parent = plant.world_frame()
    joints = []
    for name, axis in zip(RIG_JOINTS[:3], np.eye(3)):
        body = plant.AddRigidBody(f"{name}_carriage", rig, carriage)
        joints.append(plant.AddJoint(PrismaticJoint(name, parent, body.body_frame(), axis)))
        parent = body.body_frame()
    # X_WG = T(xyz) RotZ(yaw) R0, so the joint's child frame sits at R0^-1 in G.
    R0 = RotationMatrix(RollPitchYaw(np.radians(r.rpy_deg)))
    mount = plant.AddFrame(FixedOffsetFrame(RIG_MOUNT_FRAME, gripper_base.body_frame(),
                                            RigidTransform(R0.inverse(), np.zeros(3)), rig))
    joints.append(plant.AddJoint(RevoluteJoint(RIG_JOINTS[3], parent, mount, [0.0, 0.0, 1.0])))
    for joint in joints[:3]:
        actuator = plant.AddJointActuator(f"{joint.name()}_drive", joint, r.max_force_n)
        actuator.set_controller_gains(PdControllerGains(p=r.kp_n_per_m, d=r.kd_n_s_per_m))
    actuator = plant.AddJointActuator(f"{RIG_JOINTS[3]}_drive", joints[3], r.max_torque_nm)
    actuator.set_controller_gains(PdControllerGains(p=r.kp_yaw_nm_per_rad, d=r.kd_yaw_nm_s_per_rad))
    # Start where the commands start: the first keyframe, or the home pose that a scenario
    # without keyframes holds (never the joints' zero, which puts G on the table).
    start = start_keyframes(scenario)[0]
    for joint, q in zip(joints, [*start.position_m, start.yaw_rad]):
        joint.set_default_positions([q])
    plant.set_gravity_enabled(rig, False)
    return rig


def _add_ur5(plant: MultibodyPlant, parser: Parser, scenario: Scenario, gripper_base):
    from actor_drake.world.ur5 import UR5_FLANGE_FRAME, UR5_JOINT_NAMES, add_ur5

    ur5 = add_ur5(plant, parser)
    if scenario.ur5.initial_q_rad:
        for name, q in zip(UR5_JOINT_NAMES, scenario.ur5.initial_q_rad):
            plant.GetJointByName(name, ur5).set_default_angle(q)
    plant.WeldFrames(plant.GetFrameByName(UR5_FLANGE_FRAME, ur5), gripper_base.body_frame())
    return ur5


def _add_gripper(plant: MultibodyPlant, parser: Parser, scenario: Scenario):
    g = scenario.gripper
    (gripper,) = parser.AddModels(g.model_sdf or str(gripper_model.MODEL_DIR / gripper_model.SDF_NAME))
    opening = scenario.keyframes[0].opening_m if scenario.keyframes else g.initial_opening_m
    for finger in FINGERS:
        joint = plant.GetJointByName(gripper_model.finger_joint_name(finger), gripper)
        joint.set_default_translation(opening / 2.0)
        actuator = plant.GetJointActuatorByName(gripper_model.finger_joint_name(finger), gripper)
        actuator.set_effort_limit(g.max_grip_force_n)
        actuator.set_controller_gains(PdControllerGains(p=g.kp_n_per_m, d=g.kd_n_s_per_m))
    plant.set_gravity_enabled(gripper, False)
    return gripper


def _pad_specs(plant: MultibodyPlant, scene_graph, gripper) -> list[PadSpec]:
    inspector = scene_graph.model_inspector()
    frames = gripper_model.pad_frames_F(DEFAULT_GRIPPER)
    specs = []
    for finger in FINGERS:
        body = plant.GetBodyByName(gripper_model.finger_body_name(finger), gripper)
        by_name = {inspector.GetName(g).split("::")[-1]: g
                   for g in plant.GetCollisionGeometriesForBody(body)}
        for pad in PADS:
            geometry = by_name[gripper_model.pad_geometry_name(finger, pad.name)]
            X_FP = frames[(finger, pad.name)]
            specs.append(PadSpec(finger=finger, layout=pad, body_index=int(body.index()),
                                 X_BP=RigidTransform(RotationMatrix(X_FP[:3, :3]), X_FP[:3, 3]),
                                 geometry_id=geometry))
    return specs


def build_world(scenario: Scenario, builder, meshcat=None) -> World:
    """Add the scenario's world to ``builder`` (see the module docstring)."""
    validate(scenario)
    scene_object = make_scene_object(scenario.object)
    plant, scene_graph = AddMultibodyPlant(scenario.plant_config, builder)
    parser = Parser(plant)
    gripper = _add_gripper(plant, parser, scenario)
    gripper_base = plant.GetBodyByName("gripper_base", gripper)
    if scenario.robot == "rig":
        robot = _add_rig(plant, scenario, gripper_base)
    else:
        robot = _add_ur5(plant, parser, scenario, gripper_base)
    table, table_rigid = _add_table(plant, scenario)
    object_body, object_geometry = _add_object(plant, scenario, scene_object)
    plant.Finalize()

    # The fingers never touch each other or the housing: pad-on-pad contact would
    # read as touching an object.
    gripper_bodies = [plant.get_body(i) for i in plant.GetBodyIndices(gripper)]
    gripper_geometries = plant.CollectRegisteredGeometries(gripper_bodies)
    filters = scene_graph.collision_filter_manager()
    filters.Apply(CollisionFilterDeclaration().ExcludeWithin(gripper_geometries))
    # Each of the table's two half-spaces serves one side (see TABLE_HYDROELASTIC_MODULUS_PA).
    robot_bodies = [plant.get_body(i) for i in plant.GetBodyIndices(robot)]
    filters.Apply(CollisionFilterDeclaration()
                  .ExcludeBetween(GeometrySet(table), gripper_geometries)
                  .ExcludeBetween(GeometrySet(table), plant.CollectRegisteredGeometries(robot_bodies))
                  .ExcludeBetween(GeometrySet(table_rigid), GeometrySet(object_geometry)))

    pads = _pad_specs(plant, scene_graph, gripper)
    world = World(
        scenario=scenario, plant=plant, scene_graph=scene_graph, robot=robot, gripper=gripper,
        gripper_body_index=gripper_base.index(),
        finger_body_indices={f: plant.GetBodyByName(gripper_model.finger_body_name(f), gripper).index()
                             for f in FINGERS},
        object_body_index=object_body, object_geometry_id=object_geometry,
        table_geometry_id=table, scene_object=scene_object, pads=pads, meshcat=meshcat)

    if scenario.sensor.enabled:
        s = scenario.sensor
        sensor = builder.AddSystem(TactileSensor(pads, TactileSensorConfig(
            update_rate_hz=s.update_rate_hz, baseline_force_n=s.baseline_force_n, tau_f=s.tau_f)))
        sensor.set_name("tactile_sensor")
        builder.Connect(plant.get_contact_results_output_port(), sensor.GetInputPort("contact_results"))
        builder.Connect(plant.get_body_poses_output_port(), sensor.GetInputPort("body_poses"))
        world.sensor = sensor
    if meshcat is not None:
        from actor_drake.world.visualization import add_visualization

        world.visualizers = add_visualization(builder, world, meshcat)
    return world

