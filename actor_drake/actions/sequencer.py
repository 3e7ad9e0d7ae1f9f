"""The executor's phase logic, pure: a state machine over tactile actions that reads the
sensor, the arm's and the fingers' positions, and commands the gripper's pose and the
fingers, with no simulator or plant in it (:class:`ActionSequencer`). The Drake
LeafSystem around it is :class:`~actor_drake.actions.executor.ActionExecutor`; the phases
and ports are described there.

The arm enters through an :class:`ArmModel`: its forward kinematics (``X_WG(q)``, a 4x4
pose of the gripper frame G for the six joint angles) and the reachability check of a
planned path (``track``); :class:`~actor_drake.actions.arm_kinematics.ArmKinematics` is the
UR5's, and a test passes its own.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Protocol

import numpy as np

from actor_drake.actions.action_plan import LEADING_PAD_KEY, ActionPlan, plan_action
from actor_drake.actions.motion import (Aabb, CartesianPath, GripperEnvelope, GripperPose,
                                        MotionConfig, MotionRejected, closing_segments, wrap_angle)
from actor_drake.actions.types import ActionResult, Outcome, PinchAction, TouchAction
from actor_drake.errors import ConfigError
from actor_drake.tactile.layout import FINGERS
from actor_drake.values import SharedOnCopy

if TYPE_CHECKING:
    from actor_drake.tactile.sensor import TactileFrame


class ArmModel(Protocol):
    """What the phase logic needs of the arm (see the module docstring)."""

    def X_WG(self, q: np.ndarray) -> np.ndarray: ...

    def track(self, q0: np.ndarray, path: CartesianPath): ...


@dataclass(frozen=True)
class ExecutorConfig:
    """The executor's own settings (its motions' are :class:`MotionConfig`), SI units."""

    #: Period of the executor's update: its reaction time to a taxel contact.
    period_s: float = 2e-3
    #: A motion is aborted when the arm leaves its commanded line by more than this...
    tracking_tolerance_m: float = 0.01
    #: ...checked this often (also the blocked-line check of a guarded move).
    tracking_check_period_s: float = 0.01
    #: A taxel contact this soon after an action starts is the last action's contact
    #: letting go, not a collision of the transit.
    transit_contact_grace_s: float = 0.05
    #: A guarded move's slow segment runs this long before its lag counts as blocked (the
    #: lag of the fast approach before it decays first).
    blocked_check_delay_s: float = 0.1

    def __post_init__(self):
        for name in ("period_s", "tracking_check_period_s"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ConfigError(f"executor {name} must be a positive number of seconds, got {getattr(self, name)!r}")
        if not self.tracking_tolerance_m > 0:
            raise ConfigError(f"executor tracking_tolerance_m must be positive, got {self.tracking_tolerance_m!r}")
        if not (self.transit_contact_grace_s >= 0 and self.blocked_check_delay_s >= 0):
            raise ConfigError("executor grace and delay times must be non-negative")


#: The touch convention's leading pad.
LEADING_PAD = LEADING_PAD_KEY
TIP_PADS = (("left", "tip"), ("right", "tip"))
INNER_PADS = (("left", "inner"), ("right", "inner"))
#: A blocked motion's rays end this far past the sweeping pad's lower edge (see
#: ``ActionSequencer._blocked_rays``): what stopped the gripper is just ahead of it.
BLOCKED_RAY_OVERSHOOT_M = 0.003


class Phase(str, enum.Enum):
    IDLE = "idle"
    TRANSIT = "transit"
    GUARDED = "guarded"
    PRESS = "press"
    CLOSING = "closing"
    SETTLE = "settle"
    OPENING = "opening"
    RETREAT = "retreat"
    DONE = "done"


@dataclass(frozen=True)
class FingerRamp:
    """One finger's position command: from ``q0_m`` at ``t0_s`` towards ``q1_m`` at ``speed``."""

    q0_m: float
    q1_m: float
    t0_s: float
    speed_m_per_s: float

    @property
    def end_time_s(self) -> float:
        return self.t0_s + abs(self.q1_m - self.q0_m) / self.speed_m_per_s

    def at(self, t_s: float) -> tuple[float, float]:
        """Commanded position and velocity at ``t_s``."""
        if t_s >= self.end_time_s:
            return self.q1_m, 0.0
        sign = 1.0 if self.q1_m >= self.q0_m else -1.0
        tau = max(0.0, t_s - self.t0_s)
        return self.q0_m + sign * self.speed_m_per_s * tau, (sign * self.speed_m_per_s if tau > 0 else 0.0)

    def towards(self, q1_m: float, t_s: float, speed_m_per_s: float) -> "FingerRamp":
        return FingerRamp(self.at(t_s)[0], q1_m, t_s, speed_m_per_s)

    def stopped(self, t_s: float) -> "FingerRamp":
        q = self.at(t_s)[0]
        return FingerRamp(q, q, t_s, self.speed_m_per_s)


@dataclass(frozen=True)
class ExecutorStatus:
    """What the executor is doing; ``result`` is set when ``phase`` is done."""

    phase: Phase
    action: TouchAction | PinchAction | None = None
    result: ActionResult | None = None

    @property
    def done(self) -> bool:
        return self.phase == Phase.DONE


@dataclass(frozen=True)
class CommandedMotion:
    """What the executor commands from now on, for a system that looks ahead along it
    (the free-space shortcut, actions.free_space): the current phase and its planned
    arm path and finger ramps. The executor's ``commanded_motion`` output."""

    phase: Phase
    #: ``action_id`` of the action started last (None: none yet).
    action_id: int | None
    #: Whether the action passed its plan (a transit or retreat then follows ``motion``).
    planned: bool
    #: The gripper's commanded path (it holds its last pose after its end).
    motion: CartesianPath
    fingers: tuple[FingerRamp, FingerRamp]
    #: When a timed phase (settle) ends.
    phase_end_s: float
    #: Per finger, the closing segments ``(q_m, speed_m_per_s)`` still to come after its ramp.
    closing_plan: tuple


@dataclass(frozen=True)
class Recording:
    """What an action has seen so far (taxel centres in W, keyed by pad)."""

    sweep_start_W: dict = field(default_factory=dict)
    #: Where a pad's sweep ended (the descent's tips, a finger that stopped on contact);
    #: pads not listed end where they are when the action records.
    sweep_end_W: dict = field(default_factory=dict)
    #: Sensor frames at the moments a motion stopped on contact, with the pads whose
    #: contacts they decided: ``((frame, pads), ...)``.
    stops: tuple = ()


@dataclass(frozen=True)
class ExecutorState(SharedOnCopy):
    """Immutable; a deep copy is the object itself (Drake clones state every update)."""

    phase: Phase
    motion: CartesianPath
    fingers: tuple[FingerRamp, FingerRamp]
    action: TouchAction | PinchAction | None = None
    #: ``action_id`` of the action started last (None: none yet).
    action_id: int | None = None
    plan: ActionPlan | None = None
    t_action_start_s: float = 0.0
    phase_end_s: float = 0.0
    #: When the current phase is aborted if it has not ended (its planned end plus
    #: ``MotionConfig.phase_overrun_limit_s``).
    phase_deadline_s: float = math.inf
    finger_stopped: tuple[bool, bool] = (False, False)
    #: Which fingers' inner pads have met the object in this pinch (each holds there until
    #: both have, then both squeeze together; see ``ActionSequencer._during_closing``).
    finger_touching: tuple[bool, bool] = (False, False)
    #: Per finger, the segments ``(q_m, speed_m_per_s)`` of its closing still to come
    #: after its current ramp (see ``actions.motion.closing_segments``).
    closing_plan: tuple = ((), ())
    squeezing: bool = False
    #: The least unsensed force since the fingers began to open (newtons; see
    #: ``ActionSequencer._after_opening``).
    opening_least_unsensed_n: float = math.inf
    recording: Recording = field(default_factory=Recording)
    #: Why a guarded move stopped without a taxel contact (reported as the result's reason).
    note: str = ""
    #: Whether a motion of this action stopped on something no taxel senses.
    blocked: bool = False
    pending: ActionResult | None = None
    result: ActionResult | None = None

    def status(self) -> ExecutorStatus:
        return ExecutorStatus(self.phase, self.action, self.result if self.phase == Phase.DONE else None)

    def commanded_motion(self) -> CommandedMotion:
        return CommandedMotion(self.phase, self.action_id, self.plan is not None, self.motion, self.fingers,
                               self.phase_end_s, self.closing_plan)


@dataclass(frozen=True)
class ExecutorInputs:
    """One sample of the executor's inputs."""

    t_s: float
    action: TouchAction | PinchAction | None
    frame: TactileFrame
    q_arm: np.ndarray
    q_fingers: np.ndarray  # (2,) left, right
    #: Contact force on the gripper's parts without taxels (newtons; 0 if not connected).
    unsensed_force_n: float = 0.0


class ActionSequencer:
    """The phase logic: :meth:`step` maps a state and one sample of the inputs to the state
    after one control period (see the module docstring)."""

    def __init__(self, obstacle: Aabb, envelope: GripperEnvelope, kinematics: ArmModel, *,
                 motion: MotionConfig = MotionConfig(), settings: ExecutorConfig = ExecutorConfig()):
        self._obstacle = obstacle
        self._envelope = envelope
        self._kinematics = kinematics
        self._config = motion
        self._settings = settings
        self._geometry = envelope.geometry

    @property
    def motion_config(self) -> MotionConfig:
        return self._config

    @property
    def settings(self) -> ExecutorConfig:
        return self._settings

    def initial_state(self, t_s: float, q_arm: np.ndarray, q_fingers: np.ndarray) -> ExecutorState:
        """Hold where the arm and fingers are."""
        pose = GripperPose.from_matrix(self._kinematics.X_WG(q_arm))
        speed = self._config.finger_speed_m_per_s / 2.0
        fingers = tuple(FingerRamp(float(q), float(q), t_s, speed) for q in q_fingers)
        return ExecutorState(Phase.IDLE, CartesianPath.hold(pose, t_s), fingers)

    def step(self, state: ExecutorState, inputs: ExecutorInputs) -> ExecutorState:
        """The state after one control period."""
        if state.phase in (Phase.IDLE, Phase.DONE):
            action = inputs.action
            if action is not None and action.action_id is None:
                raise ValueError("the executor's action input needs an action_id (the decision "
                                 "that produced it): stamp it with actions.types.stamped")
            if action is not None and action.action_id != state.action_id:
                return self._with_deadline(state, self._start(state, inputs))
            if action is None and state.phase == Phase.DONE:
                return replace(state, phase=Phase.IDLE, action=None)
            return state
        if inputs.t_s > state.phase_deadline_s:
            return self._with_deadline(state, self._abort(
                state, inputs, f"the {state.phase.value} phase did not end within "
                f"{self._config.phase_overrun_limit_s:g} s of its planned end"))
        if state.phase in (Phase.TRANSIT, Phase.GUARDED, Phase.PRESS, Phase.RETREAT) and self._check_due(inputs.t_s):
            error = self._tracking_error(state, inputs)
            if error > self._settings.tracking_tolerance_m:
                return self._with_deadline(state, self._abort(
                    state, inputs, f"the arm left the commanded line by {1000 * error:.0f} mm "
                    f"during {state.phase.value}"))
        handler = {
            Phase.TRANSIT: self._after_transit,
            Phase.GUARDED: self._during_guarded,
            Phase.PRESS: self._during_press,
            Phase.CLOSING: self._during_closing,
            Phase.SETTLE: self._after_settle,
            Phase.OPENING: self._after_opening,
            Phase.RETREAT: self._after_retreat,
        }[state.phase]
        return self._with_deadline(state, handler(state, inputs))

    def _with_deadline(self, old: ExecutorState, new: ExecutorState) -> ExecutorState:
        """``new`` with the deadline of its phase, set when a phase begins: the latest planned
        end of what the phase waits for (its motion, the finger ramps, the settling time)
        plus the overrun limit."""
        if new is old or (new.phase == old.phase and new.action_id == old.action_id):
            return new
        if new.phase in (Phase.IDLE, Phase.DONE):
            return replace(new, phase_deadline_s=math.inf)
        planned_end = max([new.motion.end_time_s, *(ramp.end_time_s for ramp in new.fingers)]
                          + ([new.phase_end_s] if new.phase == Phase.SETTLE else []))
        return replace(new, phase_deadline_s=planned_end + self._config.phase_overrun_limit_s)

    def _check_due(self, t_s: float) -> bool:
        """Whether a tracking check falls in the period ending at ``t_s``."""
        every = self._settings.tracking_check_period_s
        return math.floor(t_s / every + 1e-9) != math.floor((t_s - self._settings.period_s) / every + 1e-9)

    def _tracking_error(self, state: ExecutorState, inputs: ExecutorInputs) -> float:
        p = self._kinematics.X_WG(inputs.q_arm)[:3, 3]
        return float(np.linalg.norm(p - state.motion.pose_at(inputs.t_s).p_WG))

    def _measured_pose(self, state: ExecutorState, inputs: ExecutorInputs) -> GripperPose:
        """Where the gripper is (forward kinematics), its yaw taken on the commanded yaw's
        branch: ``from_matrix`` gives (-pi, pi], and a line from -pi back to the commanded
        +pi would turn the wrist a full circle, into its joint limit."""
        measured = GripperPose.from_matrix(self._kinematics.X_WG(inputs.q_arm))
        commanded = state.motion.pose_at(inputs.t_s).yaw_rad
        return GripperPose(measured.p_WG, commanded + wrap_angle(measured.yaw_rad - commanded))

    def _opening_at(self, state: ExecutorState, t_s: float) -> float:
        return sum(ramp.at(t_s)[0] for ramp in state.fingers)

    def _start(self, state: ExecutorState, inputs: ExecutorInputs) -> ExecutorState:
        t = inputs.t_s
        current = state.motion.pose_at(t)
        base = replace(state, action=inputs.action, action_id=inputs.action.action_id,
                       t_action_start_s=t, pending=None,
                       recording=Recording(), finger_stopped=(False, False),
                       finger_touching=(False, False), closing_plan=((), ()), squeezing=False, note="",
                       blocked=False)
        try:
            plan = plan_action(inputs.action, current, self._opening_at(state, t), self._obstacle,
                               self._envelope, self._config, self._kinematics, inputs.q_arm)
        except MotionRejected as rejection:
            result = ActionResult(inputs.action, Outcome.REJECTED, reason=str(rejection))
            return replace(base, phase=Phase.DONE, motion=CartesianPath.hold(current, t), result=result)
        speed = self._config.finger_speed_m_per_s / 2.0
        fingers = tuple(ramp.towards(plan.opening_m / 2.0, t, speed) for ramp in state.fingers)
        # Delayed (a ramp holds before its t0) until the transit has climbed clear.
        fingers = tuple(replace(ramp, t0_s=t + plan.fingers_from_s) for ramp in fingers)
        return replace(base, phase=Phase.TRANSIT, plan=plan, motion=plan.transit.starting_at(t),
                       fingers=fingers)

    def _after_transit(self, state: ExecutorState, inputs: ExecutorInputs) -> ExecutorState:
        t = inputs.t_s
        if inputs.frame is not None and inputs.frame.in_contact \
                and t > state.t_action_start_s + self._settings.transit_contact_grace_s:
            # A transit is planned clear of the box; a taxel contact means it was not.
            return self._abort(state, inputs, "unexpected taxel contact during the transit")
        if inputs.unsensed_force_n > self._config.unsensed_force_n:
            return self._abort(state, inputs, f"the gripper met something outside its pads during the "
                               f"transit ({inputs.unsensed_force_n:.1f} N)")
        fingers_ready = all(t >= ramp.end_time_s for ramp in state.fingers)
        if t < state.motion.end_time_s or not fingers_ready:
            return state
        sweep = {pad: self.taxels_W(inputs, pad) for pad in self._swept_pads(state.action)}
        return replace(state, phase=Phase.GUARDED, motion=state.plan.guarded.starting_at(t),
                       recording=replace(state.recording, sweep_start_W=sweep))

    def _during_guarded(self, state: ExecutorState, inputs: ExecutorInputs) -> ExecutorState:
        t = inputs.t_s
        touched = inputs.frame is not None and inputs.frame.in_contact
        blocked = not touched and (inputs.unsensed_force_n > self._unsensed_limit_n(state.action)
                                   or self._blocked(state, inputs))
        if not touched and not blocked and t < state.motion.end_time_s:
            return state
        stop = state.motion.pose_at(t)
        if blocked:
            # Hold where the arm is, not where the line went on to.
            stop = self._measured_pose(state, inputs)
            state = replace(state, blocked=True, note="stopped where something no taxel senses blocked the "
                            f"gripper (a finger link or a pad's rim; {inputs.unsensed_force_n:.1f} N)")
        recording = state.recording
        swept = self._swept_pads(state.action)
        if touched:
            recording = replace(recording, stops=recording.stops + ((inputs.frame, swept),))
        if isinstance(state.action, PinchAction):
            # A descent that stopped on a fingertip first rises off it: closing with the tip
            # pressed on the object would drag it across (pressed down on a light cup's rim,
            # beside its foot, that tips the cup under a sideways push too small to stop on).
            hold = CartesianPath.hold(stop, t)
            lift = np.zeros(3)
            if touched and any(inputs.frame.contact[inputs.frame.pad(*pad)].any() for pad in TIP_PADS):
                lift[2] = self._config.tip_lift_m
                hold = CartesianPath.through(stop, [(stop.moved(lift), self._config.descent_speed_m_per_s)],
                                             self._config).starting_at(t)
            # The descent's rays end here; the closing sweeps start where the lift ends.
            ends = {pad: self.taxels_W(inputs, pad) for pad in TIP_PADS}
            starts = dict(recording.sweep_start_W)
            starts.update({pad: self.taxels_W(inputs, pad) + lift for pad in INNER_PADS})
            recording = replace(recording, sweep_start_W=starts, sweep_end_W=ends)
            # Fast to the box's margin, at the guarded speed across the box.
            segments = closing_segments(stop.p_WG, stop.yaw_rad, tuple(ramp.at(t)[0] for ramp in state.fingers),
                                        self._obstacle, self._envelope.geometry, self._config)
            t_close = hold.end_time_s if lift[2] else t
            fingers = tuple(replace(ramp.towards(steps[0][0], t, steps[0][1]), t0_s=t_close)
                            for ramp, steps in zip(state.fingers, segments))
            return replace(state, phase=Phase.CLOSING, motion=hold, fingers=fingers,
                           closing_plan=tuple(steps[1:] for steps in segments), recording=recording)
        if touched:
            # Go on pressing, slowly, along the same line (see _during_press).
            config = self._config
            press = CartesianPath.through(stop, [(stop.moved(state.plan.direction_W * config.touch_indentation_cap_m),
                                                  config.press_speed_m_per_s)], config)
            return replace(state, phase=Phase.PRESS, motion=press.starting_at(t), recording=recording)
        return self._settle_at(replace(state, recording=recording), stop, t)

    def _settle_at(self, state: ExecutorState, pose: GripperPose, t_s: float) -> ExecutorState:
        return replace(state, phase=Phase.SETTLE, motion=CartesianPath.hold(pose, t_s),
                       phase_end_s=t_s + self._config.settle_s)

    def _during_press(self, state: ExecutorState, inputs: ExecutorInputs) -> ExecutorState:
        """A touch after its first contact: press on until the pads and any finger link
        against the object push with ``touch_force_limit_n`` at the touch's height, the
        indentation cap is reached, or something no taxel senses pushes back with more
        than ``unsensed_force_n`` (blocked); then hold where the line is (the arm where it
        is, if blocked)."""
        t, config = inputs.t_s, self._config
        # What pushes the object is the pads and any finger link already against it: a
        # link that meets the object beside the pad (a wall seen past the pad's rim, a
        # shoulder) tips a light cup well before the pads alone reach the limit.
        push_n = self._pads_force_n(inputs.frame) + inputs.unsensed_force_n
        if push_n >= config.touch_force_limit_n(float(state.action.start_W[2])) \
                and inputs.unsensed_force_n <= config.unsensed_force_n:
            # Keep this reading: the contact rings a little while the arm holds (see _after_settle).
            recording = replace(state.recording, stops=state.recording.stops + ((inputs.frame, None),))
            return self._settle_at(replace(state, recording=recording), state.motion.pose_at(t), t)
        if inputs.unsensed_force_n > config.unsensed_force_n or self._blocked(state, inputs):
            note = ("the press stopped where something no taxel senses pushed back (a finger link or a "
                    f"pad's rim; {inputs.unsensed_force_n:.1f} N)")
            return self._settle_at(replace(state, note=note, blocked=True), self._measured_pose(state, inputs), t)
        if t >= state.motion.end_time_s:
            return self._settle_at(state, state.motion.end, t)
        return state

    def _unsensed_limit_n(self, action) -> float:
        """Force on the gripper's parts without taxels at which a guarded move stops,
        blocked: ``MotionConfig.unsensed_force_n``, and for a touch no more than the push
        that keeps the object still at the touch's height (``touch_force_limit_n``)."""
        if isinstance(action, TouchAction):
            return min(self._config.unsensed_force_n, self._config.touch_force_limit_n(float(action.start_W[2])))
        return self._config.unsensed_force_n

    def _blocked(self, state: ExecutorState, inputs: ExecutorInputs) -> bool:
        """Whether the slow part of a guarded move lags by more than ``blocked_tolerance_m``
        (checked every tracking period, once the slow segment has run
        ``ExecutorConfig.blocked_check_delay_s``, so that the lag of the fast approach has
        decayed)."""
        speed, running_s = state.motion.speed_at(inputs.t_s)
        if speed <= 0.0 or speed >= self._config.max_speed_m_per_s - 1e-9 or running_s < self._settings.blocked_check_delay_s:
            return False
        if not self._check_due(inputs.t_s):
            return False
        return self._tracking_error(state, inputs) > self._config.blocked_tolerance_m

    def _during_closing(self, state: ExecutorState, inputs: ExecutorInputs) -> ExecutorState:
        t = inputs.t_s
        fingers, stopped = list(state.fingers), list(state.finger_stopped)
        recording = state.recording
        if inputs.unsensed_force_n > self._config.unsensed_force_n:
            # A finger's link or a pad's rim, not a sensing face, meets the object (a pinch
            # that grazes its side): stop both fingers before they push it away.
            return self._stop_closing(replace(state, blocked=True), t, "the closing stopped where something no "
                                      f"taxel senses pushed back (a finger's side or a pad's rim; "
                                      f"{inputs.unsensed_force_n:.1f} N)")
        pushing_n, limit_n = self.net_push(inputs.frame, excluding=("inner",))
        if pushing_n > limit_n:
            # Fingertips or outer pads, not the closing faces, push the object sideways (a
            # tip that the descent left on it, dragged by the closing): stop both fingers
            # and keep what the taxels read before the object slides or tips (the touch's
            # force rule, at the height of the contact). Tips pressing from both sides in
            # a squeeze push both ways and do not count; an inner pad holds on its contact.
            return self._stop_closing(state, t, f"the closing stopped where a fingertip or an outer pad pushed "
                                      f"the object sideways ({pushing_n:.2f} N)")
        touching, squeezing = list(state.finger_touching), state.squeezing
        plan, deadline = list(state.closing_plan), state.phase_deadline_s
        for i, finger in enumerate(FINGERS):
            if stopped[i]:
                continue
            pad = (finger, "inner")
            if self._pad_reached(inputs.frame, pad, squeezing=squeezing):
                fingers[i], stopped[i], touching[i], plan[i] = fingers[i].stopped(t), True, True, ()
                # Keep this reading: the grasp may still shift while the other finger moves.
                recording = replace(recording, stops=recording.stops + ((inputs.frame, (pad,)),),
                                    sweep_end_W={**recording.sweep_end_W, pad: self.taxels_W(inputs, pad)})
            elif t >= fingers[i].end_time_s and plan[i] and not squeezing:
                # The next segment of the closing (slower across the box, faster past it).
                (q_m, speed), plan[i] = plan[i][0], plan[i][1:]
                fingers[i] = fingers[i].towards(q_m, t, speed)
                deadline = max(deadline, fingers[i].end_time_s + self._config.phase_overrun_limit_s)
            elif t >= fingers[i].end_time_s:
                stopped[i] = True  # closed on nothing, or squeezed as far as the cap
        state = replace(state, fingers=tuple(fingers), finger_stopped=tuple(stopped), closing_plan=tuple(plan),
                        finger_touching=tuple(touching), recording=recording, phase_deadline_s=deadline)
        if not all(stopped):
            return state
        if not squeezing and all(touching):
            # Both pads rest on the object: squeeze it between them, slowly and together,
            # so that their pushes balance (see MotionConfig.pinch_force_n).
            config = self._config
            fingers = tuple(ramp.towards(max(0.0, ramp.at(t)[0] - config.pinch_squeeze_cap_m), t,
                                         config.press_speed_m_per_s) for ramp in fingers)
            return replace(state, fingers=fingers, finger_stopped=(False, False), squeezing=True)
        return replace(state, phase=Phase.SETTLE, phase_end_s=t + self._config.settle_s)

    def _pad_reached(self, frame, pad: tuple[str, str], *, squeezing: bool) -> bool:
        """Whether a closing finger stops: on the first taxel contact of its inner pad while
        it closes, on ``pinch_force_n`` while both squeeze."""
        if frame is None:
            return False
        if squeezing:
            return self._pad_normal_force(frame, pad) >= self._config.pinch_force_n
        return bool(frame.contact[frame.pad(*pad)].any())

    def _stop_closing(self, state: ExecutorState, t_s: float, note: str) -> ExecutorState:
        """Both fingers stop where they are and the pinch settles (keeping what the taxels read)."""
        return replace(state, phase=Phase.SETTLE, fingers=tuple(ramp.stopped(t_s) for ramp in state.fingers),
                       finger_stopped=(True, True), phase_end_s=t_s + self._config.settle_s, note=note)

    def _after_settle(self, state: ExecutorState, inputs: ExecutorInputs) -> ExecutorState:
        t = inputs.t_s
        if t < state.phase_end_s:
            # The held contact rings (the arm, the soft pads): a taxel near the threshold may
            # read contact in one frame and not the next. Keep every frame that shows a
            # taxel in contact not seen before, so each taxel that touched gives its point.
            if _adds_contacts(state.recording.stops, inputs.frame):
                return replace(state, recording=replace(state.recording,
                                                        stops=state.recording.stops + ((inputs.frame, None),)))
            return state
        result = self.record(state, inputs)
        if isinstance(state.action, PinchAction):
            open_q = self._geometry.stroke_m / 2.0
            speed = self._config.finger_speed_m_per_s / 2.0
            fingers = tuple(ramp.towards(open_q, t, speed) for ramp in state.fingers)
            return replace(state, phase=Phase.OPENING, fingers=fingers, pending=result,
                           opening_least_unsensed_n=math.inf)
        return self._begin_retreat(replace(state, pending=result), t)

    def _after_opening(self, state: ExecutorState, inputs: ExecutorInputs) -> ExecutorState:
        t = inputs.t_s
        least_n = min(state.opening_least_unsensed_n, inputs.unsensed_force_n)
        if inputs.unsensed_force_n - least_n > self._config.unsensed_force_n:
            # A finger's back catches the object as it opens (a finger that went down
            # inside a cup, or past a rim): stop opening before it drags the object, and leave.
            # Only a force the opening builds counts: a finger's side that stopped the
            # closing still presses when the opening begins, and the opening relieves it
            # (leaving on that press would drag the object up with the closed fingers).
            stopped = replace(state, fingers=tuple(ramp.stopped(t) for ramp in state.fingers))
            return self._begin_retreat(stopped, t)
        if t < max(ramp.end_time_s for ramp in state.fingers):
            return state if least_n == state.opening_least_unsensed_n else \
                replace(state, opening_least_unsensed_n=least_n)
        return self._begin_retreat(state, t)

    def _begin_retreat(self, state: ExecutorState, t_s: float) -> ExecutorState:
        stop = state.motion.pose_at(t_s)
        return replace(state, phase=Phase.RETREAT,
                       motion=state.plan.retreat_from(stop, self._config).starting_at(t_s))

    def _after_retreat(self, state: ExecutorState, inputs: ExecutorInputs) -> ExecutorState:
        t = inputs.t_s
        if t < state.motion.end_time_s:
            return state
        result = replace(state.pending, sim_duration_s=t - state.t_action_start_s,
                         reason=state.pending.reason or state.note)
        return replace(state, phase=Phase.DONE, motion=CartesianPath.hold(state.motion.end, t),
                       result=result, pending=None)

    def _abort(self, state: ExecutorState, inputs: ExecutorInputs, reason: str) -> ExecutorState:
        """Stop where the arm is and report the action as rejected with ``reason`` (or, once
        it has recorded, what it found, with ``reason`` noted). After
        the guarded line has begun, the fingers open if they were closing on the object
        and the gripper retreats along the line to the start pose (beside the object, where
        the next transit can climb clear); in a transit or a retreat it holds."""
        t = inputs.t_s
        here = self._measured_pose(state, inputs)
        if state.pending is not None:
            # Already recorded (opening, retreat): what the action found stays valid.
            result = replace(state.pending, reason=reason)
        else:
            result = ActionResult(state.action, Outcome.REJECTED, reason=reason)
        result = replace(result, sim_duration_s=t - state.t_action_start_s)
        fingers = tuple(ramp.stopped(t) for ramp in state.fingers)
        if state.plan is not None and state.phase in (Phase.CLOSING, Phase.SETTLE) \
                and isinstance(state.action, PinchAction):
            open_q = self._geometry.stroke_m / 2.0
            speed = self._config.finger_speed_m_per_s / 2.0
            return replace(state, phase=Phase.OPENING, motion=CartesianPath.hold(here, t),
                           fingers=tuple(ramp.towards(open_q, t, speed) for ramp in fingers),
                           pending=result, opening_least_unsensed_n=math.inf)
        if state.plan is not None and state.phase in (Phase.GUARDED, Phase.PRESS, Phase.CLOSING,
                                                      Phase.SETTLE, Phase.OPENING):
            retreat = state.plan.retreat_from(here, self._config).starting_at(t)
            return replace(state, phase=Phase.RETREAT, motion=retreat, fingers=fingers, pending=result)
        return replace(state, phase=Phase.DONE, motion=CartesianPath.hold(here, t), fingers=fingers,
                       result=result, pending=None)

    # -- sensing helpers --------------------------------------------------------------

    @staticmethod
    def _swept_pads(action) -> tuple:
        """The pads whose rays a guarded move sweeps: a touch's leading pad, a descent's tips."""
        if isinstance(action, TouchAction):
            return (LEADING_PAD,)
        return TIP_PADS

    def taxels_W(self, inputs: ExecutorInputs, pad: tuple[str, str]) -> np.ndarray:
        """Taxel centres of one pad in W, from the measured arm and finger positions."""
        finger = FINGERS.index(pad[0])
        X_WG = self._kinematics.X_WG(inputs.q_arm)
        centres_G, _ = self._geometry.taxels_G(2.0 * float(inputs.q_fingers[finger]))[pad]
        return centres_G @ X_WG[:3, :3].T + X_WG[:3, 3]

    @staticmethod
    def _pad_normal_force(frame, pad: tuple[str, str]) -> float:
        if frame is None:
            return 0.0
        return float(frame.forces_P[frame.pad(*pad), 2].sum())

    def net_push(self, frame, *, excluding: tuple[str, ...]) -> tuple[float, float]:
        """The horizontal part of the total force that the pads not named in ``excluding``
        apply to the object, and ``MotionConfig.touch_force_limit_n`` at the height of
        their highest taxel contact (0, inf where none of them touches)."""
        if frame is None:
            return 0.0, math.inf
        pads = np.zeros(len(frame.contact), dtype=bool)
        for key in frame.pad_keys:
            pads[frame.pad(*key)] = key[1] not in excluding
        touching = pads & frame.contact
        if not touching.any():
            return 0.0, math.inf
        push_n = float(np.linalg.norm(frame.forces_W[pads, :2].sum(axis=0)))
        return push_n, self._config.touch_force_limit_n(float(frame.points_W[touching, 2].max()))

    @staticmethod
    def _pads_force_n(frame) -> float:
        """Magnitude of the total force all pads apply (the leading pad's, in a clean touch)."""
        if frame is None:
            return 0.0
        return float(np.linalg.norm(frame.forces_W.sum(axis=0)))

    def record(self, state: ExecutorState, inputs: ExecutorInputs) -> ActionResult:
        """Contact points, normals and swept rays of the action.

        Every taxel in contact gives one point and normal: from the settled reading, or,
        for a taxel no longer in contact then, from the first reading at which a motion
        stopped on contact with it in contact (a finger that stopped before the other, a
        descent that stopped on the tips). A ray hits where its taxel touched: it ends at
        that taxel's contact point; the ray of a taxel that never touched ends where the
        taxel ended its sweep (its stop, or now for the pads still pressing) and is free.
        """
        recording, frame = state.recording, inputs.frame
        readings = [(reading, pads) for reading, pads in [(frame, None)] + list(recording.stops)
                    if reading is not None]
        points, normals = _per_taxel_contacts(readings)
        in_contact = ~np.isnan(points[:, 0]) if len(points) else np.zeros(0, dtype=bool)
        origins, ends, hits = [], [], []
        for pad, start in recording.sweep_start_W.items():
            end = recording.sweep_end_W.get(pad)
            end = (self.taxels_W(inputs, pad) if end is None else end).copy()
            taxels = readings[0][0].pad(*pad) if readings else slice(0, 0)
            hit = in_contact[taxels] if readings else np.zeros(len(start), dtype=bool)
            end[hit] = points[taxels][hit]
            origins.append(start)
            ends.append(end)
            hits.append(hit)
        points, normals = points[in_contact], normals[in_contact]
        outcome = Outcome.CONTACT if len(points) else Outcome.MISS
        blocked_origins, blocked_ends = self._blocked_rays(state, inputs) if state.blocked else (np.zeros((0, 3)),) * 2
        return ActionResult(
            state.action, outcome, contact_points_W=points, contact_normals_W=normals,
            ray_origins_W=np.concatenate(origins) if origins else np.zeros((0, 3)),
            ray_ends_W=np.concatenate(ends) if ends else np.zeros((0, 3)),
            ray_hit=np.concatenate(hits) if hits else np.zeros(0, dtype=bool), blocked=state.blocked,
            blocked_ray_origins_W=blocked_origins, blocked_ray_ends_W=blocked_ends)

    def _blocked_rays(self, state: ExecutorState, inputs: ExecutorInputs) -> tuple[np.ndarray, np.ndarray]:
        """Where a blocked motion most likely met the object: along the lower edge of each
        pad that led it (a touch's outer pad; a closing's inner pads), from where its sweep
        began to ``BLOCKED_RAY_OVERSHOOT_M`` past where it stopped. The soft pads leave their
        rims and the finger's web below them unsensed, and on a shoulder or a flare that
        widens downwards that lowest strip meets the object first (bottle_2: 8 of 13 random
        touches and every pinch at its neck blocked so, by the finger's web, measured on
        the contact results). Empty for a descent (its tips lead) or a pad that did not
        move; a pad that stopped outside the object's box was not what met the object."""
        origins, ends = [], []
        pads = (LEADING_PAD,) if isinstance(state.action, TouchAction) else INNER_PADS
        for pad in pads:
            start = state.recording.sweep_start_W.get(pad)
            if start is None:
                continue
            end = state.recording.sweep_end_W.get(pad)
            end = self.taxels_W(inputs, pad) if end is None else end
            travel = end.mean(axis=0) - start.mean(axis=0)
            if np.linalg.norm(travel) < 1e-3:
                continue
            direction = (state.plan.direction_W if isinstance(state.action, TouchAction)
                         else travel / np.linalg.norm(travel))
            centres_G, _ = self._geometry.taxels_G(0.0)[pad]
            drop = float(self._geometry.pad_lower_edge_G(0.0, pad)[0, 2] - centres_G[:, 2].max())
            lowest = [points[points[:, 2] <= points[:, 2].min() + 1e-3] - [0.0, 0.0, drop] for points in (start, end)]
            stop = lowest[1] + BLOCKED_RAY_OVERSHOOT_M * np.asarray(direction, dtype=float)
            if not self._obstacle.inflated(BLOCKED_RAY_OVERSHOOT_M).contains(stop.mean(axis=0)):
                continue  # the object lies in its box: the other finger, off-centre, met it
            origins.append(lowest[0])
            ends.append(stop)
        if not origins:
            return np.zeros((0, 3)), np.zeros((0, 3))
        return np.concatenate(origins), np.concatenate(ends)


def _adds_contacts(stops, frame) -> bool:
    """Whether ``frame`` has a taxel in contact that no reading in ``stops`` had."""
    if frame is None or not frame.in_contact:
        return False
    seen = np.zeros_like(frame.contact)
    for reading, pads in stops:
        if pads is None:
            seen |= reading.contact
        else:
            for pad in pads:
                seen[reading.pad(*pad)] |= reading.contact[reading.pad(*pad)]
    return bool((frame.contact & ~seen).any())


def _per_taxel_contacts(readings) -> tuple[np.ndarray, np.ndarray]:
    """Each taxel's contact point and normal from the first of ``readings`` (``(frame,
    pads)``; pads None: all) in which it is in contact, ``(N, 3)`` over all taxels, NaN
    where it is in contact in none."""
    if not readings:
        return np.zeros((0, 3)), np.zeros((0, 3))
    first = readings[0][0]
    points = np.full_like(first.points_W, np.nan)
    normals = np.full_like(first.normals_W, np.nan)
    for reading, pads in readings:
        eligible = reading.contact.copy()
        if pads is not None:
            allowed = np.zeros_like(eligible)
            for pad in pads:
                allowed[reading.pad(*pad)] = True
            eligible &= allowed
        take = eligible & np.isnan(points[:, 0])
        points[take], normals[take] = reading.points_W[take], reading.normals_W[take]
    return points, normals
