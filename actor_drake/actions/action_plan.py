"""Turn a touch or pinch into checked motions: transit, guarded move, retreat.

``plan_action`` either returns an :class:`ActionPlan` or raises
:class:`~actor_drake.actions.motion.MotionRejected` with the reason, before anything
moves. It rejects starts inside the object's bounding box, fingertips driven into
the table, touches whose gripper body would reach the box before the pad does (a
touch's line is otherwise cut where the body would come within ``clearance_m`` of
the box: :func:`touch_line`, for many touches at once :func:`touch_lines`), transits
that cannot avoid the box, and motions the arm cannot follow (checked by running
differential IK along the whole nominal motion, see
:meth:`~actor_drake.actions.arm_kinematics.ArmKinematics.track`).

A pinch's descent is shortened, not rejected, where it would bring the fingertips
too near the table or the gripper body onto the box: its depth is a most.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from actor_drake.actions.motion import (R_WG, Aabb, CartesianPath, GripperEnvelope, GripperPose,
                                        MotionConfig, MotionRejected, box_corners, check_above_table,
                                        check_body_clear, guarded_waypoints, max_clear_travel,
                                        pinch_pose, plan_transit)
from actor_drake.actions.types import PinchAction, TouchAction

#: The touch convention's leading pad (finger, pad).
LEADING_PAD_KEY = ("left", "outer")



@dataclass(frozen=True)
class ActionPlan:
    """The motions of one action. Paths start at time 0; the executor shifts them."""

    action: TouchAction | PinchAction
    #: From the current commanded pose to the start pose.
    transit: CartesianPath
    #: The guarded straight line (a touch's push, a pinch's descent).
    guarded: CartesianPath
    #: Unit direction of the guarded line in W.
    direction_W: np.ndarray
    #: Finger opening held from the transit to the guarded move's end.
    opening_m: float
    #: When, after the transit's start, the fingers may move to ``opening_m``.
    fingers_from_s: float = 0.0

    @property
    def start(self) -> GripperPose:
        return self.guarded.start

    def retreat_from(self, stop: GripperPose, config: MotionConfig) -> CartesianPath:
        """Back to the start pose along the guarded line, at full speed."""
        return CartesianPath.through(stop, [(self.start, config.max_speed_m_per_s)], config)


def _chain(*paths: CartesianPath) -> CartesianPath:
    return CartesianPath(tuple(segment for path in paths for segment in path.segments))


def plan_action(action: TouchAction | PinchAction, current: GripperPose, current_opening_m: float,
                obstacle: Aabb, envelope: GripperEnvelope, config: MotionConfig,
                kinematics=None, q_now: np.ndarray | None = None) -> ActionPlan:
    """Plan ``action`` from the commanded pose ``current``; raise MotionRejected if unsafe.

    ``kinematics`` (an :class:`~actor_drake.actions.arm_kinematics.ArmKinematics`) and
    the arm's joint angles ``q_now`` enable the reachability check.
    """
    if isinstance(action, TouchAction):
        plan = _plan_touch(action, current, current_opening_m, obstacle, envelope, config)
    elif isinstance(action, PinchAction):
        plan = _plan_pinch(action, current, current_opening_m, obstacle, envelope, config)
    else:
        raise TypeError(f"not a tactile action: {type(action).__name__}")
    if kinematics is not None and q_now is not None:
        check_reachable(plan, kinematics, q_now, config)
    return plan


def check_reachable(plan: ActionPlan, kinematics, q_now: np.ndarray, config: MotionConfig, *,
                    samples: list | None = None) -> None:
    """Raise MotionRejected unless the arm, from joint angles ``q_now``, follows the whole
    plan (transit, guarded line, retreat from its end) by differential IK; ``samples``
    receives the tracked ``(t, q)`` (see ArmKinematics.track)."""
    whole = _chain(plan.transit, plan.guarded, plan.retreat_from(plan.guarded.end, config))
    tracked = kinematics.track(q_now, whole) if samples is None else kinematics.track(q_now, whole, samples=samples)
    if not tracked.ok:
        raise MotionRejected(f"unreachable: {tracked.reason}")


def _plan_touch(action: TouchAction, current: GripperPose, current_opening_m: float,
                obstacle: Aabb, envelope: GripperEnvelope, config: MotionConfig) -> ActionPlan:
    if obstacle.contains(action.start_W):
        raise MotionRejected("touch start inside the object's bounding box")
    if action.max_travel_m <= 0:
        raise MotionRejected("touch travel must be positive")
    start, entry, travel = touch_line(action, obstacle, envelope, config)
    guarded = CartesianPath.through(start, guarded_waypoints(
        start, action.direction_W, travel, entry, config.guarded_speed_m_per_s, config),
        config)
    check_body_clear(guarded.segments, envelope, obstacle, config, "the touch")
    opening = config.touch_opening_m
    transit = plan_transit(current, start, obstacle, envelope, current_opening_m, opening, config)
    return ActionPlan(action, CartesianPath.through(current, transit.waypoints, config), guarded,
                      action.direction_W.copy(), opening, transit.fingers_from_s)


def touch_line(action: TouchAction, obstacle: Aabb, envelope: GripperEnvelope,
               config: MotionConfig) -> tuple[GripperPose, float | None, float]:
    """The start pose of a touch's guarded line, where along it the pad meets the box
    (None: never) and how far it may run; raises MotionRejected if the touch cannot be
    made (fingertips at the table, the body reaching the box first). The one feasibility
    rule for touches: the executor plans with it and the planner's sampler filters by it
    (:func:`actor_drake.planning.action_space.executable_touch_travel_m`), both through
    :func:`touch_lines`."""
    lines = touch_lines(action.start_W[None], action.direction_W[None], np.array([action.max_travel_m]),
                        obstacle, envelope, config)
    if lines.reasons[0]:
        raise MotionRejected(lines.reasons[0])
    entry = float(lines.entry_m[0])
    return (GripperPose(lines.p_WG[0], float(lines.yaw_rad[0])), None if np.isnan(entry) else entry,
            float(lines.travel_m[0]))


@dataclass(frozen=True)
class TouchLines:
    """The guarded lines of several touches (see :func:`touch_lines`)."""

    #: G's origin (N, 3) and yaw (N,) at each line's start.
    p_WG: np.ndarray
    yaw_rad: np.ndarray
    #: How far the leading pad travels before it meets the box (NaN: never).
    entry_m: np.ndarray
    #: How far the line may run (``max_travel_m``, cut short of the body meeting the box).
    travel_m: np.ndarray
    #: Why each touch cannot be made, "" where it can.
    reasons: tuple[str, ...]

    @property
    def feasible(self) -> np.ndarray:
        return np.array([not reason for reason in self.reasons], dtype=bool)


@functools.lru_cache(maxsize=8)
def _leading_pad_frame_G(geometry, opening_m: float) -> np.ndarray:
    """``X_GP`` of the touch's leading pad (read-only; the planner asks for it at every draw)."""
    X_GP = geometry.pad_frames_G(opening_m)[LEADING_PAD_KEY]
    X_GP.setflags(write=False)
    return X_GP


def touch_lines(starts_W: np.ndarray, directions_W: np.ndarray, max_travels_m: np.ndarray, obstacle: Aabb,
                envelope: GripperEnvelope, config: MotionConfig) -> TouchLines:
    """:func:`touch_line` for many touches at once, in arrays (the planner filters its
    candidates by it): ``(N, 3)`` starts, ``(N, 3)`` unit horizontal directions (as
    :class:`~actor_drake.actions.types.TouchAction` holds them), ``(N,)`` travels. The start pose with the leading pad centred on ``start_W``
    (:func:`~actor_drake.actions.motion.touch_pose`), the fingertips above the table,
    the pad's entry into the box (the nearest of the rays from its centre and corners)
    and the travel until the gripper body would come within ``clearance_m`` of the box
    (sampled every 2 mm); a touch whose body would get there before its pad reaches the
    box, or at once, cannot be made. (:class:`TouchLineRule` holds the same rule for one
    box, to be applied many times.)"""
    return TouchLineRule(obstacle, envelope, config).lines(starts_W, directions_W, max_travels_m)


class TouchLineRule:
    """:func:`touch_lines` for one box, gripper and config, with what does not depend on the
    touches worked out once: the planner's sampler applies it a few draws at a time, several
    times per decision, where the setting up would cost as much as the rule."""

    def __init__(self, obstacle: Aabb, envelope: GripperEnvelope, config: MotionConfig):
        from actor_drake.tactile.layout import OUTER_PAD

        self._obstacle, self._config, self._geometry = obstacle, config, envelope.geometry
        X_GP = _leading_pad_frame_G(envelope.geometry, config.touch_opening_m)
        self._p_GP, self._R_GP = X_GP[:3, 3], X_GP[:3, :3]
        # The leading pad's face: its centre and corners.
        half_x, half_y = OUTER_PAD.size_m[0] / 2.0, OUTER_PAD.size_m[1] / 2.0
        self._offsets_P = np.array([[0, 0, 0], [half_x, half_y, 0], [half_x, -half_y, 0],
                                    [-half_x, half_y, 0], [-half_x, -half_y, 0]], dtype=float)
        self._inflated = obstacle.inflated(config.clearance_m)
        self._body_corners_G = box_corners(envelope.body_lower_G, envelope.body_upper_G)
        self._steps: dict[float, np.ndarray] = {}

    def _steps_to(self, travel_m: float) -> np.ndarray:
        """The body's samples along a line of ``travel_m``: every 2 mm, both ends included."""
        steps = self._steps.get(travel_m)
        if steps is None:
            steps = np.linspace(0.0, travel_m, max(2, int(np.ceil(travel_m / 0.002)) + 1))
            if len(self._steps) < 8:  # the planner's touches share one travel; others are not kept
                self._steps[travel_m] = steps
        return steps

    def _level_ray_entries(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """``Aabb.ray_entries`` of rays ``(N, K, 3)`` along horizontal ``(N, 3)`` directions, to
        the bit: a vertical slab test per ray and the distances in x and y alone (the z axis,
        parallel, adds -inf to the nearest and +inf to the farthest slab distance). Call it
        with division warnings off (a direction parallel to an axis divides by 0)."""
        lower, upper = self._obstacle.lower, self._obstacle.upper
        o, d = origins[..., :2], directions[:, None, :2]
        t1 = (lower[:2] - o) / d
        t2 = (upper[:2] - o) / d
        parallel = np.abs(d) < 1e-12
        z = origins[..., 2]
        outside = (parallel & ~((o >= lower[:2]) & (o <= upper[:2]))).any(axis=-1) | ~((z >= lower[2]) & (z <= upper[2]))
        t_near = np.where(parallel, -np.inf, np.minimum(t1, t2)).max(axis=-1)
        t_far = np.where(parallel, np.inf, np.maximum(t1, t2)).min(axis=-1)
        t_enter = np.maximum(t_near, 0.0)
        return np.where(outside | (t_far < t_enter), np.nan, t_enter)

    def lines(self, starts_W: np.ndarray, directions_W: np.ndarray, max_travels_m: np.ndarray) -> TouchLines:
        with np.errstate(divide="ignore", invalid="ignore"):
            return self._lines(starts_W, directions_W, max_travels_m)

    def _lines(self, starts_W: np.ndarray, directions_W: np.ndarray, max_travels_m: np.ndarray) -> TouchLines:
        geometry, config = self._geometry, self._config
        starts = np.asarray(starts_W, dtype=float).reshape(-1, 3)
        directions = np.asarray(directions_W, dtype=float).reshape(-1, 3)
        max_travel = np.asarray(max_travels_m, dtype=float).reshape(-1)
        n = len(starts)
        yaw = np.arctan2(directions[:, 1], directions[:, 0])
        R = R_WG(yaw)
        p_WG = starts - R @ self._p_GP
        reasons = [""] * n

        # The fingertips above the table (the one message, from the scalar check).
        low = p_WG[:, 2] - geometry.tcp_z_m < config.table_clearance_m - 1e-9
        if low.any():
            for i in np.flatnonzero(low):
                try:
                    check_above_table([GripperPose(p_WG[i], float(yaw[i]))], geometry, config, "the touch")
                except MotionRejected as rejection:
                    reasons[i] = str(rejection)

        # Where the leading pad's face enters the box: rays from its centre and corners.
        origins = starts[:, None, :] + np.einsum("nij,kj->nki", R @ self._R_GP, self._offsets_P)
        level = not directions[:, 2].any()
        entries = (self._level_ray_entries(origins, directions) if level
                   else self._obstacle.ray_entries(origins, directions[:, None, :]))
        missed = np.isnan(entries)
        entry = np.where(missed.all(axis=1), np.nan, np.where(missed, np.inf, entries).min(axis=1))

        # How far the body may go: sampled every 2 mm up to max_travel_m, against the box
        # inflated by the clearance.
        inflated = self._inflated
        corners = np.einsum("kj,nij->nki", self._body_corners_G, R)
        c_min, c_max = corners.min(axis=1), corners.max(axis=1)
        travel = max_travel.copy()
        # A horizontal line keeps the body at one height: its vertical test is one per touch
        # (the same sums as at every sample, as each adds 0 to the height).
        axes = slice(0, 2) if level else slice(0, 3)
        if level:
            in_height = (c_min[:, 2] + p_WG[:, 2] <= inflated.upper[2]) & (c_max[:, 2] + p_WG[:, 2] >= inflated.lower[2])
        if n and (max_travel == max_travel[0]).all():
            groups = [(max_travel[0], slice(None))]  # the planner's touches share one travel
        else:
            groups = [(value, np.flatnonzero(max_travel == value)) for value in np.unique(max_travel)]
        for value, group in groups:  # one sampling per distinct travel
            steps = self._steps_to(float(value))
            p = p_WG[group, None, axes] + steps[None, :, None] * directions[group, None, axes]
            hits = ((c_min[group, None, axes] + p <= inflated.upper[axes])
                    & (c_max[group, None, axes] + p >= inflated.lower[axes])).all(axis=-1)
            if level:
                hits &= in_height[group, None]
            first = hits.argmax(axis=1)
            travel[group] = np.where(hits.any(axis=1), np.where(first > 0, steps[np.maximum(first - 1, 0)], 0.0), value)
        before_pad = ~np.isnan(entry) & (travel < entry)
        at_once = ~before_pad & (travel <= 1e-4)
        for i in np.flatnonzero(before_pad | at_once):
            if not reasons[i]:
                reasons[i] = ("the gripper body would hit the object's bounding box before the pad reaches it"
                              if before_pad[i] else "the gripper body would hit the object's bounding box during the touch")
        return TouchLines(p_WG, yaw, entry, travel, tuple(reasons))


def pinch_depth_m(action: PinchAction, obstacle: Aabb, envelope: GripperEnvelope, config: MotionConfig) -> float:
    """How far a pinch descends: its ``depth_m`` at most, short of the table and with the
    gripper body kept ``clearance_m`` above the box. The one depth rule for pinches: the
    executor plans with it and the planner's virtual sensor casts its rays with it
    (:func:`actor_drake.planning.action_space.executable_pinch_depth_m`), both through
    :func:`pinch_depths_m`."""
    return float(pinch_depths_m(action.start_W[None, :], np.array([action.yaw_rad]), np.array([action.depth_m]),
                                obstacle, envelope, config)[0])


def pinch_depths_m(starts_W: np.ndarray, yaws_rad: np.ndarray, depths_m: np.ndarray, obstacle: Aabb,
                   envelope: GripperEnvelope, config: MotionConfig) -> np.ndarray:
    """:func:`pinch_depth_m` of many pinches at once, ``(N, 3)`` starts, ``(N,)`` yaws and
    depths: the descent sampled every 2 mm (the samples of
    :func:`~actor_drake.actions.motion.max_clear_travel`, to the last bit), the body's box
    against the box inflated by the clearance, the depth the last clear sample."""
    from actor_drake.actions.motion import R_WG, box_corners, wrap_angle

    starts = np.asarray(starts_W, dtype=float).reshape(-1, 3)
    yaws = np.asarray(yaws_rad, dtype=float).reshape(-1)
    depth = np.minimum(np.asarray(depths_m, dtype=float).reshape(-1), starts[:, 2] - config.table_clearance_m)
    if not len(starts):
        return depth
    inflated = obstacle.inflated(config.clearance_m)
    p_WG = starts + np.array([0.0, 0.0, envelope.geometry.tcp_z_m])
    corners_G = box_corners(envelope.body_lower_G, envelope.body_upper_G)
    corners = np.stack([corners_G @ R.T for R in R_WG(wrap_angle(yaws))])
    # np.linspace(0, depth, count) per pinch: j * (depth / (count - 1)), the last one depth.
    count = np.maximum(2, np.ceil(depth / 0.002).astype(int) + 1)
    j = np.arange(count.max())
    steps = j[None, :] * (depth / (count - 1))[:, None]
    steps[np.arange(len(depth)), count - 1] = depth
    valid = j[None, :] < count[:, None]
    p = p_WG[:, None, :] + steps[..., None] * np.array([0.0, 0.0, -1.0])
    # Adding one offset to every corner keeps their order, so the box's bounds move with it.
    hits = inflated.overlaps(corners.min(axis=1)[:, None, :] + p, corners.max(axis=1)[:, None, :] + p) & valid
    first = np.argmax(hits, axis=1)
    previous = steps[np.arange(len(depth)), np.maximum(first - 1, 0)]
    return np.where(hits.any(axis=1), np.where(first > 0, previous, 0.0), depth)


def _plan_pinch(action: PinchAction, current: GripperPose, current_opening_m: float,
                obstacle: Aabb, envelope: GripperEnvelope, config: MotionConfig) -> ActionPlan:
    geometry = envelope.geometry
    if obstacle.contains(action.start_W):
        raise MotionRejected("pinch start inside the object's bounding box")
    start = pinch_pose(action, geometry)
    check_above_table([start], geometry, config, "the pinch")
    down = np.array([0.0, 0.0, -1.0])
    depth = pinch_depth_m(action, obstacle, envelope, config)
    opening = geometry.stroke_m
    f_lower, f_upper = envelope.fingers_box_G(opening)
    fingers_over_box = max_clear_travel(start, down, 1.0, f_lower, f_upper, obstacle) < 1.0
    entry = max(0.0, float(action.start_W[2] - obstacle.top_z)) if fingers_over_box else None
    guarded = CartesianPath.through(start, guarded_waypoints(
        start, down, max(depth, 1e-4), entry, config.descent_speed_m_per_s, config), config)
    transit = plan_transit(current, start, obstacle, envelope, current_opening_m, opening, config)
    return ActionPlan(action, CartesianPath.through(current, transit.waypoints, config), guarded,
                      down, opening, transit.fingers_from_s)
