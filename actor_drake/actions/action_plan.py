"""Turn a touch or pinch into checked motions: transit, guarded move, retreat.

``plan_action`` either returns an :class:`ActionPlan` or raises
:class:`~actor_drake.actions.motion.MotionRejected` with the reason, before anything
moves. It rejects starts inside the object's bounding box, fingertips driven into
the table, touches whose gripper body would reach the box before the pad does (a
touch's line is otherwise cut where the body would come within ``clearance_m`` of
the box: :func:`touch_travel_m`), transits
that cannot avoid the box, and motions the arm cannot follow (checked by running
differential IK along the whole nominal motion, see
:meth:`~actor_drake.actions.arm_kinematics.ArmKinematics.track`).

A pinch's descent is shortened, not rejected, where it would bring the fingertips
too near the table or the gripper body onto the box: its depth is a most.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from actor_drake.actions.motion import (Aabb, CartesianPath, GripperEnvelope, GripperPose,
                                        MotionConfig, MotionRejected, check_above_table,
                                        check_body_clear, guarded_waypoints, max_clear_travel,
                                        pinch_pose, plan_transit, touch_pose)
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
        whole = _chain(plan.transit, plan.guarded, plan.retreat_from(plan.guarded.end, config))
        tracked = kinematics.track(q_now, whole)
        if not tracked.ok:
            raise MotionRejected(f"unreachable: {tracked.reason}")
    return plan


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
    (:func:`actor_drake.planning.action_space.executable_touch_travel_m`)."""
    start = touch_pose(action, config, envelope.geometry)
    check_above_table([start], envelope.geometry, config, "the touch")
    entry = _pad_entry(action, obstacle, envelope, config)
    return start, entry, touch_travel_m(action, start, entry, obstacle, envelope, config)


def touch_travel_m(action: TouchAction, start: GripperPose, entry_m: float | None, obstacle: Aabb,
                   envelope: GripperEnvelope, config: MotionConfig) -> float:
    """How far a touch's guarded line may run: its ``max_travel_m``, cut where the
    gripper body would come within ``clearance_m`` of the box (the pad stops at the
    first contact, which is at the box or inside it; the body stops with it). Raises
    MotionRejected if the body would reach that margin before the pad reaches the box."""
    limit = max_clear_travel(start, action.direction_W, action.max_travel_m, envelope.body_lower_G,
                             envelope.body_upper_G, obstacle.inflated(config.clearance_m))
    if entry_m is not None and limit < entry_m:
        raise MotionRejected("the gripper body would hit the object's bounding box before the pad reaches it")
    if limit <= 1e-4:
        raise MotionRejected("the gripper body would hit the object's bounding box during the touch")
    return limit


def _pad_entry(action: TouchAction, obstacle: Aabb, envelope: GripperEnvelope,
               config: MotionConfig) -> float | None:
    """How far the leading pad's face travels before any part of it meets the box
    (the nearest of the rays from its corners and centre), None if it never does."""
    from actor_drake.tactile.layout import OUTER_PAD

    X_GP = envelope.geometry.pad_frames_G(config.touch_opening_m)[LEADING_PAD_KEY]
    R_WP = touch_pose(action, config, envelope.geometry).rotation @ X_GP[:3, :3]
    half_x, half_y = OUTER_PAD.size_m[0] / 2.0, OUTER_PAD.size_m[1] / 2.0
    offsets_P = np.array([[0, 0, 0], [half_x, half_y, 0], [half_x, -half_y, 0],
                          [-half_x, half_y, 0], [-half_x, -half_y, 0]], dtype=float)
    entries = [obstacle.ray_entry(action.start_W + R_WP @ offset, action.direction_W)
               for offset in offsets_P]
    entries = [e for e in entries if e is not None]
    return min(entries) if entries else None


def pinch_depth_m(action: PinchAction, obstacle: Aabb, envelope: GripperEnvelope, config: MotionConfig) -> float:
    """How far a pinch descends: its ``depth_m`` at most, short of the table and with the
    gripper body kept ``clearance_m`` above the box. The one depth rule for pinches: the
    executor plans with it and the planner's virtual sensor casts its rays with it
    (:func:`actor_drake.planning.action_space.executable_pinch_depth_m`)."""
    start = pinch_pose(action, envelope.geometry)
    depth = min(action.depth_m, action.start_W[2] - config.table_clearance_m)
    return max_clear_travel(start, np.array([0.0, 0.0, -1.0]), depth, envelope.body_lower_G,
                            envelope.body_upper_G, obstacle.inflated(config.clearance_m))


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
