"""Quasi-static contact: touches and pinches executed kinematically, their stops found by a
search along each motion on the contact reading at a configuration (no time steps).

:class:`QuasiStaticSequencer` executes one action as the dynamic executor
(:class:`~actions.sequencer.ActionSequencer`) does, phase for phase, with the robot
placed where it is commanded instead of driven there:

1. **plan**: the same :func:`~actions.action_plan.plan_action` (the same collision checks
   and rejections) and the same reachability check, whose differential-IK joint path is
   the arm's path here;
2. **guarded line**: the first point of the line (a touch's push, a pinch's descent) where
   a taxel reads contact, or where something no taxel senses pushes with more than the
   executor's limit (``blocked``), found by a scan of ``scan_step_m`` and a bisection to
   ``tolerance_m`` on :class:`~actions.contact_probe.ContactProbe` readings;
3. **press** (a touch): on along the line until the pads push with
   ``MotionConfig.touch_force_limit_n`` at the touch's height, the indentation cap, or an
   unsensed push (blocked); **closing** (a pinch): after a tip stop's lift, both fingers
   close on their schedules (``closing_segments``), each stopping on its inner pad's first
   contact, both on an unsensed push or a sideways push of the tips and outer pads; then,
   with both pads on the object, each squeezes until it carries ``pinch_force_n`` or the
   squeeze cap;
4. **record**: the dynamic executor's own recording (``ActionSequencer.record``) from the
   reading at the final configuration and the stop readings;
5. **retreat**: back to the start pose (the fingers open first after a pinch).

Every phase's robot time is what the commanded motion takes (the same speeds), so an
action reports the robot time it would have taken. What the mode neglects: the object
does not move (no push, slide or tip), no friction-driven slip, no arm dynamics (no lag,
no overshoot past a stop), and one reading per stop instead of a settling contact.
Every reading of the search is kept as a keyframe, the replay's frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from actor_drake.actions.action_plan import ActionPlan, check_reachable, plan_action
from actor_drake.actions.contact_probe import ContactProbe, ProbeReading
from actor_drake.actions.motion import (Aabb, CartesianPath, GripperEnvelope, GripperPose, MotionConfig,
                                        MotionRejected, closing_segments)
from actor_drake.actions.sequencer import (INNER_PADS, LEADING_PAD, TIP_PADS, ActionSequencer, ExecutorInputs,
                                           ExecutorState, FingerRamp, Phase, Recording)
from actor_drake.actions.types import ActionResult, Outcome, PinchAction, TouchAction
from actor_drake.errors import ConfigError
from actor_drake.tactile.layout import FINGERS


@dataclass(frozen=True)
class QuasiStaticConfig:
    """The quasi-static contact mode's search (SI units)."""

    #: Largest travel of any pad between two readings of the scan along a motion.
    scan_step_m: float = 0.002
    #: The bisection ends when the stop is bracketed this closely (travel of the pad).
    tolerance_m: float = 2e-5
    #: Stiffness of point contacts (the gripper's rigid links on the object or the table):
    #: the unsensed-force limit (1 N) is then a 0.05 mm penetration.
    point_stiffness_n_per_m: float = 2.0e4
    #: Time step of the differential IK that gives the arm's joint path.
    ik_time_step_s: float = 0.01
    #: Period of the executor's update in the diagram (its reaction to a new action).
    period_s: float = 0.01
    #: Spacing of the replay's frames on free motion.
    frame_period_s: float = 1.0 / 30.0

    def __post_init__(self):
        for name in ("scan_step_m", "tolerance_m", "point_stiffness_n_per_m", "ik_time_step_s", "period_s",
                     "frame_period_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigError(f"quasi_static.{name} must be a positive number, got {value!r}")
        if self.tolerance_m >= self.scan_step_m:
            raise ConfigError("quasi_static.tolerance_m must be smaller than quasi_static.scan_step_m")


@dataclass(frozen=True)
class Keyframe:
    """One configuration of an action's timeline (time from the action's start)."""

    t_s: float
    phase: Phase
    q_arm: np.ndarray
    q_fingers: np.ndarray
    #: The reading there, or None on free motion (no contact).
    reading: ProbeReading | None = None


@dataclass(frozen=True)
class Execution:
    """One action executed quasi-statically."""

    result: ActionResult
    keyframes: tuple[Keyframe, ...]
    #: The gripper's commanded pose, the arm's and the fingers' positions at the end.
    end_pose: GripperPose
    end_q_arm: np.ndarray
    end_q_fingers: np.ndarray
    #: Contact readings made (the search's cost).
    num_readings: int = 0

    @property
    def duration_s(self) -> float:
        return self.result.sim_duration_s


class JointPath:
    """The arm's joint angles along a tracked Cartesian path, linear between samples."""

    def __init__(self, samples: list[tuple[float, np.ndarray]]):
        self.t_s = np.array([t for t, _ in samples])
        self.q = np.stack([q for _, q in samples])

    def at(self, t_s: float) -> np.ndarray:
        return np.array([np.interp(t_s, self.t_s, self.q[:, j]) for j in range(self.q.shape[1])])

    @property
    def end(self) -> np.ndarray:
        return self.q[-1].copy()


@dataclass(frozen=True)
class FingerSchedule:
    """A finger's position in time: from ``q0_m`` at time 0 through ``steps`` (``(q_m,
    speed_m_per_s)``, each reached at that speed), then held."""

    q0_m: float
    steps: tuple[tuple[float, float], ...]

    def at(self, t_s: float) -> float:
        q, t = self.q0_m, 0.0
        for target, speed in self.steps:
            duration = abs(target - q) / speed
            if t_s <= t + duration:
                return q + math.copysign(speed * (t_s - t), target - q)
            q, t = target, t + duration
        return q

    @property
    def duration_s(self) -> float:
        q, total = self.q0_m, 0.0
        for target, speed in self.steps:
            total += abs(target - q) / speed
            q = target
        return total


@dataclass
class _Timeline:
    """The keyframes of an action as it is executed (times from the action's start)."""

    frames: list = field(default_factory=list)
    readings: int = 0

    def add(self, t_s: float, phase: Phase, q_arm, q_fingers, reading: ProbeReading | None = None) -> None:
        self.frames.append(Keyframe(float(t_s), phase, np.asarray(q_arm, float).copy(),
                                    np.asarray(q_fingers, float).copy(), reading))


def first_event(event: Callable[[float], bool], t0_s: float, t1_s: float, step_s: float,
                tolerance_s: float) -> float | None:
    """The first time in ``(t0_s, t1_s]`` at which ``event`` holds, to within
    ``tolerance_s``: a scan every ``step_s``, then a bisection of the bracket (the time
    returned is one at which the event holds). None: it holds nowhere on the scan."""
    previous = t0_s
    t = t0_s
    while t < t1_s:
        t = min(t + step_s, t1_s)
        if event(t):
            lo, hi = previous, t
            while hi - lo > tolerance_s:
                mid = 0.5 * (lo + hi)
                if event(mid):
                    hi = mid
                else:
                    lo = mid
            return hi
        previous = t
    return None


class QuasiStaticSequencer:
    """Executes actions quasi-statically (see the module docstring)."""

    def __init__(self, probe: ContactProbe, obstacle: Aabb, envelope: GripperEnvelope, kinematics, *,
                 motion: MotionConfig = MotionConfig(), config: QuasiStaticConfig = QuasiStaticConfig()):
        self._probe = probe
        self._obstacle = obstacle
        self._envelope = envelope
        self._geometry = envelope.geometry
        self._kinematics = kinematics
        self._motion = motion
        self._config = config
        # The dynamic executor's recording, for the same points, normals and rays.
        self._recorder = ActionSequencer(obstacle, envelope, kinematics, motion=motion)

    @property
    def probe(self) -> ContactProbe:
        return self._probe

    @property
    def kinematics(self):
        return self._kinematics

    # -- the search ------------------------------------------------------------------

    def _read(self, timeline: _Timeline, t_s: float, phase: Phase, q_arm, q_fingers) -> ProbeReading:
        reading = self._probe.read(q_arm, q_fingers, time_s=t_s)
        timeline.readings += 1
        timeline.add(t_s, phase, q_arm, q_fingers, reading)
        return reading

    def _step_s(self, speed_m_per_s: float) -> float:
        return self._config.scan_step_m / speed_m_per_s

    def _tolerance_s(self, speed_m_per_s: float) -> float:
        return self._config.tolerance_m / speed_m_per_s

    def _track(self, q0: np.ndarray, path: CartesianPath) -> JointPath:
        samples: list = []
        self._kinematics.track(q0, path, self._config.ik_time_step_s, math.inf, samples=samples)
        return JointPath(samples)

    # -- one action ------------------------------------------------------------------

    def execute(self, action: TouchAction | PinchAction, *, pose: GripperPose, q_arm: np.ndarray,
                q_fingers: np.ndarray) -> Execution:
        """Execute ``action`` from the commanded gripper ``pose`` with the arm at ``q_arm`` and
        the fingers at ``q_fingers`` (see the module docstring)."""
        q_arm = np.asarray(q_arm, float)
        q_fingers = np.asarray(q_fingers, float)
        timeline = _Timeline()
        samples: list = []
        try:
            plan = plan_action(action, pose, float(q_fingers.sum()), self._obstacle, self._envelope, self._motion)
            check_reachable(plan, self._kinematics, q_arm, self._motion, samples=samples)
        except MotionRejected as rejection:
            result = ActionResult(action, Outcome.REJECTED, reason=str(rejection))
            return Execution(result, (Keyframe(0.0, Phase.DONE, q_arm, q_fingers),), pose, q_arm, q_fingers)
        joints = JointPath(samples)
        t = self._transit(timeline, plan, joints, q_fingers)
        if isinstance(action, TouchAction):
            return self._touch(timeline, plan, joints, t)
        return self._pinch(timeline, plan, joints, t)

    def _transit(self, timeline: _Timeline, plan: ActionPlan, joints: JointPath, q_fingers: np.ndarray) -> float:
        """The transit's keyframes; returns when the guarded line begins."""
        speed = self._motion.finger_speed_m_per_s / 2.0
        ramps = [FingerRamp(float(q), plan.opening_m / 2.0, plan.fingers_from_s, speed) for q in q_fingers]
        end = max(plan.transit.duration_s, *(ramp.end_time_s for ramp in ramps))
        for t in np.arange(0.0, end, self._config.frame_period_s):
            timeline.add(t, Phase.TRANSIT, joints.at(min(t, plan.transit.duration_s)),
                         [ramp.at(t)[0] for ramp in ramps])
        return end

    def _guarded_search(self, timeline: _Timeline, plan: ActionPlan, joints: JointPath, t_start: float,
                        unsensed_limit_n: float) -> tuple[float, ProbeReading | None]:
        """Along the guarded line: the line time of the first contact or unsensed push (the
        line's end and None if neither)."""
        guarded = plan.guarded
        fingers = np.full(2, plan.opening_m / 2.0)
        speed = max(segment.length_m / segment.duration_s for segment in guarded.segments)
        slowest = min(segment.length_m / segment.duration_s for segment in guarded.segments)
        readings: dict[float, ProbeReading] = {}

        def event(tau: float) -> bool:
            reading = self._read(timeline, t_start + tau, Phase.GUARDED, joints.at(plan.transit.duration_s + tau), fingers)
            readings[tau] = reading
            return reading.frame.in_contact or reading.unsensed_force_n > unsensed_limit_n

        tau = first_event(event, 0.0, guarded.duration_s, self._step_s(speed), self._tolerance_s(slowest))
        if tau is None:
            return guarded.duration_s, None
        return tau, readings[tau]

    def _taxels_W(self, q_arm: np.ndarray, q_fingers: np.ndarray, pad) -> np.ndarray:
        inputs = ExecutorInputs(0.0, None, None, q_arm, q_fingers)
        return self._recorder.taxels_W(inputs, pad)

    def _touch(self, timeline: _Timeline, plan: ActionPlan, joints: JointPath, t0: float) -> Execution:
        motion = self._motion
        action = plan.action
        fingers = np.full(2, plan.opening_m / 2.0)
        sweep_start = {LEADING_PAD: self._taxels_W(joints.at(plan.transit.duration_s), fingers, LEADING_PAD)}
        limit_n = min(motion.unsensed_force_n, motion.touch_force_limit_n(float(action.start_W[2])))
        tau, reading = self._guarded_search(timeline, plan, joints, t0, limit_n)
        stop_pose = plan.guarded.pose_at(tau)
        q_stop = joints.at(plan.transit.duration_s + tau)
        t = t0 + tau
        recording = Recording(sweep_start_W=sweep_start)
        blocked, note = False, ""
        final = reading
        if reading is not None and reading.frame.in_contact:
            recording = replace(recording, stops=((reading.frame, (LEADING_PAD,)),))
            press = CartesianPath.through(stop_pose, [(stop_pose.moved(plan.direction_W * motion.touch_indentation_cap_m),
                                                       motion.press_speed_m_per_s)], motion)
            press_joints = self._track(q_stop, press)
            force_limit = motion.touch_force_limit_n(float(action.start_W[2]))
            readings: dict[float, ProbeReading] = {}

            def pushed(tau: float) -> bool:
                r = self._read(timeline, t + tau, Phase.PRESS, press_joints.at(tau), fingers)
                readings[tau] = r
                push = float(np.linalg.norm(r.frame.forces_W.sum(axis=0))) + r.unsensed_force_n
                return push >= force_limit or r.unsensed_force_n > motion.unsensed_force_n

            speed = motion.press_speed_m_per_s
            tau_press = first_event(pushed, 0.0, press.duration_s, self._step_s(speed), self._tolerance_s(speed))
            if tau_press is None:
                tau_press = press.duration_s
                final = self._read(timeline, t + tau_press, Phase.PRESS, press_joints.at(tau_press), fingers)
            else:
                final = readings[tau_press]
                if final.unsensed_force_n > motion.unsensed_force_n:
                    blocked = True
                    note = ("the press stopped where something no taxel senses pushed back (a finger link or a "
                            f"pad's rim; {final.unsensed_force_n:.1f} N)")
                else:
                    recording = replace(recording, stops=recording.stops + ((final.frame, None),))
            stop_pose = press.pose_at(tau_press)
            q_stop = press_joints.at(tau_press)
            t += tau_press
        elif reading is not None:
            blocked = True
            note = ("stopped where something no taxel senses blocked the gripper (a finger link or a pad's rim; "
                    f"{reading.unsensed_force_n:.1f} N)")
        return self._finish(timeline, plan, recording, final, stop_pose, q_stop, fingers, t, blocked=blocked,
                            note=note)

    def _pinch(self, timeline: _Timeline, plan: ActionPlan, joints: JointPath, t0: float) -> Execution:
        motion = self._motion
        fingers = np.full(2, plan.opening_m / 2.0)
        q_start = joints.at(plan.transit.duration_s)
        recording = Recording(sweep_start_W={pad: self._taxels_W(q_start, fingers, pad) for pad in TIP_PADS})
        tau, reading = self._guarded_search(timeline, plan, joints, t0, motion.unsensed_force_n)
        stop_pose = plan.guarded.pose_at(tau)
        q_stop = joints.at(plan.transit.duration_s + tau)
        t = t0 + tau
        touched = reading is not None and reading.frame.in_contact
        blocked, note = False, ""
        if reading is not None and not touched:
            blocked = True
            note = ("stopped where something no taxel senses blocked the gripper (a finger link or a pad's rim; "
                    f"{reading.unsensed_force_n:.1f} N)")
        if touched:
            recording = replace(recording, stops=((reading.frame, TIP_PADS),))
        lift = np.zeros(3)
        if touched and any(reading.frame.contact[reading.frame.pad(*pad)].any() for pad in TIP_PADS):
            lift[2] = motion.tip_lift_m
        ends = {pad: self._taxels_W(q_stop, fingers, pad) for pad in TIP_PADS}
        starts = dict(recording.sweep_start_W)
        starts.update({pad: self._taxels_W(q_stop, fingers, pad) + lift for pad in INNER_PADS})
        recording = replace(recording, sweep_start_W=starts, sweep_end_W=ends)
        if lift[2]:
            up = CartesianPath.through(stop_pose, [(stop_pose.moved(lift), motion.descent_speed_m_per_s)], motion)
            up_joints = self._track(q_stop, up)
            t += up.duration_s
            stop_pose, q_stop = up.pose_at(up.duration_s), up_joints.end
            timeline.add(t, Phase.CLOSING, q_stop, fingers)
        segments = closing_segments(stop_pose.p_WG, stop_pose.yaw_rad, tuple(fingers), self._obstacle,
                                    self._geometry, motion)
        schedules = [FingerSchedule(float(q), steps) for q, steps in zip(fingers, segments)]
        fingers, t, recording, touching, stop_note, stop_blocked = self._close(
            timeline, q_stop, schedules, t, recording, squeezing=False)
        blocked, note = blocked or stop_blocked, note or stop_note
        if all(touching) and not stop_note:
            cap, speed = motion.pinch_squeeze_cap_m, motion.press_speed_m_per_s
            schedules = [FingerSchedule(float(q), ((max(0.0, float(q) - cap), speed),)) for q in fingers]
            fingers, t, recording, _, stop_note, stop_blocked = self._close(
                timeline, q_stop, schedules, t, recording, squeezing=True)
            blocked, note = blocked or stop_blocked, note or stop_note
        final = self._read(timeline, t, Phase.SETTLE, q_stop, fingers)
        return self._finish(timeline, plan, recording, final, stop_pose, q_stop, fingers, t, blocked=blocked,
                            note=note)

    def _close(self, timeline: _Timeline, q_arm: np.ndarray, schedules: list[FingerSchedule], t0: float,
               recording: Recording, *, squeezing: bool):
        """Both fingers on their schedules from ``t0``: each stops on its inner pad's first
        contact (while squeezing: on ``pinch_force_n``), both on an unsensed push or a
        sideways push of the tips and outer pads. Returns the fingers' positions, the time,
        the recording, which fingers touch, and the note and blocked flag of a stop of both."""
        motion = self._motion
        held: list[float | None] = [None, None]
        touching = [False, False]
        t_phase = 0.0  # time since t0
        duration = max(s.duration_s for s in schedules)
        speed = max(max((v for _, v in s.steps), default=motion.press_speed_m_per_s) for s in schedules)
        slowest = min(min((v for _, v in s.steps), default=motion.press_speed_m_per_s) for s in schedules)

        def fingers_at(tau: float) -> np.ndarray:
            return np.array([h if h is not None else s.at(tau) for h, s in zip(held, schedules)])

        readings: dict[float, ProbeReading] = {}

        def pad_stops(frame, i: int) -> bool:
            pad = (FINGERS[i], "inner")
            if squeezing:
                return float(frame.forces_P[frame.pad(*pad), 2].sum()) >= motion.pinch_force_n
            return bool(frame.contact[frame.pad(*pad)].any())

        def both_stop(r: ProbeReading) -> str:
            if r.unsensed_force_n > motion.unsensed_force_n:
                return ("the closing stopped where something no taxel senses pushed back (a finger's side or a "
                        f"pad's rim; {r.unsensed_force_n:.1f} N)")
            push_n, limit_n = self._recorder.net_push(r.frame, excluding=("inner",))
            if push_n > limit_n:
                return f"the closing stopped where a fingertip or an outer pad pushed the object sideways ({push_n:.2f} N)"
            return ""

        def event(tau: float) -> bool:
            r = self._read(timeline, t0 + tau, Phase.CLOSING, q_arm, fingers_at(tau))
            readings[tau] = r
            return bool(both_stop(r)) or any(held[i] is None and pad_stops(r.frame, i) for i in range(2))

        while any(h is None for h in held) and t_phase < duration:
            tau = first_event(event, t_phase, duration, self._step_s(speed), self._tolerance_s(slowest))
            if tau is None:
                t_phase = duration
                break
            r = readings[tau]
            note = both_stop(r)
            if note:
                return (fingers_at(tau), t0 + tau, recording, touching, note,
                        note.startswith("the closing stopped where something no taxel"))
            for i in range(2):
                if held[i] is None and pad_stops(r.frame, i):
                    pad = (FINGERS[i], "inner")
                    q_now = fingers_at(tau)
                    held[i] = float(q_now[i])
                    touching[i] = True
                    recording = replace(recording, stops=recording.stops + ((r.frame, (pad,)),),
                                        sweep_end_W={**recording.sweep_end_W, pad: self._taxels_W(q_arm, q_now, pad)})
            t_phase = tau
        return fingers_at(t_phase), t0 + t_phase, recording, touching, "", False

    def _finish(self, timeline: _Timeline, plan: ActionPlan, recording: Recording, final: ProbeReading | None,
                stop_pose: GripperPose, q_stop: np.ndarray, fingers: np.ndarray, t: float, *, blocked: bool,
                note: str) -> Execution:
        """Settle, record, open (a pinch) and retreat."""
        motion = self._motion
        action = plan.action
        if final is None:
            final = self._read(timeline, t, Phase.SETTLE, q_stop, fingers)
        t += motion.settle_s
        timeline.add(t, Phase.SETTLE, q_stop, fingers, final)
        state = ExecutorState(Phase.SETTLE, CartesianPath.hold(stop_pose, t),
                              (FingerRamp(float(fingers[0]), float(fingers[0]), t, 1.0),
                               FingerRamp(float(fingers[1]), float(fingers[1]), t, 1.0)),
                              action=action, action_id=action.action_id, plan=plan, recording=recording,
                              blocked=blocked, note=note)
        result = self._recorder.record(state, ExecutorInputs(t, action, final.frame, q_stop, fingers))
        if isinstance(action, PinchAction):
            open_q = self._geometry.stroke_m / 2.0
            speed = motion.finger_speed_m_per_s / 2.0
            ramps = [FingerRamp(float(q), open_q, t, speed) for q in fingers]
            t_open = max(ramp.end_time_s for ramp in ramps)
            for tau in np.arange(t, t_open, self._config.frame_period_s):
                timeline.add(tau, Phase.OPENING, q_stop, [ramp.at(tau)[0] for ramp in ramps])
            t, fingers = t_open, np.full(2, open_q)
        retreat = plan.retreat_from(stop_pose, motion)
        retreat_joints = self._track(q_stop, retreat)
        for tau in np.arange(0.0, retreat.duration_s, self._config.frame_period_s):
            timeline.add(t + tau, Phase.RETREAT, retreat_joints.at(tau), fingers)
        t += retreat.duration_s
        timeline.add(t, Phase.DONE, retreat_joints.end, fingers)
        result = replace(result, sim_duration_s=t, reason=result.reason or note)
        return Execution(result, tuple(timeline.frames), retreat.end, retreat_joints.end, fingers.copy(),
                         timeline.readings)
