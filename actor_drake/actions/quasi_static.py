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
   ``tolerance_m`` on :class:`~actions.contact_probe.ContactProbe` readings, then taken at
   the sensor's next sample and acted on one executor period later, as the dynamic mode does;
3. **press** (a touch): on along the line until the pads push with
   ``MotionConfig.touch_force_limit_n`` at the touch's height, the indentation cap, or an
   unsensed push (blocked); **closing** (a pinch): after a tip stop's lift, both fingers
   close on their schedules (``closing_segments``), each stopping on its inner pad's first
   contact, both on an unsensed push or a sideways push of the tips and outer pads; then,
   with both pads on the object, each squeezes until it carries ``pinch_force_n`` or the
   squeeze cap (force thresholds are looked for on the sensor's samples themselves);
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
    #: Time step of the differential IK that tracks a motion off the guarded line (the
    #: plan's own joint path comes from the reachability check's tracking).
    ik_time_step_s: float = 0.01
    #: Period of the executor's update in the diagram (its reaction to a new action).
    period_s: float = 0.01
    #: The run loop's advance between its looks at the results (EpisodeConfig.run_poll_s).
    poll_s: float = 0.1
    #: Spacing of the replay's frames on free motion.
    frame_period_s: float = 1.0 / 30.0
    #: Largest stride, in sensor samples, of the look for a force threshold (a press, a
    #: squeeze): strides double from one sample up to this, and a sample that shows the
    #: event is bisected back, sample by sample, to the first that does. 1 reads every
    #: sample. Where the event, once it holds, holds on (a force that grows with the
    #: press) both find the same sample.
    sample_stride_max: int = 8

    def __post_init__(self):
        for name in ("scan_step_m", "tolerance_m", "point_stiffness_n_per_m", "ik_time_step_s", "period_s",
                     "poll_s", "frame_period_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigError(f"quasi_static.{name} must be a positive number, got {value!r}")
        if not (isinstance(self.sample_stride_max, int) and not isinstance(self.sample_stride_max, bool)
                and self.sample_stride_max >= 1):
            raise ConfigError(f"quasi_static.sample_stride_max must be a whole number of samples, at least 1, "
                              f"got {self.sample_stride_max!r}")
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


class LineJoints:
    """The arm's joint angles along a straight guarded line, by distance from its start,
    from the tracked joint path (``joints``, in which the line begins at ``t_line_s``): the
    press, a tip's lift and the retreat run on the same line, so they need no tracking of
    their own."""

    def __init__(self, joints: JointPath, line: CartesianPath, t_line_s: float):
        self.start_W = line.start.p_WG
        travel = line.end.p_WG - line.start.p_WG
        self.direction_W = travel / max(float(np.linalg.norm(travel)), 1e-12)
        inside = (joints.t_s > t_line_s + 1e-9) & (joints.t_s < t_line_s + line.duration_s - 1e-9)
        times = np.concatenate([[t_line_s], joints.t_s[inside], [t_line_s + line.duration_s]])
        self.s_m = np.array([self.distance_m(line.pose_at(line.t0_s + t - t_line_s)) for t in times])
        self.q = np.stack([joints.at(t) for t in times])

    def distance_m(self, pose: GripperPose) -> float:
        return float((pose.p_WG - self.start_W) @ self.direction_W)

    def covers(self, pose: GripperPose, tolerance_m: float = 1e-6) -> bool:
        """Whether ``pose`` lies on the tracked part of the line."""
        s = self.distance_m(pose)
        off_line = np.linalg.norm(pose.p_WG - self.start_W - s * self.direction_W)
        return bool(off_line < tolerance_m and self.s_m[0] - tolerance_m <= s <= self.s_m[-1] + tolerance_m)

    def at(self, pose: GripperPose) -> np.ndarray:
        s = self.distance_m(pose)
        return np.array([np.interp(s, self.s_m, self.q[:, j]) for j in range(self.q.shape[1])])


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

    def speed_at(self, t_s: float) -> float:
        """The finger's speed at ``t_s`` (that of the step under way; 0 once it has ended)."""
        q, t = self.q0_m, 0.0
        for target, speed in self.steps:
            duration = abs(target - q) / speed
            if t_s < t + duration:
                return speed
            q, t = target, t + duration
        return 0.0

    @property
    def duration_s(self) -> float:
        q, total = self.q0_m, 0.0
        for target, speed in self.steps:
            total += abs(target - q) / speed
            q = target
        return total


@dataclass
class _Timeline:
    """The keyframes of an action as it is executed (times from the action's start, which
    is ``start_s`` of robot time)."""

    start_s: float = 0.0
    frames: list = field(default_factory=list)
    readings: int = 0

    def add(self, t_s: float, phase: Phase, q_arm, q_fingers, reading: ProbeReading | None = None) -> None:
        self.frames.append(Keyframe(float(t_s), phase, np.asarray(q_arm, float).copy(),
                                    np.asarray(q_fingers, float).copy(), reading))


def first_event(event: Callable[[float], bool], t0_s: float, t1_s: float, step_s: float | Callable[[float], float],
                tolerance_s: float) -> float | None:
    """The first time in ``(t0_s, t1_s]`` at which ``event`` holds, to within
    ``tolerance_s``: a scan every ``step_s`` (a number, or a function of the time: the
    step from there), then a bisection of the bracket (the time returned is one at which
    the event holds). None: it holds nowhere on the scan."""
    step = step_s if callable(step_s) else (lambda _: step_s)
    previous = t0_s
    t = t0_s
    while t < t1_s:
        t = min(t + step(t), t1_s)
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


def first_sample(event: Callable[[int], bool], count: int, stride_max: int) -> int | None:
    """The first of samples ``0 .. count - 1`` at which ``event`` holds: strides that double
    from 1 up to ``stride_max`` (the last sample is always looked at), then a bisection
    between the last sample without the event and the first with it. Exact where the event,
    once it holds, holds on; ``stride_max`` 1 looks at every sample in turn. None: it holds
    on no sample looked at."""
    without, index, stride = -1, 0, 1
    while index < count:
        if event(index):
            with_event = index
            while with_event - without > 1:
                middle = (without + with_event) // 2
                if event(middle):
                    with_event = middle
                else:
                    without = middle
            return with_event
        without = index
        if index == count - 1:
            break
        index = min(index + stride, count - 1)
        stride = min(2 * stride, stride_max)
    return None


def _path_speed(path: CartesianPath, tau: float) -> float:
    """The tool's commanded speed at ``tau`` into ``path`` (its last segment's at the end)."""
    speed, _ = path.speed_at(path.t0_s + min(tau, path.duration_s * (1 - 1e-9)))
    return speed if speed > 0 else max(s.length_m / s.duration_s for s in path.segments)


@dataclass(frozen=True)
class Stop:
    """Where a motion stops on an event, as the dynamic executor stops it: the sensor's
    first sample that shows the event, and the commanded position one executor period
    later, when the executor has read that sample (motion times)."""

    sample_s: float
    reading: ProbeReading
    halt_s: float


class QuasiStaticSequencer:
    """Executes actions quasi-statically (see the module docstring). ``sensor_period_s``
    and ``reaction_period_s`` are the tactile sensor's and the dynamic executor's periods:
    a stop is read on the sensor's samples (every ``sensor_period_s`` of robot time) and
    acted on one executor period later, as the dynamic mode does."""

    def __init__(self, probe: ContactProbe, obstacle: Aabb, envelope: GripperEnvelope, kinematics, *,
                 motion: MotionConfig = MotionConfig(), config: QuasiStaticConfig = QuasiStaticConfig(),
                 sensor_period_s: float = 0.01, reaction_period_s: float = 0.002):
        self._probe = probe
        self._obstacle = obstacle
        self._envelope = envelope
        self._geometry = envelope.geometry
        self._kinematics = kinematics
        self._motion = motion
        self._config = config
        self._sensor_period_s = sensor_period_s
        self._reaction_period_s = reaction_period_s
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
        reading = self._probe.read(q_arm, q_fingers, time_s=timeline.start_s + t_s)
        timeline.readings += 1
        timeline.add(t_s, phase, q_arm, q_fingers, reading)
        return reading

    def _path_joints(self, line: LineJoints, q0: np.ndarray, path: CartesianPath) -> Callable[[float], np.ndarray]:
        """The joint angles along ``path`` (from joint angles ``q0``) as a function of its
        time: from the guarded line's where the path runs on it, else tracked."""
        if line.covers(path.start) and line.covers(path.end):
            return lambda tau: line.at(path.pose_at(path.t0_s + tau))
        samples: list = []
        self._kinematics.track(q0, path, self._config.ik_time_step_s, math.inf, samples=samples)
        return JointPath(samples).at

    def _find_stop(self, timeline: _Timeline, phase: Phase, motion_start_s: float, duration_s: float,
                   configuration: Callable[[float], tuple], holds: Callable[[ProbeReading], bool], *,
                   speed_at: Callable[[float], float], after_s: float = 0.0, on_samples: bool = False) -> Stop | None:
        """The stop of a motion that began at ``motion_start_s`` (action time) and lasts
        ``duration_s``, on the first event (``holds`` of the reading at ``configuration(tau)``)
        after motion time ``after_s``; None if none before its end. ``speed_at(tau)``: the
        fastest any pad moves there (m/s), which sets the scan's steps and the bisection's end.

        A contact's onset is found by a scan and a bisection, then read at the next sensor
        sample. A force threshold (``on_samples``) is looked for on the sensor's samples
        themselves, as the dynamic executor sees it: a hydroelastic force need not grow
        monotonically with depth (it dips where the contact surface crosses the pad's
        tetrahedra), so a bisection of the motion could step over the sample at which it first
        holds; the samples are looked at in strides (:func:`first_sample`), and a stride's last
        sample that shows the event is bisected back over the samples it skipped.

        The search's readings are the timeline's keyframes of the motion, in time order, up to
        the stop (a reading past it is a probe, where the robot never went)."""
        first_frame = len(timeline.frames)
        stop = self._search(timeline, phase, motion_start_s, duration_s, configuration, holds, speed_at=speed_at,
                            after_s=after_s, on_samples=on_samples)
        end_s = motion_start_s + (duration_s if stop is None else stop.sample_s) + 1e-12
        timeline.frames[first_frame:] = sorted((k for k in timeline.frames[first_frame:] if k.t_s <= end_s),
                                               key=lambda k: k.t_s)
        return stop

    def _search(self, timeline: _Timeline, phase: Phase, motion_start_s: float, duration_s: float,
                configuration: Callable[[float], tuple], holds: Callable[[ProbeReading], bool], *,
                speed_at: Callable[[float], float], after_s: float, on_samples: bool) -> Stop | None:
        readings: dict[float, ProbeReading] = {}

        def read(tau: float) -> ProbeReading:
            if tau not in readings:
                readings[tau] = self._read(timeline, motion_start_s + tau, phase, *configuration(tau))
            return readings[tau]

        origin = timeline.start_s + motion_start_s  # robot time of the motion's start
        period = self._sensor_period_s

        def next_sample(tau: float) -> float:
            return math.ceil((origin + tau) / period - 1e-9) * period - origin

        if on_samples:
            first = next_sample(after_s)
            if first <= after_s + 1e-12:
                first += period
            times = []  # the samples' times, summed as a scan of every sample sums them
            while first <= duration_s + 1e-12:
                times.append(first)
                first += period
            index = first_sample(lambda i: holds(read(times[i])), len(times), self._config.sample_stride_max)
            if index is None:
                return None
            tau = times[index]
            return Stop(tau, readings[tau], min(tau + self._reaction_period_s, duration_s))
        # The bisection ends when the slowest moving pad is bracketed to ``tolerance_m``.
        slowest = min((v for v in (speed_at(x) for x in np.linspace(after_s, duration_s, 17)) if v > 0),
                      default=self._motion.press_speed_m_per_s)
        tau = first_event(lambda x: holds(read(x)), after_s, duration_s,
                          lambda x: self._config.scan_step_m / max(speed_at(x), 1e-6),
                          self._config.tolerance_m / max(slowest, 1e-6))
        if tau is None:
            return None
        sample_s, reading = min(next_sample(tau), duration_s), readings[tau]
        if sample_s > tau and holds(read(sample_s)):
            reading = readings[sample_s]
        else:  # a contact that comes and goes between samples stays the one found
            sample_s = tau
        return Stop(sample_s, reading, min(sample_s + self._reaction_period_s, duration_s))

    # -- one action ------------------------------------------------------------------

    def execute(self, action: TouchAction | PinchAction, *, pose: GripperPose, q_arm: np.ndarray,
                q_fingers: np.ndarray, t_s: float = 0.0) -> Execution:
        """Execute ``action``, starting at robot time ``t_s``, from the commanded gripper
        ``pose`` with the arm at ``q_arm`` and the fingers at ``q_fingers`` (see the module
        docstring)."""
        q_arm = np.asarray(q_arm, float)
        q_fingers = np.asarray(q_fingers, float)
        timeline = _Timeline(start_s=float(t_s))
        samples: list = []
        try:
            plan = plan_action(action, pose, float(q_fingers.sum()), self._obstacle, self._envelope, self._motion)
            check_reachable(plan, self._kinematics, q_arm, self._motion, samples=samples)
        except MotionRejected as rejection:
            result = ActionResult(action, Outcome.REJECTED, reason=str(rejection))
            return Execution(result, (Keyframe(0.0, Phase.DONE, q_arm, q_fingers),), pose, q_arm, q_fingers)
        joints = JointPath(samples)
        t = self._transit(timeline, plan, joints, q_fingers)
        line = LineJoints(joints, plan.guarded, plan.transit.duration_s)
        if isinstance(action, TouchAction):
            return self._touch(timeline, plan, line, t)
        return self._pinch(timeline, plan, line, t)

    def _transit(self, timeline: _Timeline, plan: ActionPlan, joints: JointPath, q_fingers: np.ndarray) -> float:
        """The transit's keyframes; returns when the guarded line begins (the transit's end,
        or the fingers', if later)."""
        speed = self._motion.finger_speed_m_per_s / 2.0
        ramps = [FingerRamp(float(q), plan.opening_m / 2.0, plan.fingers_from_s, speed) for q in q_fingers]
        end = max(plan.transit.duration_s, *(ramp.end_time_s for ramp in ramps))
        for t in np.arange(0.0, end, self._config.frame_period_s):
            timeline.add(t, Phase.TRANSIT, joints.at(min(t, plan.transit.duration_s)),
                         [ramp.at(t)[0] for ramp in ramps])
        return end

    def _guarded_stop(self, timeline: _Timeline, plan: ActionPlan, line: LineJoints, t_start: float,
                      unsensed_limit_n: float) -> Stop | None:
        """The guarded line's stop on the first taxel contact or unsensed push."""
        guarded = plan.guarded
        fingers = np.full(2, plan.opening_m / 2.0)
        return self._find_stop(
            timeline, Phase.GUARDED, t_start, guarded.duration_s,
            lambda tau: (line.at(guarded.pose_at(guarded.t0_s + tau)), fingers),
            lambda r: r.frame.in_contact or r.unsensed_force_n > unsensed_limit_n,
            speed_at=lambda tau: _path_speed(guarded, tau))

    def _taxels_W(self, q_arm: np.ndarray, q_fingers: np.ndarray, pad) -> np.ndarray:
        return self._recorder.taxels_W(ExecutorInputs(0.0, None, None, q_arm, q_fingers), pad)

    @staticmethod
    def _blocked_note(unsensed_n: float) -> str:
        return ("stopped where something no taxel senses blocked the gripper (a finger link or a pad's rim; "
                f"{unsensed_n:.1f} N)")

    def _touch(self, timeline: _Timeline, plan: ActionPlan, line: LineJoints, t0: float) -> Execution:
        motion = self._motion
        action = plan.action
        fingers = np.full(2, plan.opening_m / 2.0)
        recording = Recording(sweep_start_W={
            LEADING_PAD: self._taxels_W(line.at(plan.guarded.start), fingers, LEADING_PAD)})
        height_limit_n = motion.touch_force_limit_n(float(action.start_W[2]))
        stop = self._guarded_stop(timeline, plan, line, t0, min(motion.unsensed_force_n, height_limit_n))
        halt = plan.guarded.duration_s if stop is None else stop.halt_s
        stop_pose = plan.guarded.pose_at(plan.guarded.t0_s + halt)
        q_stop, t = line.at(stop_pose), t0 + halt
        blocked, note = False, ""
        if stop is not None and stop.reading.frame.in_contact:
            recording = replace(recording, stops=((stop.reading.frame, (LEADING_PAD,)),))
            # On along the same line, slowly, until the push or the cap (see ActionSequencer._during_press).
            press = CartesianPath.through(stop_pose, [(stop_pose.moved(plan.direction_W * motion.touch_indentation_cap_m),
                                                       motion.press_speed_m_per_s)], motion)
            press_joints = self._path_joints(line, q_stop, press)

            def pushed(r: ProbeReading) -> bool:
                push_n = float(np.linalg.norm(r.frame.forces_W.sum(axis=0))) + r.unsensed_force_n
                return push_n >= height_limit_n or r.unsensed_force_n > motion.unsensed_force_n

            speed = motion.press_speed_m_per_s
            pressed = self._find_stop(timeline, Phase.PRESS, t, press.duration_s,
                                      lambda tau: (press_joints(tau), fingers), pushed,
                                      speed_at=lambda tau: speed, on_samples=True)
            halt = press.duration_s if pressed is None else pressed.halt_s
            if pressed is not None and pressed.reading.unsensed_force_n > motion.unsensed_force_n:
                blocked = True
                note = ("the press stopped where something no taxel senses pushed back (a finger link or a "
                        f"pad's rim; {pressed.reading.unsensed_force_n:.1f} N)")
            elif pressed is not None:
                recording = replace(recording, stops=recording.stops + ((pressed.reading.frame, None),))
            stop_pose, q_stop, t = press.pose_at(press.t0_s + halt), press_joints(halt), t + halt
        elif stop is not None:
            blocked, note = True, self._blocked_note(stop.reading.unsensed_force_n)
        return self._finish(timeline, plan, line, recording, stop_pose, q_stop, fingers, t, blocked=blocked,
                            note=note)

    def _pinch(self, timeline: _Timeline, plan: ActionPlan, line: LineJoints, t0: float) -> Execution:
        motion = self._motion
        fingers = np.full(2, plan.opening_m / 2.0)
        recording = Recording(sweep_start_W={pad: self._taxels_W(line.at(plan.guarded.start), fingers, pad)
                                             for pad in TIP_PADS})
        stop = self._guarded_stop(timeline, plan, line, t0, motion.unsensed_force_n)
        halt = plan.guarded.duration_s if stop is None else stop.halt_s
        stop_pose = plan.guarded.pose_at(plan.guarded.t0_s + halt)
        q_stop, t = line.at(stop_pose), t0 + halt
        touched = stop is not None and stop.reading.frame.in_contact
        blocked, note = False, ""
        if stop is not None and not touched:
            blocked, note = True, self._blocked_note(stop.reading.unsensed_force_n)
        lift = np.zeros(3)
        if touched:
            frame = stop.reading.frame
            recording = replace(recording, stops=((frame, TIP_PADS),))
            if any(frame.contact[frame.pad(*pad)].any() for pad in TIP_PADS):
                lift[2] = motion.tip_lift_m
        # The descent's rays end here; the closing's start where the lift ends.
        starts = dict(recording.sweep_start_W)
        starts.update({pad: self._taxels_W(q_stop, fingers, pad) + lift for pad in INNER_PADS})
        recording = replace(recording, sweep_start_W=starts,
                            sweep_end_W={pad: self._taxels_W(q_stop, fingers, pad) for pad in TIP_PADS})
        if lift[2]:
            up = CartesianPath.through(stop_pose, [(stop_pose.moved(lift), motion.descent_speed_m_per_s)], motion)
            t += up.duration_s
            stop_pose = up.end
            q_stop = self._path_joints(line, q_stop, up)(up.duration_s)
            timeline.add(t, Phase.CLOSING, q_stop, fingers)
        segments = closing_segments(stop_pose.p_WG, stop_pose.yaw_rad, tuple(fingers), self._obstacle,
                                    self._geometry, motion)
        closing = self._close(timeline, q_stop, [FingerSchedule(float(q), steps) for q, steps in zip(fingers, segments)],
                              t, recording, squeezing=False)
        fingers, t, recording, touching, stop_note, stop_blocked = closing
        blocked, note = blocked or stop_blocked, note or stop_note
        if all(touching) and not stop_note:
            # Both pads rest on the object: both squeeze, slowly, until each carries pinch_force_n.
            cap, speed = motion.pinch_squeeze_cap_m, motion.press_speed_m_per_s
            schedules = [FingerSchedule(float(q), ((max(0.0, float(q) - cap), speed),)) for q in fingers]
            fingers, t, recording, _, stop_note, stop_blocked = self._close(
                timeline, q_stop, schedules, t, recording, squeezing=True)
            blocked, note = blocked or stop_blocked, note or stop_note
        return self._finish(timeline, plan, line, recording, stop_pose, q_stop, fingers, t, blocked=blocked,
                            note=note)

    def _close(self, timeline: _Timeline, q_arm: np.ndarray, schedules: list[FingerSchedule], t0: float,
               recording: Recording, *, squeezing: bool):
        """Both fingers on their schedules from ``t0``: each stops on its inner pad's first
        contact (while squeezing: on ``pinch_force_n``), both on an unsensed push or a
        sideways push of the tips and outer pads (see ActionSequencer._during_closing).
        Returns the fingers' positions, the time, the recording, which fingers touch, and
        the note and blocked flag of a stop of both."""
        motion = self._motion
        held: list[float | None] = [None, None]
        touching = [False, False]
        duration = max(s.duration_s for s in schedules)

        def fingers_at(tau: float) -> np.ndarray:
            return np.array([h if h is not None else s.at(tau) for h, s in zip(held, schedules)])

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

        tau = 0.0
        while any(h is None for h in held) and tau < duration:
            stop = self._find_stop(
                timeline, Phase.CLOSING, t0, duration, lambda x: (q_arm, fingers_at(x)),
                lambda r: bool(both_stop(r)) or any(held[i] is None and pad_stops(r.frame, i) for i in range(2)),
                speed_at=lambda x: max(schedule.speed_at(x) for h, schedule in zip(held, schedules) if h is None),
                after_s=tau, on_samples=squeezing)
            if stop is None:
                tau = duration
                break
            note = both_stop(stop.reading)
            if note:
                return (fingers_at(stop.halt_s), t0 + stop.halt_s, recording, touching, note,
                        note.startswith("the closing stopped where something no taxel"))
            q_halt = fingers_at(stop.halt_s)
            for i in range(2):
                if held[i] is None and pad_stops(stop.reading.frame, i):
                    pad = (FINGERS[i], "inner")
                    held[i], touching[i] = float(q_halt[i]), True
                    # Keep this reading: the other finger may still move (ActionSequencer._during_closing).
                    recording = replace(recording, stops=recording.stops + ((stop.reading.frame, (pad,)),),
                                        sweep_end_W={**recording.sweep_end_W, pad: self._taxels_W(q_arm, q_halt, pad)})
            tau = stop.halt_s
        return fingers_at(tau), t0 + tau, recording, touching, "", False

    def _finish(self, timeline: _Timeline, plan: ActionPlan, line: LineJoints, recording: Recording,
                stop_pose: GripperPose, q_stop: np.ndarray, fingers: np.ndarray, t: float, *, blocked: bool,
                note: str) -> Execution:
        """Settle (the reading where the motion halted), record, open (a pinch) and retreat."""
        motion = self._motion
        action = plan.action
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
        retreat_joints = self._path_joints(line, q_stop, retreat)
        for tau in np.arange(0.0, retreat.duration_s, self._config.frame_period_s):
            timeline.add(t + tau, Phase.RETREAT, retreat_joints(tau), fingers)
        t += retreat.duration_s
        q_end = retreat_joints(retreat.duration_s)
        timeline.add(t, Phase.DONE, q_end, fingers)
        result = replace(result, sim_duration_s=t, reason=result.reason or note)
        return Execution(result, tuple(timeline.frames), retreat.end, q_end, fingers.copy(), timeline.readings)
