"""Free space without the contact solver: the parts of a transit or a retreat in which no
part of the robot can touch anything are driven kinematically, and the object is held still
while the robot is away from it.

Most of an episode's robot time is free motion (a transit alone is 60 %), and Drake's
discrete step costs the same there as in contact. :class:`FreeSpaceShortcut` advances the
Simulator for the action stack (:meth:`~actor_drake.actions.episode.ActionStack.advance`
calls :meth:`FreeSpaceShortcut.advance`). Before each advance, while a transit or a
retreat runs, it

1. replays the arm's command chain ahead of time, exactly as the Simulator would run it:
   from the chain's ``command_state`` output, :meth:`ArmCommand.step
   <actor_drake.actions.arm_command.ArmCommand.step>` (differential IK and the discrete
   derivative; it does not read the plant) at each of its ticks, fed the pose that the
   executor's ``commanded_motion`` output plans for then;
2. checks every few ticks that the commanded robot would be free there: every robot
   collision geometry (arm links, gripper, pads) at least ``margin_m`` from the object's
   geometry (Drake's signed distance at the object's current pose), none penetrating the
   table or another robot part, and the differential IK on the commanded line;
3. jumps to the last free tick (:meth:`FreeSpaceShortcut._jump`): the command chain set to
   its state as replayed (through :meth:`ArmCommand.set_command_state
   <actor_drake.actions.arm_command.ArmCommand.set_command_state>`), the arm at its
   commanded joint state, the fingers on their ramps and the time forward, so the recorded
   robot time is the real robot's. A transit keeps its last ``transit_tail_s`` on the full
   physics, so that the guarded line starts from the arm's own dynamics (with less, a
   touch's points already differ by a taxel now and then).

The shortcut reads the executor and the command chain only through their outputs
(``commanded_motion``, ``command_state``) and writes no system's state by index. What it
changes in the live context, always between two Simulator advances (Drake's Simulator
lets a context be changed there; a jump re-initialises it without events), is the world's
and the clock, through public APIs: :meth:`~FreeSpaceShortcut._jump` (the command chain
through its own ``set_command_state``, the plant's robot positions and velocities, the
time), :meth:`~FreeSpaceShortcut._hold_still` and :meth:`~FreeSpaceShortcut._release` (a
transient collision filter in the scene graph, the plant's applied-force input and the
object's velocity), and :meth:`~FreeSpaceShortcut._publish_frames` (plant positions and
time for a Meshcat frame, restored before it returns).

Then it advances, holding the object still while every robot geometry stays farther from
it than ``rest_margin_m`` plus what the robot can travel meanwhile (shorter advances as the
robot nears), once the object has settled: its contact with the table (100 to 200 contact
faces, most of a free-motion step's cost) is filtered out in the live context, a force
equal to its weight holds it and its velocity is zero; it is released, onto the same table
contact, as soon as the robot comes nearer. A touch leaves a tall object rocking on its
stiff base for about a second (micrometres at 25 Hz); it is held only after that, since a
rocking object held and released would rock again just as the next touch arrives.

Guarded motions, pinches, settling and the first part of a retreat (while the pads are near
the object) always run on the full hydroelastic step with the object free. With a Meshcat
recording, the skipped motion is published at the visualisers' rate, so the replay shows
it; the object's support force is not drawn while it is held.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from actor_drake.actions.arm_kinematics import to_rigid_transform
from actor_drake.metrics.pose import rotation_angle_rad


#: Farthest point of the gripper from its frame's z axis (the open fingers' tips), metres.
GRIPPER_REACH_M = 0.25


@dataclass(frozen=True)
class FreeSpaceConfig:
    """When free motion is driven kinematically (SI units)."""

    #: Off: every step of the episode runs on the full physics (the reference path).
    enabled: bool = True
    #: Least distance from any robot collision geometry to the object's geometry.
    margin_m: float = 0.01
    #: The last part of a transit that still runs on the full physics.
    transit_tail_s: float = 0.3
    #: A skip shorter than this is not worth its checks.
    min_skip_s: float = 0.1
    #: After a blocked try (the robot still near the object), the next try is this much later.
    retry_s: float = 0.02
    #: Collision checks every this many ticks of the arm's command (4 ms each: at most
    #: 3 mm of tool travel between checks at 250 mm/s, well inside ``margin_m``).
    check_every_ticks: int = 3
    #: The replayed differential IK must stay this close to the commanded line.
    line_tolerance_m: float = 0.002
    #: Skip only while no point of the object has moved more than this since the
    #: previous check (metres): a touch leaves a tall object rocking on its stiff base at
    #: about 25 Hz for a second or so, by up to 0.15 mm per 20 ms at first; one that
    #: slides or tips moves millimetres. The skip pauses that motion, which goes on in the
    #: transit's tail and the next approach. With the soft pads a light cup still drifts
    #: some 0.1 mm per check as the pressed pad lets go: skipping then (at 0.2 mm) left it
    #: 0.08 mm from where the full physics puts it, and the next pinch saw 22 taxels, not 20.
    object_rest_motion_m: float = 2e-5
    #: Hold the object still only once it has settled (moved less than this since the
    #: previous check): holding stops it where it is, so a rocking one would start again
    #: from there when released, just before the next touch.
    object_settled_motion_m: float = 2e-6
    #: Hold the object still while every robot geometry is at least this far from it
    #: (plus how far it can move before the next check).
    rest_margin_m: float = 0.003


def reached_termination(status) -> bool:
    """Whether a Simulator advance (its SimulatorStatus) was ended by the monitor."""
    from pydrake.systems.analysis import SimulatorStatus

    return status.reason() == SimulatorStatus.ReturnReason.kReachedTerminationCondition


class FreeSpaceShortcut:
    """See the module docstring. ``stack`` is the :class:`~actor_drake.actions.episode.ActionStack`;
    advance the Simulator with :meth:`advance`."""

    def __init__(self, stack, config: FreeSpaceConfig = FreeSpaceConfig()):
        self._stack = stack
        self._config = config
        self._arm = stack.arm_command
        self._period_s = self._arm.period_s
        self._plant = stack.world.plant
        self._scratch = None  # root contexts for the collision checks, made on first use
        #: (action_id, phase) -> time before which no skip is tried again.
        self._retry_after: dict = {}
        #: Robot time driven kinematically so far (seconds).
        self.skipped_s = 0.0
        #: Robot time during which the object was held still.
        self.object_held_s = 0.0
        self._hold = None  # (filter id, time held since) while the object is held still
        self._object_pose = None  # at the previous check
        self._object_motion_m = math.inf

    @property
    def config(self) -> FreeSpaceConfig:
        return self._config

    # -- the checks -------------------------------------------------------------------

    def _make_scratch(self, diagram) -> None:
        from pydrake.geometry import CollisionFilterDeclaration, GeometrySet, Role

        world = self._stack.world
        inspector = world.scene_graph.model_inspector()
        robot_bodies = [self._plant.get_body(i) for instance in (world.robot, world.gripper)
                        for i in self._plant.GetBodyIndices(instance)]
        proximity = inspector.GetAllGeometryIds(Role.kProximity)
        robot = {g for body in robot_bodies for g in self._plant.GetCollisionGeometriesForBody(body)}
        self._robot_ids = robot
        vertices = np.asarray(world.scene_object.mesh.vertices, dtype=float)
        self._object_radius_m = float(np.linalg.norm(vertices, axis=1).max())
        self._object_id = world.object_geometry_id
        # Distances: robot against the object only (signed distance to a half-space is
        # not supported, and robot parts are checked for penetration below).
        distance = diagram.CreateDefaultContext()
        others = [g for g in proximity if g not in robot and g != self._object_id]
        world.scene_graph.collision_filter_manager(world.scene_graph.GetMyMutableContextFromRoot(distance)).Apply(
            CollisionFilterDeclaration().ExcludeWithin(GeometrySet(list(robot)))
            .ExcludeBetween(GeometrySet(others), GeometrySet(proximity)))
        penetration = diagram.CreateDefaultContext()
        self._scratch = (distance, penetration)

    def _object_distance(self, q_plant: np.ndarray, within_m: float) -> float:
        """The least distance from a robot geometry at plant positions ``q_plant`` to the
        object, if under ``within_m`` (else infinity)."""
        sg = self._stack.world.scene_graph
        distance = self._scratch[0]
        self._plant.SetPositions(self._plant.GetMyMutableContextFromRoot(distance), q_plant)
        query = sg.get_query_output_port().Eval(sg.GetMyContextFromRoot(distance))
        pairs = query.ComputeSignedDistancePairwiseClosestPoints(within_m)
        return min((pair.distance for pair in pairs), default=math.inf)

    def _free(self, q_plant: np.ndarray) -> bool:
        """Whether the robot at plant positions ``q_plant`` is clear of everything."""
        sg = self._stack.world.scene_graph
        if self._object_distance(q_plant, self._config.margin_m) < self._config.margin_m:
            return False
        penetration = self._scratch[1]
        self._plant.SetPositions(self._plant.GetMyMutableContextFromRoot(penetration), q_plant)
        query = sg.get_query_output_port().Eval(sg.GetMyContextFromRoot(penetration))
        return not any(pair.id_A in self._robot_ids or pair.id_B in self._robot_ids
                       for pair in query.ComputePointPairPenetration())

    # -- the skip ---------------------------------------------------------------------

    def advance(self, simulator, duration_s: float) -> bool:
        """Drive the free part of the current transit or retreat kinematically, if any,
        then advance ``simulator`` by ``duration_s`` of robot time, holding the object
        still while the robot stays away from it (in shorter advances as it nears).
        Returns True if the Simulator's monitor ended the run on the way."""
        root = simulator.get_mutable_context()
        if not self._config.enabled:
            return reached_termination(simulator.AdvanceTo(root.get_time() + duration_s))
        if self._scratch is None:
            self._make_scratch(simulator.get_system())
        if self._stack.world.object_body_index is not None:
            self._note_object_motion(root)
        self._skip(simulator)
        t_end = root.get_time() + duration_s
        while root.get_time() < t_end - 1e-9:
            t = root.get_time()
            if reached_termination(simulator.AdvanceTo(t + self._hold_for(root, t_end - t))):
                return True
        return False

    # -- holding the object still ---------------------------------------------------------

    def _hold_for(self, root, horizon_s: float) -> float:
        """Hold the object still, or release it, for the next part of ``horizon_s``; returns
        how long that decision stands (at most ``horizon_s``, at least a millisecond)."""
        world = self._stack.world
        if world.object_body_index is None:
            return horizon_s
        t = root.get_time()
        speed = self._robot_speed_bound(root, t, t + horizon_s)
        reach = self._config.rest_margin_m + speed * horizon_s
        q = self._plant.GetPositions(self._plant.GetMyContextFromRoot(root))
        distance = self._object_distance(q, reach)
        if self._hold is None:
            if distance >= reach and self._object_motion_m < self._config.object_settled_motion_m:
                self._hold_still(root)
            return horizon_s
        if distance >= reach:
            return horizon_s
        # Near: hold on only as long as the robot cannot reach the margin.
        safe_s = math.floor((distance - self._config.rest_margin_m) / speed / 1e-3) * 1e-3
        if safe_s < 1e-3:
            self._release(root)
            return horizon_s
        return min(safe_s, horizon_s)

    def _robot_speed_bound(self, root, t0_s: float, t1_s: float) -> float:
        """A bound on how fast any robot geometry can move between ``t0_s`` and ``t1_s``:
        twice the commanded tool speed (the arm catching up on its lag), the yaw rate
        times the gripper's reach, and the fingers' speed; the top tool speed if the
        executor may start another motion in between (a phase ends)."""
        from actor_drake.actions.sequencer import Phase

        config = self._stack.kinematics.config
        state = self._commanded_motion(root)
        linear, angular = state.motion.peak_speeds(t0_s, t1_s)
        if state.phase not in (Phase.IDLE, Phase.GUARDED, Phase.CLOSING) and (
                t1_s >= state.motion.end_time_s or t1_s >= state.phase_end_s):
            linear, angular = config.max_speed_m_per_s, config.max_yaw_rate_rad_per_s
        if state.phase in (Phase.IDLE, Phase.DONE):
            linear, angular = config.max_speed_m_per_s, config.max_yaw_rate_rad_per_s
        # A pinch's closing goes on in segments of other speeds once its ramps end.
        fingers = max([ramp.speed_m_per_s for ramp in state.fingers if ramp.end_time_s > t0_s and ramp.q0_m != ramp.q1_m]
                      + [speed for steps in state.closing_plan for _, speed in steps], default=0.0)
        return 2.0 * linear + GRIPPER_REACH_M * angular + fingers + 1e-3

    def _note_object_motion(self, root) -> None:
        """How far a point of the object has moved since the previous check at most: a
        bound from its origin's displacement and its rotation times its extent."""
        X = self._stack.world.X_WO(self._plant.GetMyContextFromRoot(root))
        p, R = X.translation().copy(), X.rotation().matrix().copy()
        if self._object_pose is None:
            self._object_motion_m = math.inf
        else:
            p0, R0 = self._object_pose
            angle = rotation_angle_rad(R0, R)
            self._object_motion_m = float(np.linalg.norm(p - p0)) + angle * self._object_radius_m
        self._object_pose = (p, R)

    def _hold_still(self, root) -> None:
        from pydrake.geometry import CollisionFilterDeclaration, GeometrySet
        from pydrake.multibody.math import SpatialForce
        from pydrake.multibody.plant import ExternallyAppliedSpatialForce

        world = self._stack.world
        plant_context = self._plant.GetMyMutableContextFromRoot(root)
        body = self._plant.get_body(world.object_body_index)
        manager = world.scene_graph.collision_filter_manager(world.scene_graph.GetMyMutableContextFromRoot(root))
        filter_id = manager.ApplyTransient(CollisionFilterDeclaration().ExcludeBetween(
            GeometrySet(world.object_geometry_id), GeometrySet(world.table_geometry_id)))
        weight = ExternallyAppliedSpatialForce()
        weight.body_index = body.index()
        weight.p_BoBq_B = body.CalcCenterOfMassInBodyFrame(plant_context)
        gravity = self._plant.gravity_field().gravity_vector()
        weight.F_Bq_W = SpatialForce(np.zeros(3), -body.get_mass(plant_context) * gravity)
        self._plant.get_applied_spatial_force_input_port().FixValue(plant_context, [weight])
        self._plant.SetVelocities(plant_context, self._object_instance(), np.zeros(6))
        self._hold = (filter_id, root.get_time())

    def _release(self, root) -> None:
        world = self._stack.world
        filter_id, since = self._hold
        manager = world.scene_graph.collision_filter_manager(world.scene_graph.GetMyMutableContextFromRoot(root))
        manager.RemoveDeclaration(filter_id)
        plant_context = self._plant.GetMyMutableContextFromRoot(root)
        self._plant.get_applied_spatial_force_input_port().FixValue(plant_context, [])
        self.object_held_s += root.get_time() - since
        self._hold = None

    def _object_instance(self):
        return self._plant.get_body(self._stack.world.object_body_index).model_instance()

    # -- the skip ---------------------------------------------------------------------

    def _commanded_motion(self, root):
        """The executor's ``commanded_motion`` output (a CommandedMotion)."""
        executor = self._stack.executor
        return executor.GetOutputPort("commanded_motion").Eval(executor.GetMyContextFromRoot(root))

    def _skip(self, simulator) -> float:
        from actor_drake.actions.sequencer import Phase

        root = simulator.get_mutable_context()
        state = self._commanded_motion(root)
        if state.phase not in (Phase.TRANSIT, Phase.RETREAT) or not state.planned:
            return 0.0
        t_now = root.get_time()
        key = (state.action_id, state.phase)
        if t_now < self._retry_after.get(key, -math.inf):
            return 0.0
        if state.phase == Phase.TRANSIT:
            end = max([state.motion.end_time_s, *(ramp.end_time_s for ramp in state.fingers)])
            target = end - self._config.transit_tail_s
        else:
            target = state.motion.end_time_s
        if target - t_now < self._config.min_skip_s or not self._object_at_rest(root):
            return 0.0
        t1, chain = self._replay(root, state, t_now, target)
        if t1 is None or t1 - t_now < self._config.min_skip_s:
            # Blocked near here (a retreat still beside the object): try again a little later.
            self._retry_after[key] = t_now + self._config.retry_s
            return 0.0
        self._publish_frames(root, state, chain, t_now, t1)
        self._jump(simulator, state, chain, t1)
        self.skipped_s += t1 - t_now
        return t1 - t_now

    def _object_at_rest(self, root) -> bool:
        if self._stack.world.object_body_index is None or self._hold is not None:
            return True
        return self._object_motion_m < self._config.object_rest_motion_m

    def _replay(self, root, state, t_now: float, target: float):
        """Run the command chain from ``t_now`` over the ticks before ``target`` and check
        them. Returns the last time up to which all is free (a tick, or None) and the
        chain's history: per tick, its time and the chain's state after it."""
        config, dt = self._config, self._period_s
        arm = self._arm
        chain = arm.GetOutputPort("command_state").Eval(arm.GetMyContextFromRoot(root))
        plant_context = self._plant.GetMyContextFromRoot(root)
        q_plant = self._plant.GetPositions(plant_context).copy()
        first = math.ceil(t_now / dt - 1e-9)
        last = math.floor(target / dt + 1e-9)  # the jump lands on this tick
        history = []
        free_until, blocked = None, False
        for k in range(first, last):
            tau = k * dt
            pose = state.motion.pose_at(tau)
            chain = arm.step(chain, to_rigid_transform(pose))
            history.append((tau, chain))
            checked = (k - first) % config.check_every_ticks == 0 or k == last - 1
            if not checked:
                continue
            p = self._stack.kinematics.X_WG(chain.q)[:3, 3]
            ok = float(np.linalg.norm(p - pose.p_WG)) <= config.line_tolerance_m
            if ok:
                self._set_robot(q_plant, chain.q, state, tau + dt)
                ok = self._free(q_plant)
            if not ok:
                blocked = True
                break
            free_until = tau + dt
        if free_until is None:
            return None, history
        if blocked and state.phase.value == "transit":
            # Blocked before the planned tail: keep the physics for a tail before it too.
            free_until = (math.floor((free_until - config.transit_tail_s) / dt + 1e-9)) * dt
        return (free_until if free_until > t_now else None), history

    def _set_robot(self, q_plant: np.ndarray, q_arm: np.ndarray, state, t_s: float) -> None:
        """Write the arm's and the fingers' positions at ``t_s`` into full plant positions."""
        world = self._stack.world
        self._plant.SetPositionsInArray(world.robot, q_arm, q_plant)
        self._plant.SetPositionsInArray(world.gripper, np.array([ramp.at(t_s)[0] for ramp in state.fingers]),
                                        q_plant)

    def _chain_at(self, chain, t1: float):
        """The history entry of the last tick before ``t1``."""
        dt = self._period_s
        for entry in reversed(chain):
            if entry[0] < t1 - 0.5 * dt:
                return entry
        raise AssertionError("no replayed tick before the jump")

    def _jump(self, simulator, state, chain, t1: float) -> None:
        """Move the live context on to ``t1`` (between two advances; re-initialised without
        events). The command chain takes its replayed state through its own method; the
        world's plant gets the arm at the chain's latest sample, moving at its commanded
        velocity, and the fingers on their ramps, through the plant's API; the clock moves
        on."""
        from pydrake.systems.analysis import InitializeParams

        root = simulator.get_mutable_context()
        _, command = self._chain_at(chain, t1)
        self._arm.set_command_state(self._arm.GetMyMutableContextFromRoot(root), command)
        plant_context = self._plant.GetMyMutableContextFromRoot(root)
        world = self._stack.world
        self._plant.SetPositions(plant_context, world.robot, command.u_n)
        self._plant.SetVelocities(plant_context, world.robot, self._arm.velocity(command))
        fingers = [ramp.at(t1) for ramp in state.fingers]
        self._plant.SetPositions(plant_context, world.gripper, np.array([q for q, _ in fingers]))
        self._plant.SetVelocities(plant_context, world.gripper, np.array([v for _, v in fingers]))
        root.SetTime(t1)
        simulator.Initialize(InitializeParams(suppress_initialization_events=True))

    def _publish_frames(self, root, state, chain, t_now: float, t1: float) -> None:
        """Draw the skipped motion in Meshcat (recorded replays) at the visualisers' rate."""
        visualizers = self._stack.world.visualizers
        if not visualizers:
            return
        period = 1.0 / self._stack.world.scenario.visualization.publish_rate_hz
        plant_context = self._plant.GetMyMutableContextFromRoot(root)
        saved_q, saved_time = self._plant.GetPositions(plant_context).copy(), root.get_time()
        q_plant = saved_q.copy()
        times = np.array([entry[0] for entry in chain])
        for t in np.arange(math.ceil(t_now / period) * period, t1, period):
            entry = chain[max(0, int(np.searchsorted(times, t, side="right")) - 1)]
            self._set_robot(q_plant, entry[1].u_n, state, t)
            self._plant.SetPositions(plant_context, q_plant)
            root.SetTime(t)
            for system in visualizers:
                system.ForcedPublish(system.GetMyContextFromRoot(root))
        self._plant.SetPositions(plant_context, saved_q)
        root.SetTime(saved_time)
