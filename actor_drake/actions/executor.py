"""ActionExecutor: runs touches and pinches on the arm and gripper, guarded by the taxels.

Ports (all declared in the constructor):

- input ``action`` (abstract): a :class:`TouchAction`, a :class:`PinchAction` or None.
  An action with a new ``action_id`` (the decision that produced it) starts once the
  previous one is done, even if it equals the previous one by value; None idles. The
  result echoes the id.
- input ``tactile_frame`` (abstract): the TactileSensor's
  :class:`~actor_drake.tactile.sensor.TactileFrame`.
- input ``arm_state``: the UR5's 6 joint angles and 6 velocities.
- input ``gripper_state``: ``[q_left, q_right, v_left, v_right]`` (each finger's
  travel is half the opening it makes).
- input ``unsensed_force`` (optional): the contact force on the gripper's parts that
  carry no taxels (:mod:`actor_drake.actions.contact_guard`); above
  ``MotionConfig.unsensed_force_n`` a guarded move stops there (no points) and a
  transit aborts. A guarded move also stops where the arm lags its slow line by
  ``blocked_tolerance_m``.
- output ``X_WG_desired`` (abstract RigidTransform): the gripper pose for the
  arm's command chain (actions.arm_command.ArmCommand), on straight lines at most 250 mm/s.
- output ``gripper_desired_state``: ``[q_left, q_right, v_left, v_right]``.
- output ``status`` (abstract :class:`ExecutorStatus`): phase, action, and the
  :class:`ActionResult` once done.
- output ``action_result`` (abstract): the latest finished ActionResult, or None.
- output ``commanded_motion`` (abstract :class:`~actor_drake.actions.sequencer.CommandedMotion`):
  the phase with its planned arm path and finger ramps, for the free-space shortcut
  (actions.free_space), which looks ahead along them.

Sequence (:class:`Phase`): ``transit`` (collision-free, see
:func:`~actor_drake.actions.motion.plan_transit`; the fingers close for a touch and
open for a pinch on the way) -> ``guarded`` (the straight line; stops at the first
taxel contact, read at the executor's period from the sensor's latest frame) -> for a
touch ``press`` (on along the line at ``press_speed_m_per_s`` until the pads push with
``touch_force_n`` or the pad has gone ``touch_indentation_cap_m`` past the first
contact, so the compliant pad conforms to the surface), for a pinch ``closing`` (each
finger closes, at ``guarded_closing_speed_m_per_s`` from ``guard_margin_m`` before the
box and across it, until its inner pad's first taxel contact and holds there, so an
off-centre object is not pushed by one finger alone; then both squeeze until each pad
carries ``pinch_force_n``; both stop at once when a finger's side pushes with more than
``unsensed_force_n``, or the fingertips and outer pads push the object sideways harder
than ``touch_force_limit_n`` at their height; the opening stops when a finger's back
catches the object, i.e. when the unsensed force grows by ``unsensed_force_n`` as the
fingers open; a finger's side left pressing by the closing does not count) -> ``settle``
(hold still, then record every taxel in contact, each with its own point and normal, and
the swept taxel rays) -> for a pinch ``opening`` ->
``retreat`` (back to the start pose) -> ``done``. Actions that fail the
checks of :func:`~actor_drake.actions.action_plan.plan_action` finish at once as
``rejected`` with the reason. A phase still running ``MotionConfig.phase_overrun_limit_s``
after its planned end is aborted (``rejected``, with the phase named), the fingers open
and the gripper retreats, so one stuck action never stalls an episode.

The logic is :class:`~actor_drake.actions.sequencer.ActionSequencer`, pure (no plant:
forward kinematics passed in) and testable on its own; this LeafSystem declares the ports,
keeps its one immutable :class:`~actor_drake.actions.sequencer.ExecutorState` as abstract
state, and steps it in a periodic unrestricted update every ``ExecutorConfig.period_s``.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, LeafSystem

from actor_drake.actions.arm_kinematics import ArmKinematics, to_rigid_transform
from actor_drake.actions.motion import Aabb, CartesianPath, GripperEnvelope, GripperPose, MotionConfig
from actor_drake.actions.sequencer import (ActionSequencer, CommandedMotion, ExecutorConfig, ExecutorInputs,
                                           ExecutorState, ExecutorStatus, FingerRamp, Phase)


class ActionExecutor(LeafSystem):
    """Sequences tactile actions (see the module docstring for ports and phases)."""

    def __init__(self, obstacle: Aabb, envelope: GripperEnvelope, kinematics: ArmKinematics,
                 config: MotionConfig = MotionConfig(), *, settings: ExecutorConfig = ExecutorConfig()):
        super().__init__()
        self._sequencer = ActionSequencer(obstacle, envelope, kinematics, motion=config, settings=settings)

        self._action_port = self.DeclareAbstractInputPort("action", AbstractValue.Make(None))
        self._frame_port = self.DeclareAbstractInputPort("tactile_frame", AbstractValue.Make(None))
        self._arm_port = self.DeclareVectorInputPort("arm_state", 12)
        self._gripper_port = self.DeclareVectorInputPort("gripper_state", 4)
        #: Optional (actions.contact_guard.GripperContactMonitor); unconnected reads 0.
        self._unsensed_port = self.DeclareVectorInputPort("unsensed_force", 1)

        placeholder = ExecutorState(Phase.IDLE, CartesianPath.hold(GripperPose(np.zeros(3))),
                                    (FingerRamp(0, 0, 0, 1), FingerRamp(0, 0, 0, 1)))
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(placeholder))
        state_ticket = {self.abstract_state_ticket(self._state_index)}
        self.DeclareAbstractOutputPort("X_WG_desired", lambda: AbstractValue.Make(RigidTransform()),
                                       self._calc_pose, prerequisites_of_calc=state_ticket | {self.time_ticket()})
        self.DeclareVectorOutputPort("gripper_desired_state", 4, self._calc_fingers,
                                     prerequisites_of_calc=state_ticket | {self.time_ticket()})
        self.DeclareAbstractOutputPort("status", lambda: AbstractValue.Make(ExecutorStatus(Phase.IDLE)),
                                       self._calc_status, prerequisites_of_calc=state_ticket)
        self.DeclareAbstractOutputPort("action_result", lambda: AbstractValue.Make(None),
                                       self._calc_result, prerequisites_of_calc=state_ticket)
        self.DeclareAbstractOutputPort("commanded_motion", lambda: AbstractValue.Make(placeholder.commanded_motion()),
                                       self._calc_commanded_motion, prerequisites_of_calc=state_ticket)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)
        self.DeclarePeriodicUnrestrictedUpdateEvent(settings.period_s, 0.0, self._update)

    @property
    def config(self) -> MotionConfig:
        return self._sequencer.motion_config

    @property
    def sequencer(self) -> ActionSequencer:
        return self._sequencer

    def get_state(self, context) -> ExecutorState:
        return context.get_abstract_state(self._state_index).get_value()

    # -- Drake adapters ---------------------------------------------------------------

    def _action(self, context):
        return self._action_port.Eval(context) if self._action_port.HasValue(context) else None

    def _inputs(self, context, action) -> ExecutorInputs:
        arm = self._arm_port.Eval(context)
        gripper = self._gripper_port.Eval(context)
        frame = self._frame_port.Eval(context) if self._frame_port.HasValue(context) else None
        unsensed = float(self._unsensed_port.Eval(context)[0]) if self._unsensed_port.HasValue(context) else 0.0
        return ExecutorInputs(context.get_time(), action, frame, np.asarray(arm[:6]), np.asarray(gripper[:2]),
                              unsensed)

    def _initialize(self, context, state):
        inputs = self._inputs(context, None)
        state.get_mutable_abstract_state(self._state_index).set_value(
            self._sequencer.initial_state(inputs.t_s, inputs.q_arm, inputs.q_fingers))

    def _update(self, context, state):
        current = self.get_state(context)
        action = self._action(context)
        if current.phase in (Phase.IDLE, Phase.DONE) and (
                (action is None and current.phase == Phase.IDLE)
                or (action is not None and action.action_id is not None
                    and action.action_id == current.action_id)):
            return  # nothing to do: skip reading the other inputs
        new = self._sequencer.step(current, self._inputs(context, action))
        if new is not current:
            state.get_mutable_abstract_state(self._state_index).set_value(new)

    def _calc_pose(self, context, output):
        output.set_value(to_rigid_transform(self.get_state(context).motion.pose_at(context.get_time())))

    def _calc_fingers(self, context, output: BasicVector):
        t = context.get_time()
        (q_left, v_left), (q_right, v_right) = (ramp.at(t) for ramp in self.get_state(context).fingers)
        output.SetFromVector([q_left, q_right, v_left, v_right])

    def _calc_status(self, context, output):
        output.set_value(self.get_state(context).status())

    def _calc_result(self, context, output):
        output.set_value(self.get_state(context).result)

    def _calc_commanded_motion(self, context, output):
        output.set_value(self.get_state(context).commanded_motion())


__all__ = ["ActionExecutor", "CommandedMotion", "ExecutorConfig", "ExecutorState", "ExecutorStatus", "Phase"]
