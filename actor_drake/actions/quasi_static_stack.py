"""The quasi-static action stack: the same ports as the dynamic one
(:func:`~actor_drake.actions.episode.make_action_stack`), with no plant stepping in it.

Input ``action``; outputs ``action_result``, ``status``, ``tactile_frame`` and
``body_poses``, plus ``configuration`` (the arm's 6 joint angles and the fingers' 2
positions). :class:`QuasiStaticExecutor` executes each new action at once with
:class:`~actor_drake.actions.quasi_static.QuasiStaticSequencer` on its own
:class:`~actor_drake.actions.contact_probe.ContactProbe`, then plays the action's timeline
in robot time: the status, the reading and the configuration follow its keyframes, and the
result is out when the robot would have finished. So the diagram's clock is the robot's, and
the planner, the cloud, the run loop and the replay work as with the dynamic stack.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from actor_drake.actions.motion import GripperPose
from actor_drake.actions.quasi_static import Execution, Keyframe, QuasiStaticSequencer
from actor_drake.actions.sequencer import ExecutorStatus, Phase
from actor_drake.values import SharedOnCopy


@dataclass(frozen=True)
class QuasiStaticState(SharedOnCopy):
    """Immutable; the action under way (or the last one) and where the robot is."""

    pose: GripperPose
    q_arm: np.ndarray
    q_fingers: np.ndarray
    action_id: int | None = None
    execution: Execution | None = None
    t_start_s: float = 0.0
    #: Keyframe times of the execution (from ``t_start_s``), for look-ups.
    times_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    done: bool = True

    def keyframe_at(self, t_s: float) -> Keyframe | None:
        if self.execution is None:
            return None
        i = int(np.searchsorted(self.times_s, t_s - self.t_start_s, side="right")) - 1
        return self.execution.keyframes[max(i, 0)]


class QuasiStaticExecutor(LeafSystem):
    """See the module docstring. Checks for a new action every ``period_s``."""

    def __init__(self, sequencer: QuasiStaticSequencer, *, q_arm_home: np.ndarray, q_fingers_start: np.ndarray,
                 period_s: float):
        super().__init__()
        self._sequencer = sequencer
        probe = sequencer.probe
        self._probe = probe
        self._action_port = self.DeclareAbstractInputPort("action", AbstractValue.Make(None))
        q_arm_home = np.asarray(q_arm_home, float)
        pose = GripperPose.from_matrix(sequencer.kinematics.X_WG(q_arm_home))
        initial = QuasiStaticState(pose, q_arm_home, np.asarray(q_fingers_start, float))
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(initial))
        state = {self.abstract_state_ticket(self._state_index)}
        timed = state | {self.time_ticket()}
        self.DeclareAbstractOutputPort("action_result", lambda: AbstractValue.Make(None), self._calc_result,
                                       prerequisites_of_calc=state)
        self.DeclareAbstractOutputPort("status", lambda: AbstractValue.Make(ExecutorStatus(Phase.IDLE)),
                                       self._calc_status, prerequisites_of_calc=timed)
        self.DeclareAbstractOutputPort("tactile_frame", lambda: AbstractValue.Make(probe.empty_frame()),
                                       self._calc_frame, prerequisites_of_calc=timed)
        self.DeclareVectorOutputPort("configuration", 8, self._calc_configuration, prerequisites_of_calc=timed)
        self.DeclareAbstractOutputPort("body_poses", lambda: AbstractValue.Make(list(probe.body_poses())),
                                       self._calc_body_poses, prerequisites_of_calc=timed)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_s, 0.0, self._update)

    @property
    def probe(self):
        return self._probe

    def get_state(self, context) -> QuasiStaticState:
        return context.get_abstract_state(self._state_index).get_value()

    def _update(self, context, state):
        current = self.get_state(context)
        t = context.get_time()
        if not current.done:
            if t >= current.t_start_s + current.execution.duration_s - 1e-12:
                self._set(state, _finished(current))
            return
        action = self._action_port.Eval(context) if self._action_port.HasValue(context) else None
        if action is None or action.action_id == current.action_id:
            return
        if action.action_id is None:
            raise ValueError("the executor's action input needs an action_id (the decision "
                             "that produced it): stamp it with actions.types.stamped")
        execution = self._sequencer.execute(action, pose=current.pose, q_arm=current.q_arm,
                                            q_fingers=current.q_fingers, t_s=t)
        running = QuasiStaticState(current.pose, current.q_arm, current.q_fingers, action.action_id, execution, t,
                                   np.array([k.t_s for k in execution.keyframes]), done=False)
        self._set(state, _finished(running) if execution.duration_s <= 0.0 else running)

    def _set(self, state, value: QuasiStaticState) -> None:
        state.get_mutable_abstract_state(self._state_index).set_value(value)

    def _configuration(self, context) -> tuple[np.ndarray, np.ndarray]:
        current = self.get_state(context)
        key = current.keyframe_at(context.get_time()) if not current.done else None
        if key is None:
            return current.q_arm, current.q_fingers
        return key.q_arm, key.q_fingers

    def _calc_result(self, context, output):
        current = self.get_state(context)
        output.set_value(current.execution.result if current.done and current.execution is not None else None)

    def _calc_status(self, context, output):
        current = self.get_state(context)
        if current.execution is None:
            output.set_value(ExecutorStatus(Phase.IDLE))
        elif current.done:
            output.set_value(ExecutorStatus(Phase.DONE, current.execution.result.action, current.execution.result))
        else:
            # The last keyframe marks the end; the action is done only once the update says so.
            phase = current.keyframe_at(context.get_time()).phase
            output.set_value(ExecutorStatus(Phase.RETREAT if phase == Phase.DONE else phase,
                                            current.execution.result.action))

    def _calc_frame(self, context, output):
        current = self.get_state(context)
        key = current.keyframe_at(context.get_time()) if not current.done else None
        reading = key.reading if key is not None else None
        output.set_value(reading.frame if reading is not None else self._probe.empty_frame(context.get_time()))

    def _calc_configuration(self, context, output: BasicVector):
        q_arm, q_fingers = self._configuration(context)
        output.SetFromVector(np.concatenate([q_arm, q_fingers]))

    def _calc_body_poses(self, context, output):
        self._probe.place(*self._configuration(context))
        output.set_value(list(self._probe.body_poses()))


def _finished(state: QuasiStaticState) -> QuasiStaticState:
    e = state.execution
    return QuasiStaticState(e.end_pose, e.end_q_arm, e.end_q_fingers, state.action_id, e, state.t_start_s,
                            state.times_s, done=True)


class QuasiStaticVisualizer(LeafSystem):
    """Draws the probe's world in Meshcat at the configuration input, at ``publish_rate_hz``
    of robot time (the replay's frames)."""

    def __init__(self, probe, publish_rate_hz: float):
        super().__init__()
        self._probe = probe
        self._input = self.DeclareVectorInputPort("configuration", 8)
        self.DeclarePeriodicPublishEvent(1.0 / publish_rate_hz, 0.0, self._publish)
        self.DeclareForcedPublishEvent(self._publish)

    def _publish(self, context):
        q = np.asarray(self._input.Eval(context))
        self._probe.publish(q[:6], q[6:], context.get_time())


def make_quasi_static_stack(scenario, *, config, meshcat=None):
    """The quasi-static action stack of ``scenario`` (see the module docstring), as an
    :class:`~actor_drake.actions.episode.ActionStack` whose motion chain is None."""
    from pydrake.systems.framework import DiagramBuilder

    from actor_drake.actions.arm_kinematics import ArmKinematics
    from actor_drake.actions.contact_probe import ContactProbe
    from actor_drake.actions.episode import ActionStack, gripper_body_envelope, object_bounds_W
    from actor_drake.errors import ConfigError
    from actor_drake.tactile.sensor import TactileSensorConfig
    from actor_drake.world.scenario import Scenario
    from actor_drake.world.ur5 import UR5_HOME_Q

    scenario = copy.deepcopy(scenario) if scenario is not None else Scenario()
    if not scenario.sensor.enabled:
        raise ConfigError("tactile actions need the tactile sensor (scenario sensor.enabled)")
    scenario.robot = "ur5"
    scenario.ur5.initial_q_rad = [float(q) for q in UR5_HOME_Q]
    scenario.gripper.initial_opening_m = config.motion.touch_opening_m
    s = scenario.sensor
    probe = ContactProbe(scenario, sensor_config=TactileSensorConfig(
        update_rate_hz=s.update_rate_hz, baseline_force_n=s.baseline_force_n, tau_f=s.tau_f),
        point_stiffness_n_per_m=config.quasi_static.point_stiffness_n_per_m, meshcat=meshcat)
    world = probe.world
    world.scenario = scenario  # the run's world as given (the probe's own copy welds the object)
    obstacle = object_bounds_W(world)
    envelope = gripper_body_envelope(world)
    kinematics = ArmKinematics(config=config.motion)
    sequencer = QuasiStaticSequencer(probe, obstacle, envelope, kinematics, motion=config.motion,
                                     config=config.quasi_static, sensor_period_s=1.0 / s.update_rate_hz,
                                     reaction_period_s=config.executor.period_s)
    builder = DiagramBuilder()
    executor = builder.AddSystem(QuasiStaticExecutor(
        sequencer, q_arm_home=np.asarray(UR5_HOME_Q, float),
        q_fingers_start=np.full(2, config.motion.touch_opening_m / 2.0), period_s=config.quasi_static.period_s))
    executor.set_name("quasi_static_executor")
    if meshcat is not None:
        from actor_drake.world.visualization import TaxelPublisher

        v = scenario.visualization
        drawer = builder.AddSystem(QuasiStaticVisualizer(probe, v.publish_rate_hz))
        drawer.set_name("quasi_static_visualizer")
        builder.Connect(executor.GetOutputPort("configuration"), drawer.get_input_port())
        if v.taxels:
            publisher = builder.AddSystem(TaxelPublisher(meshcat, world.pads, publish_rate_hz=v.publish_rate_hz,
                                                         full_scale_n=v.taxel_full_scale_n))
            publisher.set_name("taxel_publisher")
            builder.Connect(executor.GetOutputPort("tactile_frame"), publisher.GetInputPort("tactile_frame"))
            builder.Connect(executor.GetOutputPort("body_poses"), publisher.GetInputPort("body_poses"))
    builder.ExportInput(executor.GetInputPort("action"), "action")
    for name in ("action_result", "status", "tactile_frame", "body_poses", "configuration"):
        builder.ExportOutput(executor.GetOutputPort(name), name)
    diagram = builder.Build()
    diagram.set_name("quasi_static_action_stack")
    return ActionStack(diagram, config, world, executor, arm_command=None, contact_monitor=None, obstacle=obstacle,
                       envelope=envelope, kinematics=kinematics)
