"""Run tactile actions on the UR5 in one Simulator: the world, the motion chain, the executor.

The action stack is one sub-Diagram (:func:`make_action_stack`, on
:func:`~actor_drake.world.builder.build_world`), as Drake's hardware station is: input
``action``; outputs ``action_result``, ``status`` (the executor's), ``tactile_frame`` (the
sensor's) and ``body_poses`` (the plant's). :class:`Episode` simulates it alone, one
action at a time; the ACTOR diagram (:mod:`actor_drake.pipeline.diagram`) puts it beside
the planner. Both run it through one loop, :meth:`ActionStack.run`::

    action ──> ActionExecutor ── X_WG_desired ──> ArmCommand (differential IK to joint
                 ▲  ▲  ▲   │                         │  positions, their discrete derivative)
                 │  │  │   └ gripper_desired_state ┐ │ desired_state [q, v]
                 │  │  │                           ▼ ▼
                 │  │  └──── arm_state ───── MultibodyPlant (UR5 + 2F-140 + table + object)
                 │  └─────── gripper_state ──────┘  │ contact results, body poses
                 ├──── tactile_frame ── TactileSensor
                 └──── unsensed_force ── GripperContactMonitor (finger links, pad rims)

The free-space shortcut (actions.free_space) reads the executor's ``commanded_motion`` and
the ArmCommand's ``command_state`` outputs. The plant's step and its in-plant PD are C++;
the executor's update (every ``ExecutorConfig.period_s``, 2 ms), the ArmCommand's (every
``EpisodeConfig.arm_command_period_s``, 4 ms; the solve itself is C++) and the sensor's
100 Hz update are the Python on the step.
"""

from __future__ import annotations

import copy
import enum
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable

import numpy as np

from actor_drake.actions.free_space import FreeSpaceConfig, FreeSpaceShortcut, reached_termination
from actor_drake.actions.motion import Aabb, GripperEnvelope, MotionConfig
from actor_drake.actions.quasi_static import QuasiStaticConfig
from actor_drake.actions.sequencer import ExecutorConfig
from actor_drake.actions.types import ActionResult, Outcome, PinchAction, TouchAction
from actor_drake.errors import ConfigError
from actor_drake.names import CONTACT_MODES
from actor_drake.tactile.layout import DEFAULT_GRIPPER

if TYPE_CHECKING:  # imported where the stack is built, to keep this module light
    from pydrake.systems.framework import Diagram

    from actor_drake.actions.arm_command import ArmCommand
    from actor_drake.actions.arm_kinematics import ArmKinematics
    from actor_drake.actions.contact_guard import GripperContactMonitor
    from actor_drake.actions.executor import ActionExecutor
    from actor_drake.world.builder import World


@dataclass
class EpisodeConfig:
    """How an episode runs (SI units)."""

    motion: MotionConfig = field(default_factory=MotionConfig)
    #: The executor's period (its reaction time to a taxel contact), tolerances and delays.
    executor: ExecutorConfig = field(default_factory=ExecutorConfig)
    #: Period of the arm's command (actions.arm_command: differential IK and the discrete
    #: derivative of its joint positions; the UR5's CB controller runs at 125 Hz).
    arm_command_period_s: float = 4e-3
    #: Simulated time without a finished action after which the run loop gives up (an
    #: Episode's action is abandoned, an explore run stopped).
    action_timeout_s: float = 30.0
    #: Granularity of the run loop's advances (between its checks).
    poll_s: float = 0.02
    #: Free motion driven kinematically (see actions.free_space); ``enabled=False`` runs
    #: every step on the full physics.
    free_space: FreeSpaceConfig = field(default_factory=FreeSpaceConfig)
    #: How contact is executed (:data:`CONTACT_MODES`): ``dynamic``, every touch on the
    #: plant's hydroelastic step (the reference), or ``quasi_static``, the robot placed
    #: kinematically and each stop found by a search on the contact reading at a
    #: configuration (actions.quasi_static; the object does not move).
    contact: str = "dynamic"
    #: The quasi-static mode's search.
    quasi_static: QuasiStaticConfig = field(default_factory=QuasiStaticConfig)

    @property
    def run_poll_s(self) -> float:
        """The run loop's advance: ``poll_s``, or the quasi-static mode's own (its object
        never moves, so there is nothing to sample between results)."""
        return self.quasi_static.poll_s if self.contact == "quasi_static" else self.poll_s

    def __post_init__(self):
        if self.contact not in CONTACT_MODES:
            raise ConfigError(f"contact must be one of {', '.join(CONTACT_MODES)}, got {self.contact!r}")


def object_bounds_W(world) -> Aabb:
    """The object's axis-aligned bounding box in W at its default pose."""
    return Aabb(*world.object_box_W())


def gripper_body_envelope(world) -> GripperEnvelope:
    """Bounding box, in G, of the collision geometry fixed to the gripper base."""
    from pydrake.geometry import Box, Cylinder, Sphere

    inspector = world.scene_graph.model_inspector()
    body = world.plant.get_body(world.gripper_body_index)
    corners = []
    for geometry in world.plant.GetCollisionGeometriesForBody(body):
        shape = inspector.GetShape(geometry)
        if isinstance(shape, Box):
            half = np.array([shape.width(), shape.depth(), shape.height()]) / 2.0
        elif isinstance(shape, Cylinder):
            half = np.array([shape.radius(), shape.radius(), shape.length() / 2.0])
        elif isinstance(shape, Sphere):
            half = np.full(3, shape.radius())
        else:
            raise ConfigError(f"gripper body geometry of type {type(shape).__name__} is not supported")
        X_BG = inspector.GetPoseInFrame(geometry).GetAsMatrix4()
        signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
        corners.append((signs * half) @ X_BG[:3, :3].T + X_BG[:3, 3])
    corners = np.concatenate(corners)
    return GripperEnvelope(corners.min(axis=0), corners.max(axis=0), DEFAULT_GRIPPER)


class RunEnd(enum.Enum):
    """Why :meth:`ActionStack.run` returned."""

    DONE = "done"                  # its ``done()`` held
    TERMINATED = "terminated"      # the Simulator's monitor ended the run
    TIMED_OUT = "timed out"        # ``action_timeout_s`` of robot time passed without progress


@dataclass
class ActionStack:
    """The world of a scenario on the UR5 with its motion chain and the executor, as one
    sub-Diagram (``diagram``, made by :func:`make_action_stack`; what :class:`Episode`
    and the ACTOR diagram share), and its parts."""

    diagram: Diagram
    config: EpisodeConfig
    world: World
    #: The ActionExecutor (dynamic) or the QuasiStaticExecutor.
    executor: ActionExecutor
    #: The arm's command chain and the contact monitor of the gripper's unsensed parts; None
    #: in the quasi-static stack, which has no plant to drive.
    arm_command: ArmCommand | None
    contact_monitor: GripperContactMonitor | None
    obstacle: Aabb
    envelope: GripperEnvelope
    kinematics: ArmKinematics
    free_space: FreeSpaceShortcut | None = None
    #: What the stack set in its copy of the scenario, by the setting's path
    #: (``gripper.initial_opening_m``), where that differs from the scenario given
    #: (:func:`stack_scenario`); explore writes it beside the run's scenario.
    derived: dict = field(default_factory=dict)

    def initialize(self, root_context) -> None:
        """Start the arm's command chain at the home configuration (call before
        ``Simulator.Initialize``)."""
        from actor_drake.world.ur5 import UR5_HOME_Q

        if self.arm_command is None:
            return
        self.arm_command.set_initial_position(self.arm_command.GetMyMutableContextFromRoot(root_context),
                                              np.asarray(UR5_HOME_Q, dtype=float))

    def advance(self, simulator, duration_s: float) -> bool:
        """Advance ``simulator`` (of a diagram holding this stack) by ``duration_s`` of robot
        time, after driving what is free of the current transit or retreat kinematically
        (which moves robot time on by that much more; see actions.free_space). Returns
        True if the Simulator's monitor ended the run on the way."""
        if self.free_space is None:
            return reached_termination(simulator.AdvanceTo(simulator.get_context().get_time() + duration_s))
        return self.free_space.advance(simulator, duration_s)

    def run(self, simulator, *, done: Callable[[], bool] = lambda: False,
            progressed: Callable[[], bool] = lambda: False) -> RunEnd:
        """The run loop: advance ``simulator`` by ``config.run_poll_s`` at a time (:meth:`advance`)
        until ``done()`` holds (checked before each advance), the Simulator's monitor ends the
        run, or ``config.action_timeout_s`` of robot time pass without progress.
        ``progressed()``, called after each advance, handles what is new and says whether
        something finished (which restarts the timeout).

        Ctrl-C and SIGTERM only raise a flag while the loop runs (:class:`StopRequest`);
        the loop raises KeyboardInterrupt at the next poll, between two advances, so that
        the signal never lands inside a Drake call and what ``progressed()`` recorded is
        kept."""
        from actor_drake.interrupts import StopRequest

        context = simulator.get_context()
        deadline = context.get_time() + self.config.action_timeout_s
        with StopRequest() as stop:
            while True:
                stop.check()
                if done():
                    return RunEnd.DONE
                if context.get_time() >= deadline:
                    return RunEnd.TIMED_OUT
                terminated = self.advance(simulator, self.config.run_poll_s)
                if progressed():
                    deadline = context.get_time() + self.config.action_timeout_s
                if terminated:
                    return RunEnd.TERMINATED


def stack_scenario(scenario, config: EpisodeConfig) -> tuple:
    """The world the action stack builds, a copy of ``scenario``: the UR5 (the actions are
    planned on its kinematics), starting at home (``UR5_HOME_Q``), the gripper open to
    ``motion.touch_opening_m``; and what it derived, ``{path: value}`` for each of those
    that differs from ``scenario``. A scenario that sets one of them to another value than
    its default (a start away from home, another opening) is a :class:`ConfigError`
    naming it: the stack would not honour it."""
    from actor_drake.world.scenario import Scenario
    from actor_drake.world.ur5 import UR5_HOME_Q

    given = scenario if scenario is not None else Scenario()
    home = [float(q) for q in UR5_HOME_Q]
    opening = float(config.motion.touch_opening_m)
    start = list(given.ur5.initial_q_rad)
    if start and not np.allclose(start, home, rtol=0.0, atol=1e-12):
        raise ConfigError(f"scenario: ur5.initial_q_rad: the action stack starts the UR5 at home {home}; "
                          f"leave it out (got {start})")
    default_opening = Scenario().gripper.initial_opening_m
    if given.gripper.initial_opening_m not in (default_opening, opening):
        raise ConfigError(f"scenario: gripper.initial_opening_m: the action stack opens the gripper to "
                          f"episode.motion.touch_opening_m ({opening} m); set that instead "
                          f"(got {given.gripper.initial_opening_m})")
    derived = {path: value for path, value, before in (
        ("robot", "ur5", given.robot), ("ur5.initial_q_rad", home, start),
        ("gripper.initial_opening_m", opening, given.gripper.initial_opening_m)) if value != before}
    world = copy.deepcopy(given)  # the caller's stays as it is
    world.robot, world.ur5.initial_q_rad, world.gripper.initial_opening_m = "ur5", home, opening
    return world, derived


def make_action_stack(scenario=None, *, config: EpisodeConfig | None = None, meshcat=None) -> ActionStack:
    """The action stack of ``scenario`` (on a copy of it, :func:`stack_scenario`: the UR5 at
    home, the gripper open for a touch; what it derived is the stack's ``derived``) as one
    Diagram: the world, the arm's command chain, the ActionExecutor and its contact monitor,
    wired, with the ports of the module docstring."""
    from pydrake.systems.framework import DiagramBuilder

    from actor_drake.actions.arm_command import ArmCommand
    from actor_drake.actions.arm_kinematics import ArmKinematics, diff_ik_parameters
    from actor_drake.actions.contact_guard import GripperContactMonitor, hydroelastic_ids, unsensed_geometry_ids
    from actor_drake.actions.executor import ActionExecutor
    from actor_drake.world.builder import build_world

    config = config or EpisodeConfig()
    scenario, derived = stack_scenario(scenario, config)
    if config.contact == "quasi_static":
        from actor_drake.actions.quasi_static_stack import make_quasi_static_stack

        stack = make_quasi_static_stack(scenario, config=config, meshcat=meshcat)
        stack.derived = derived
        return stack
    builder = DiagramBuilder()
    world = build_world(scenario, builder, meshcat)
    if world.sensor is None:
        raise ConfigError("tactile actions need the tactile sensor (scenario sensor.enabled)")
    obstacle = object_bounds_W(world)
    envelope = gripper_body_envelope(world)
    kinematics = ArmKinematics(config=config.motion)
    dt = config.arm_command_period_s

    arm_command = builder.AddSystem(ArmCommand(kinematics, dt, diff_ik_parameters(kinematics.plant, dt,
                                                                                  config.motion)))
    arm_command.set_name("arm_command")
    executor = builder.AddSystem(ActionExecutor(obstacle, envelope, kinematics, config.motion,
                                                settings=config.executor))
    executor.set_name("action_executor")
    plant = world.plant
    builder.Connect(executor.GetOutputPort("X_WG_desired"), arm_command.GetInputPort("X_WG_desired"))
    builder.Connect(arm_command.GetOutputPort("desired_state"), world.robot_desired_state_port())
    builder.Connect(executor.GetOutputPort("gripper_desired_state"), world.gripper_desired_state_port())
    builder.Connect(world.sensor.GetOutputPort("tactile_frame"), executor.GetInputPort("tactile_frame"))
    builder.Connect(plant.get_state_output_port(world.robot), executor.GetInputPort("arm_state"))
    builder.Connect(plant.get_state_output_port(world.gripper), executor.GetInputPort("gripper_state"))
    unsensed = unsensed_geometry_ids(plant, world.scene_graph, world.gripper)
    monitor = builder.AddSystem(GripperContactMonitor(
        unsensed, hydroelastic=bool(hydroelastic_ids(world.scene_graph, unsensed))))
    monitor.set_name("gripper_contact_monitor")
    builder.Connect(plant.get_contact_results_output_port(), monitor.GetInputPort("contact_results"))
    builder.Connect(monitor.GetOutputPort("unsensed_force"), executor.GetInputPort("unsensed_force"))
    builder.ExportInput(executor.GetInputPort("action"), "action")
    for name, port in (("action_result", executor.GetOutputPort("action_result")),
                       ("status", executor.GetOutputPort("status")),
                       ("tactile_frame", world.sensor.GetOutputPort("tactile_frame")),
                       ("body_poses", plant.get_body_poses_output_port())):
        builder.ExportOutput(port, name)
    diagram = builder.Build()
    diagram.set_name("action_stack")
    stack = ActionStack(diagram, config, world, executor, arm_command, monitor, obstacle, envelope, kinematics,
                        derived=derived)
    if config.free_space.enabled:
        stack.free_space = FreeSpaceShortcut(stack, config.free_space)
    return stack


class Episode:
    """The world of a scenario on the UR5, with the executor; runs actions one by one."""

    def __init__(self, scenario=None, config: EpisodeConfig | None = None, meshcat=None):
        from actor_drake.world.simulation import make_simulator

        self.config = config or EpisodeConfig()
        self.stack = make_action_stack(scenario, config=self.config, meshcat=meshcat)
        self.world = self.stack.world
        self.obstacle = self.stack.obstacle
        self.envelope = self.stack.envelope
        self.kinematics = self.stack.kinematics
        self.executor = self.stack.executor
        self.diagram = self.stack.diagram

        self.simulator = make_simulator(self.diagram, self.world.scenario)
        context = self.simulator.get_mutable_context()
        self._action_port = self.diagram.GetInputPort("action")
        self._status_port = self.diagram.GetOutputPort("status")
        self._action_port.FixValue(context, None)
        self.stack.initialize(context)
        self.simulator.Initialize()
        # The quasi-static stack's plant is its probe's, outside the diagram (the object stays put).
        self.plant_context = (self.world.plant.GetMyContextFromRoot(context) if self.stack.arm_command is not None
                              else self.executor.probe.plant_context)
        self._num_actions = 0
        self._X_WO_start = self.world.X_WO(self.plant_context)
        # The object's extreme points: a rigid motion moves no point of it farther than these.
        self._hull_O = np.asarray(self.world.scene_object.mesh.convex_hull.vertices, dtype=float)
        #: Largest displacement of any point of the object during the last action, from
        #: where it was when the action began (sampled every ``poll_s``), metres.
        self.last_action_peak_displacement_m = 0.0

    @property
    def time_s(self) -> float:
        return self.simulator.get_context().get_time()

    def object_position_W(self) -> np.ndarray:
        """Where the object's mesh origin is now."""
        return self.world.X_WO(self.plant_context).translation().copy()

    def object_displacement_m(self) -> float:
        """How far the object's origin has moved since the episode began."""
        return float(np.linalg.norm(self.object_position_W() - self._X_WO_start.translation()))

    def object_points_W(self) -> np.ndarray:
        """The object's convex-hull vertices where the object is now."""
        X_WO = self.world.X_WO(self.plant_context)
        return self._hull_O @ X_WO.rotation().matrix().T + X_WO.translation()

    def run(self, action: TouchAction | PinchAction) -> ActionResult:
        """Execute one action to its end and return what it found. Each call is a new
        decision (stamped with the next ``action_id``), so an action equal to the previous
        one runs again."""
        from dataclasses import replace

        from actor_drake.actions.types import stamped

        context = self.simulator.get_mutable_context()
        wall_start = time.perf_counter()
        self._num_actions += 1
        action = stamped(action, self._num_actions)
        self._action_port.FixValue(context, action)
        points_before = self.object_points_W()
        peak = 0.0

        def finished() -> bool:
            status = self._status_port.Eval(context)
            return status.done and status.action is not None and status.action.action_id == action.action_id

        def note_peak() -> bool:  # the object's motion is no progress
            nonlocal peak
            peak = max(peak, float(np.linalg.norm(self.object_points_W() - points_before, axis=1).max()))
            return False

        if self.stack.run(self.simulator, done=finished, progressed=note_peak) == RunEnd.DONE:
            result = self._status_port.Eval(context).result
        else:
            result = ActionResult(action, Outcome.REJECTED,
                                  reason=f"not finished after {self.config.action_timeout_s:.0f} s "
                                  f"(phase {self._status_port.Eval(context).phase.value})")
        self.last_action_peak_displacement_m = peak
        return replace(result, wall_duration_s=time.perf_counter() - wall_start)
