"""Pure motion planning: poses, boxes, straight lines, transit, guarded moves, action checks."""

import numpy as np
import pytest

from actor_drake.actions.action_plan import plan_action
from actor_drake.actions.motion import (Aabb, CartesianPath, GripperEnvelope, GripperPose,
                                        MotionConfig, MotionRejected, R_WG, guarded_waypoints,
                                        plan_transit, segment_to, swept_hits, touch_pose, wrap_angle)
from actor_drake.actions.types import PinchAction, TouchAction
from actor_drake.tactile.layout import DEFAULT_GRIPPER

CONFIG = MotionConfig()
# The 2F-140 model's body (housing and knuckle rail) in G.
ENVELOPE = GripperEnvelope([-0.091, -0.032, 0.0], [0.091, 0.032, 0.125])
CAN = Aabb([-0.033, -0.033, 0.0], [0.033, 0.033, 0.115])


def test_fingers_down_rotation():
    for yaw in (0.0, 0.7, -2.5):
        R = R_WG(yaw)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.isclose(np.linalg.det(R), 1.0)
        np.testing.assert_allclose(R[:, 2], [0, 0, -1])
        np.testing.assert_allclose(R[:, 0], [np.cos(yaw), np.sin(yaw), 0], atol=1e-12)


def test_touch_pose_puts_the_leading_pad_on_the_start_facing_the_direction():
    action = TouchAction(start_W=[-0.1, 0.05, 0.08], direction_W=[1, 1, 0])
    pose = touch_pose(action, CONFIG)
    X_GP = DEFAULT_GRIPPER.pad_frames_G(CONFIG.touch_opening_m)[("left", "outer")]
    X_WP = pose.matrix() @ X_GP
    np.testing.assert_allclose(X_WP[:3, 3], action.start_W, atol=1e-12)
    np.testing.assert_allclose(X_WP[:3, 2], action.direction_W, atol=1e-12)


def test_box_ray_entry():
    assert CAN.ray_entry([-0.1, 0, 0.05], [1, 0, 0]) == pytest.approx(0.067)
    assert CAN.ray_entry([-0.1, 0.05, 0.05], [1, 0, 0]) is None
    assert CAN.ray_entry([0, 0, 0.05], [1, 0, 0]) == 0.0
    d = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    assert CAN.ray_entry([-0.1, -0.1, 0.05], d) == pytest.approx(0.067 * np.sqrt(2))


def test_path_keeps_the_speed_cap_and_interpolates():
    start = GripperPose([0, 0, 0.5], 0.0)
    end = GripperPose([0.3, 0.0, 0.5], np.pi / 2)
    path = CartesianPath.through(start, [(end, 10.0)], CONFIG, t0_s=1.0)
    # Asking for 10 m/s gets the 250 mm/s safety limit.
    assert path.duration_s == pytest.approx(0.3 / CONFIG.max_speed_m_per_s)
    np.testing.assert_allclose(path.pose_at(0.0).p_WG, start.p_WG)
    np.testing.assert_allclose(path.pose_at(1.0 + path.duration_s / 2).p_WG, [0.15, 0, 0.5])
    assert path.pose_at(1.0 + path.duration_s / 2).yaw_rad == pytest.approx(np.pi / 4)
    np.testing.assert_allclose(path.pose_at(99.0).p_WG, end.p_WG)
    # A pure rotation is paced by the yaw rate.
    turn = segment_to(start, GripperPose(start.p_WG, 3.0), 0.25, CONFIG)
    assert turn.duration_s == pytest.approx(3.0 / CONFIG.max_yaw_rate_rad_per_s)


def test_transit_goes_over_the_box_never_through_it():
    current = GripperPose([-0.2, 0.0, 0.32], 0.0)
    target = GripperPose([0.2, 0.0, 0.32], np.pi)
    waypoints = plan_transit(current, target, CAN, ENVELOPE, 0.0, 0.0, CONFIG).waypoints
    assert len(waypoints) == 3  # up, over, down
    path = CartesianPath.through(current, waypoints, CONFIG)
    lower, upper = ENVELOPE.fingers_box_G(0.0)
    for segment in path.segments:
        assert not swept_hits(segment, lower, upper, CAN)
        assert not swept_hits(segment, ENVELOPE.body_lower_G, ENVELOPE.body_upper_G, CAN)
    # Far above the box, the transit is one straight line.
    high = GripperPose([-0.2, 0.0, 0.6], 0.0)
    assert len(plan_transit(high, high.moved([0.4, 0, 0]), CAN, ENVELOPE, 0.14, 0.14, CONFIG).waypoints) == 1


def test_guarded_move_slows_down_only_near_the_box():
    start = GripperPose([-0.2, 0, 0.3])
    waypoints = guarded_waypoints(start, [1, 0, 0], 0.2, 0.1, 0.05, CONFIG)
    (fast_end, fast), (slow_end, slow) = waypoints
    assert fast == CONFIG.max_speed_m_per_s and slow == 0.05
    assert fast_end.p_WG[0] == pytest.approx(-0.2 + 0.1 - CONFIG.guard_margin_m)
    assert slow_end.p_WG[0] == pytest.approx(0.0)
    assert guarded_waypoints(start, [1, 0, 0], 0.2, None, 0.05, CONFIG)[0][1] == CONFIG.max_speed_m_per_s


def test_unsafe_actions_are_rejected_with_a_reason():
    home = GripperPose([-0.1, 0.0, 0.7])
    cases = [
        (TouchAction(start_W=[0.0, 0.0, 0.05], direction_W=[1, 0, 0]), "inside the object"),
        (PinchAction(start_W=[0.0, 0.0, 0.1]), "inside the object"),
        (TouchAction(start_W=[-0.1, 0.0, 0.005], direction_W=[1, 0, 0]), "table"),
        # Low on the side of the can: the knuckle rail would sweep over its top.
        (TouchAction(start_W=[-0.1, 0.0, 0.03], direction_W=[1, 0, 0]), "gripper body"),
    ]
    for action, words in cases:
        with pytest.raises(MotionRejected, match=words):
            plan_action(action, home, 0.0, CAN, ENVELOPE, CONFIG)


def test_pinch_descent_stops_above_the_table_and_keeps_the_body_off_the_box():
    home = GripperPose([-0.1, 0.0, 0.7])
    plan = plan_action(PinchAction(start_W=[0, 0, 0.2], depth_m=0.5), home, 0.0, CAN, ENVELOPE, CONFIG)
    tcp_end = plan.guarded.end.p_WG[2] - DEFAULT_GRIPPER.tcp_z_m
    body_bottom = plan.guarded.end.p_WG[2] - ENVELOPE.body_upper_G[2]
    assert tcp_end >= CONFIG.table_clearance_m
    assert body_bottom >= CAN.top_z + CONFIG.clearance_m - 1e-3


def test_rotations_of_many_yaws_are_the_single_yaw_rotations_to_the_last_bit():
    """The planner's batch of candidates and the executor's one action must be judged on the
    very same numbers."""
    yaws = np.random.default_rng(0).uniform(-7.0, 7.0, 500)
    many = R_WG(yaws)
    assert many.shape == (500, 3, 3)
    assert all(np.array_equal(R, R_WG(float(yaw))) for R, yaw in zip(many, yaws))
    assert R_WG(np.zeros(0)).shape == (0, 3, 3)


def test_wrapping_many_angles_is_wrapping_each_to_the_last_bit():
    angles = np.random.default_rng(1).uniform(-20.0, 20.0, 300)
    many = wrap_angle(angles)
    assert all(many[i] == wrap_angle(float(a)) for i, a in enumerate(angles))
    assert isinstance(wrap_angle(3.5), float) and -np.pi <= wrap_angle(3.5 * np.pi) < np.pi


def _closing(center_xy, yaw_rad=0.0, q_m=(0.07, 0.07)):
    """Each finger's closing segments, as arrays of (q_m, speed) rows."""
    from actor_drake.actions.motion import closing_segments

    return [np.array(steps) for steps in closing_segments(np.array([*center_xy, 0.1]), yaw_rad, q_m, CAN,
                                                           DEFAULT_GRIPPER, MotionConfig())]


def test_a_centred_pinch_closes_fast_to_the_box_margin_then_at_the_guarded_speed():
    config = MotionConfig()
    fast, slow = config.closing_speed_m_per_s / 2, config.guarded_closing_speed_m_per_s / 2
    reach = 0.033 + config.guard_margin_m
    for yaw in (0.0, np.pi / 2):
        for steps in _closing((0.0, 0.0), yaw):
            np.testing.assert_allclose(steps, [[reach, fast], [0.0, slow]])


def test_a_pinch_off_the_box_closes_fast_where_its_fingers_cannot_meet_it():
    config = MotionConfig()
    fast, slow = config.closing_speed_m_per_s / 2, config.guarded_closing_speed_m_per_s / 2
    # Beside the box: the fingers (27 mm wide) pass 40 mm from its side.
    beside = 0.033 + 0.0135 + config.guard_margin_m + 0.005
    for steps in _closing((0.0, beside)):
        np.testing.assert_allclose(steps, [[0.0, fast]])
    # Centred 50 mm past the box's centre along the closing axis: the left finger never
    # meets it; the right one, 70 mm out, is already within the margin of the box's far
    # face (83 mm), crosses the box slowly and closes on fast beyond its near face (17 mm).
    left, right = _closing((0.05, 0.0))
    np.testing.assert_allclose(left, [[0.0, fast]])
    np.testing.assert_allclose(right, [[0.017, slow], [0.0, fast]])
    # Opened wider, it closes fast to the margin first.
    _, right = _closing((0.05, 0.0), q_m=(0.07, 0.1))
    np.testing.assert_allclose(right, [[0.083 + config.guard_margin_m, fast], [0.017, slow], [0.0, fast]])


@pytest.mark.parametrize("name", ["guarded_closing_speed_m_per_s", "closing_speed_m_per_s", "press_speed_m_per_s"])
@pytest.mark.parametrize("value", [0.0, -0.05, float("nan")])
def test_a_motion_config_with_a_speed_that_is_not_positive_is_a_config_error(name, value):
    from actor_drake.errors import ConfigError

    with pytest.raises(ConfigError, match=name):
        MotionConfig(**{name: value})


@pytest.mark.parametrize("value", [-0.001, float("nan"), float("inf")])
def test_a_fingertip_lift_that_is_negative_or_not_finite_is_a_config_error(value):
    from actor_drake.errors import ConfigError

    with pytest.raises(ConfigError, match="tip_lift_m"):
        MotionConfig(tip_lift_m=value)
    assert MotionConfig(tip_lift_m=0.0).tip_lift_m == 0.0  # no lift: close where the descent stopped


def _touch_lines_by_definition(starts, directions, travels, box, envelope, config):
    """The touch rule written plainly, one touch at a time: the pad's entry by the box's own
    ray test from its centre and corners, the body's box swept every 2 mm in 3-D."""
    from actor_drake.actions.action_plan import _leading_pad_frame_G
    from actor_drake.actions.motion import R_WG, box_corners
    from actor_drake.tactile.layout import OUTER_PAD

    X_GP = _leading_pad_frame_G(envelope.geometry, config.touch_opening_m)
    hx, hy = OUTER_PAD.size_m[0] / 2.0, OUTER_PAD.size_m[1] / 2.0
    offsets = np.array([[0, 0, 0], [hx, hy, 0], [hx, -hy, 0], [-hx, hy, 0], [-hx, -hy, 0]], dtype=float)
    inflated = box.inflated(config.clearance_m)
    entries, travel_out = [], []
    for start, direction, travel in zip(starts, directions, travels):
        R = R_WG(np.array([np.arctan2(direction[1], direction[0])]))
        p_WG = start - R @ X_GP[:3, 3]
        origins = start[None, :] + np.einsum("nij,kj->nki", R @ X_GP[:3, :3], offsets)
        hits = box.ray_entries(origins, direction[None, None, :])
        entries.append(np.nan if np.isnan(hits).all() else np.nanmin(hits))
        corners = np.einsum("kj,nij->nki", box_corners(envelope.body_lower_G, envelope.body_upper_G), R)
        steps = np.linspace(0.0, travel, max(2, int(np.ceil(travel / 0.002)) + 1))
        p = p_WG[:, None, :] + steps[None, :, None] * direction[None, None, :]
        inside = inflated.overlaps(corners.min(axis=1)[:, None, :] + p, corners.max(axis=1)[:, None, :] + p)[0]
        first = int(np.argmax(inside))
        travel_out.append((steps[first - 1] if first > 0 else 0.0) if inside.any() else travel)
    return np.array(entries), np.array(travel_out)


@pytest.mark.parametrize("axis_aligned", [False, True])
def test_the_prepared_touch_rule_is_the_rule_by_definition_to_the_last_bit(axis_aligned):
    """TouchLineRule (the sampler applies it many times per decision, with its horizontal
    shortcuts) gives the entries and travels of the plain definition, bit for bit: along
    random and axis-aligned directions, from starts below, level with and above the box."""
    from actor_drake.actions.action_plan import TouchLineRule, touch_lines

    rng = np.random.default_rng(5)
    box = Aabb([-0.04, -0.03, 0.0], [0.04, 0.03, 0.16])
    envelope, config = GripperEnvelope(*DEFAULT_GRIPPER.body_box_G(), DEFAULT_GRIPPER), MotionConfig()
    n = 120
    angle = rng.choice([0.0, np.pi / 2, np.pi, -np.pi / 2], n) if axis_aligned else rng.uniform(-np.pi, np.pi, n)
    directions = np.column_stack([np.cos(angle), np.sin(angle), np.zeros(n)])
    starts = np.column_stack([-0.12 * directions[:, :2] + rng.uniform(-0.05, 0.05, (n, 2)),
                              rng.uniform(-0.02, 0.25, n)])
    travels = rng.choice([0.24, 0.13], n) * rng.choice([1.0, rng.uniform(0.5, 1.0)], n)
    lines = TouchLineRule(box, envelope, config).lines(starts, directions, travels)
    entries, travel = _touch_lines_by_definition(starts, directions, travels, box, envelope, config)
    assert np.array_equal(lines.entry_m, entries, equal_nan=True)
    assert np.array_equal(lines.travel_m, travel)
    assert 10 < lines.feasible.sum() < n and np.isfinite(entries).sum() > 10  # both kinds were met
    again = touch_lines(starts, directions, travels, box, envelope, config)
    assert again.reasons == lines.reasons and np.array_equal(again.travel_m, lines.travel_m)
