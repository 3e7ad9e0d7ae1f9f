import numpy as np
import pytest

from actor_drake.actions.types import ActionResult, Outcome, PinchAction, TouchAction
from actor_drake.errors import ConfigError
from actor_drake.planning.gain_calibration import (GainCalibrationConfig, GainRecord, action_signature,
                                                   candidate_factors, kind_factors, region_factors, robot_seconds)
from actor_drake.planning.nbt import CandidateSet, choose_next_best_touch, expected_information_gain
from actor_drake.planning.occupancy import make_grid
from actor_drake.planning.planner import PlannerConfig, make_planner
from actor_drake.planning.sensor_model import touch_rays

BOX = [[-0.04, -0.04], [0.04, 0.04]]
CENTER = np.zeros(2)


def _record(action, *, predicted=10.0, realised=5.0, blocked=False, rejected=False, robot_s=2.0):
    kind, point, angle = action_signature(action)
    return GainRecord(kind=kind, point_W=tuple(point), angle_rad=angle, predicted_bits=predicted, realised_bits=realised,
                      predicted_cells=predicted, realised_cells=realised, blocked=blocked, rejected=rejected,
                      robot_s=robot_s)


def _candidates():
    return CandidateSet(
        # From +x at 10 cm; from +x 2 cm higher; from +x 5 cm higher; from +y (90 degrees round).
        touch_start_W=[[0.12, 0.0, 0.10], [0.12, 0.0, 0.12], [0.12, 0.0, 0.15], [0.0, 0.12, 0.10]],
        touch_direction_W=[[-1.0, 0, 0], [-1.0, 0, 0], [-1.0, 0, 0], [0, -1.0, 0]],
        touch_travel_m=[0.2] * 4,
        # The same bottom and yaw; 1 cm off at a yaw 0.3 rad (mod pi) apart; the same bottom
        # turned 90 degrees; 5 cm aside.
        pinch_start_W=[[0.0, 0.0, 0.3], [0.01, 0.0, 0.3], [0.0, 0.0, 0.3], [0.05, 0.0, 0.3]],
        pinch_yaw_rad=[0.2, np.pi - 0.1, 0.2 + np.pi / 2, 0.2], pinch_depth_m=[0.2] * 4)


def test_a_blocked_action_discounts_the_candidates_like_it_and_no_others():
    config = GainCalibrationConfig(by_region=True, by_kind=False)
    blocked_pinch = _record(PinchAction(np.array([0.0, 0.0, 0.3]), yaw_rad=0.2, depth_m=0.2), predicted=20.0,
                            realised=15.0, blocked=True)
    factors = region_factors(_candidates(), [blocked_pinch], CENTER, config)
    # A blocked action realises at most blocked_ratio, whatever its points gave.
    assert factors.tolist() == pytest.approx([1, 1, 1, 1, 0.1, 0.1, 1, 1])
    poor_touch = _record(TouchAction(np.array([0.12, 0.01, 0.105]), np.array([-1.0, 0, 0]), 0.2), predicted=8.0,
                         realised=2.0)
    factors = region_factors(_candidates(), [poor_touch], CENTER, config)
    assert factors.tolist() == pytest.approx([0.25, 0.25, 1, 1, 1, 1, 1, 1])
    # Rejected actions and actions that realised all they promised teach nothing.
    assert region_factors(_candidates(), [_record(poor_touch_action(), rejected=True),
                                          _record(poor_touch_action(), realised=12.0)], CENTER, config).tolist() == [1] * 8
    floor = GainCalibrationConfig(by_region=True, by_kind=False, min_factor=0.3)
    assert region_factors(_candidates(), [blocked_pinch], CENTER, floor).min() == pytest.approx(0.3)


def poor_touch_action():
    return TouchAction(np.array([0.12, 0.0, 0.10]), np.array([-1.0, 0, 0]), 0.2)


def test_the_share_is_of_new_surface_cells_or_of_bits():
    record = GainRecord(kind="pinch", point_W=(0, 0, 0), angle_rad=0.0, predicted_bits=4.0, realised_bits=12.0,
                        predicted_cells=20.0, realised_cells=2.0, blocked=False, rejected=False, robot_s=3.0)
    assert record.ratio(0.1, "surface") == pytest.approx(0.1)
    assert record.ratio(0.1, "bits") == 1.0  # capped: realising more than predicted earns no bonus
    nothing = GainRecord(kind="pinch", point_W=(0, 0, 0), angle_rad=0.0, predicted_bits=0.0, realised_bits=1.0,
                         predicted_cells=0.0, realised_cells=1.0, blocked=False, rejected=False, robot_s=3.0)
    assert nothing.ratio(0.1) is None
    with pytest.raises(ConfigError, match="share_of"):
        GainCalibrationConfig(share_of="points")


def test_kind_factors_shrink_towards_one_and_robot_seconds_start_from_the_prior():
    config = GainCalibrationConfig(by_kind=True, kind_prior=5.0, prior_touch_s=3.0, prior_pinch_s=4.0)
    pinch = PinchAction(np.array([0.0, 0.0, 0.3]), yaw_rad=0.0, depth_m=0.2)
    history = [_record(pinch, predicted=15.0, realised=0.0, robot_s=5.0),
               _record(poor_touch_action(), predicted=5.0, realised=5.0, robot_s=2.0)]
    factors = kind_factors(history, config)
    assert factors["pinch"] == pytest.approx(5.0 / 20.0)
    assert factors["touch"] == pytest.approx(1.0)
    assert kind_factors([], config) == {"touch": 1.0, "pinch": 1.0}
    assert robot_seconds([], config) == {"touch": 3.0, "pinch": 4.0}
    assert robot_seconds(history, config) == {"touch": 2.0, "pinch": 5.0}
    per_second = GainCalibrationConfig(by_region=False, by_kind=False, per_robot_second=True)
    assert candidate_factors(_candidates(), history, CENTER, per_second).tolist() == pytest.approx([0.5] * 4 + [0.2] * 4)


def test_the_planner_logs_each_results_predicted_and_realised_gain():
    planner = make_planner(PlannerConfig(strategy="random"), BOX)
    action = TouchAction(np.array([0.12, 0.0, 0.1]), np.array([-1.0, 0.0, 0.0]), 0.2)
    rays = touch_rays(action.start_W[None], action.direction_W[None], np.array([0.12]))
    predicted = expected_information_gain(planner.grid, [action], with_new_surface=True,
                                          body_blocking=planner.config.body_blocking)  # the planner's own model
    before = planner.grid.entropy_bits()
    planner.update(ActionResult(action, Outcome.CONTACT, contact_points_W=rays.ends_W[:2],
                                ray_origins_W=rays.origins_W, ray_ends_W=rays.ends_W,
                                ray_hit=np.arange(len(rays.origins_W)) < 2, sim_duration_s=2.5))
    (record,) = planner.gain_log
    assert record.kind == "touch" and not record.blocked and not record.rejected and record.robot_s == 2.5
    assert record.predicted_bits == pytest.approx(predicted[0][0])
    assert record.predicted_cells == pytest.approx(predicted[1][0])
    assert record.realised_bits == pytest.approx(before - planner.grid.entropy_bits())
    assert record.realised_cells >= 1  # the hit cells became occupied
    planner.update(ActionResult(action, Outcome.REJECTED, reason="unreachable"))
    assert planner.gain_log[-1].rejected and planner.gain_log[-1].realised_bits == 0.0


def test_nbt_with_the_region_correction_does_not_repeat_a_blocked_pinch_that_found_points():
    # The paper's gain model beside the region correction alone (no body-blocking prediction).
    config = PlannerConfig(strategy="nbt", n_init_points=0, avoid_blocked_radius_m=0.0, top_probe=False,
                           body_blocking=False, gain_calibration=GainCalibrationConfig(by_region=True, by_kind=False))
    paper = GainCalibrationConfig(by_region=False, by_kind=False)
    plain = make_planner(PlannerConfig(strategy="nbt", n_init_points=0, avoid_blocked_radius_m=0.0, top_probe=False,
                                       body_blocking=False, gain_calibration=paper), BOX)
    corrected = make_planner(config, BOX)
    first = plain.next_action(np.random.default_rng(4))
    assert first.kind == "pinch"
    blocked = ActionResult(first, Outcome.CONTACT, contact_points_W=np.array([[0.0, 0.0, 0.05]]), blocked=True)
    for planner in (plain, corrected):
        planner.update(blocked)
    again = plain.next_action(np.random.default_rng(4))
    other = corrected.next_action(np.random.default_rng(4))
    bottom = lambda a: np.asarray(a.start_W) - [0, 0, a.depth_m]
    # The paper's planner chooses the same pinch again; the corrected one goes elsewhere.
    assert np.linalg.norm(bottom(again) - bottom(first)) < 0.02
    assert other.kind == "touch" or np.linalg.norm(bottom(other) - bottom(first)) > 0.02 or \
        abs(np.mod(other.yaw_rad - first.yaw_rad + np.pi / 2, np.pi) - np.pi / 2) > 0.5
    assert corrected.last_decision.factor == pytest.approx(1.0)


def test_free_at_clamp_stops_the_free_margin_from_cancelling_a_touchs_gain():
    grid = make_grid(BOX)
    grid.mark_free_outside_footprint()
    touch = [TouchAction(np.array([0.12, 0.0, 0.1]), np.array([-1.0, 0.0, 0.0]), 0.2)]
    paper = expected_information_gain(grid, touch)[0]
    clamp_free = expected_information_gain(grid, touch, free_at_clamp=True)[0]
    assert clamp_free > paper
    # Without cells at the clamp the two are the same numbers.
    fresh = make_grid(BOX)
    assert expected_information_gain(fresh, touch, free_at_clamp=True) == pytest.approx(expected_information_gain(fresh, touch))


def test_a_gain_factor_that_zeroes_the_best_candidate_moves_the_choice():
    grid = make_grid(BOX)
    best = choose_next_best_touch(np.random.default_rng(1), grid, 30)
    def without_best(candidates):
        factors = np.ones(len(candidates))
        factors[best.best] = 0.0
        return factors
    moved = choose_next_best_touch(np.random.default_rng(1), grid, 30, gain_factors=without_best)
    assert moved.best != best.best and moved.factor == 1.0
    assert np.array_equal(moved.gains_bits, best.gains_bits)  # the gains stay the model's


def test_the_body_pass_is_the_chance_that_nothing_unsensed_stopped_the_finger_before():
    from actor_drake.planning.occupancy import probability
    from actor_drake.planning.sensor_model import TaxelRays, body_pass_log

    grid = make_grid(BOX)
    centers = grid.cell_centers_W().reshape(-1, 3)
    wall = (np.abs(centers - [0.005, 0.005, 0.095]) < 0.004).all(axis=1)
    assert wall.sum() == 1
    log_odds = grid.log_odds.reshape(-1)
    log_odds[wall] = 3.0
    p = np.where(wall, probability(log_odds), 0.0)
    body = TaxelRays(np.array([[0.05, 0.005, 0.095]]), np.array([[-0.05, 0.005, 0.095]]), np.array([0]), np.array([0]))
    # The ray enters the wall's cell 4 cm along: before that nothing stops it, after it
    # passes with 1 - p; another motion (action 1) is not stopped by action 0's body.
    logs = body_pass_log(p, body, grid.geometry, np.array([1, 1, 1, 4]), np.array([0.03, 0.0395, 0.06, 0.06]))
    assert logs[:2].tolist() == [0.0, 0.0] and logs[3] == 0.0
    assert logs[2] == pytest.approx(np.log1p(-probability(3.0)))


def test_with_body_blocking_a_touch_whose_finger_meets_a_known_shoulder_gains_less():
    """A neck above a shoulder the grid has seen: the touch at the neck's height (its finger
    strip below the pad level with the shoulder) is predicted to stop at the shoulder, one
    well above it is not."""
    grid = make_grid(BOX)
    grid.mark_free_outside_footprint()
    centers = grid.cell_centers_W().reshape(-1, 3)
    radius = np.linalg.norm(centers[:, :2], axis=1)
    log_odds = grid.log_odds.reshape(-1)
    log_odds[(centers[:, 2] < 0.1) & (radius < 0.035)] = 3.0        # the shoulder and body
    log_odds[(centers[:, 2] >= 0.1) & (radius >= 0.015)] = -2.0     # free around the neck
    at_neck = TouchAction(np.array([0.12, 0.0, 0.113]), np.array([-1.0, 0.0, 0.0]), 0.2)
    above = TouchAction(np.array([0.12, 0.0, 0.14]), np.array([-1.0, 0.0, 0.0]), 0.2)
    plain = expected_information_gain(grid, [at_neck, above], free_at_clamp=True)
    body = expected_information_gain(grid, [at_neck, above], free_at_clamp=True, body_blocking=True)
    # Both fingers come into the unknown neck behind their pads (it can stop them there too),
    # but only the lower one meets the shoulder first.
    assert body[0] / plain[0] < 0.5 * body[1] / plain[1]
    # The batch over a CandidateSet gives the numbers of the list.
    candidates = CandidateSet(np.array([a.start_W for a in (at_neck, above)]),
                              np.array([a.direction_W for a in (at_neck, above)]), np.array([0.2, 0.2]),
                              np.zeros((0, 3)), np.zeros(0), np.zeros(0))
    assert expected_information_gain(grid, candidates, free_at_clamp=True, body_blocking=True) == pytest.approx(body)


def _known_wall_grid(radius_at_m):
    """A grid whose cells on a wall of revolution (``radius_at_m(z)``, 1 cm thick, up to
    12 cm) are known occupied and every other cell known free."""
    grid = make_grid(BOX)
    centers = grid.cell_centers_W().reshape(-1, 3)
    radius = np.linalg.norm(centers[:, :2], axis=1)
    wall = (np.abs(radius - radius_at_m(centers[:, 2])) < 0.005) & (centers[:, 2] < 0.12)
    grid.log_odds.reshape(-1)[:] = np.where(wall, 3.0, -2.0)
    return grid


def test_with_finger_link_blocking_a_low_touch_under_an_outward_flaring_wall_gains_less():
    """A cup whose wall flares outwards: a touch low on it meets the wall with its finger's
    upper link (6 mm behind the pad, up to the knuckle) before the pad reaches the wall; on a
    straight wall the link comes after the pad and changes nothing."""
    low = TouchAction(np.array([0.12, 0.0, 0.03]), np.array([-1.0, 0.0, 0.0]), 0.2)
    flared = _known_wall_grid(lambda z: 0.02 + 0.2 * z)
    straight = _known_wall_grid(lambda z: np.full_like(z, 0.03))
    for grid, expect_drop in ((flared, True), (straight, False)):
        body = expected_information_gain(grid, [low], free_at_clamp=True, body_blocking=True)[0]
        link = expected_information_gain(grid, [low], free_at_clamp=True, body_blocking=True,
                                         finger_link_blocking=True)[0]
        assert body > 0.0
        if expect_drop:
            assert link < 0.1 * body
        else:
            assert link == pytest.approx(body)


def test_a_pinchs_finger_link_rays_close_the_links_inner_faces_from_the_pads_to_the_knuckle():
    from actor_drake.planning.sensor_model import FINGER_LINK_SETBACK_M, pinch_edge_rays
    from actor_drake.tactile.layout import DEFAULT_GRIPPER as gripper
    from actor_drake.world.gripper_model import FINGER_RECESS_M

    assert FINGER_LINK_SETBACK_M == FINGER_RECESS_M  # the sensor model's link is the model's
    start, depth = np.array([0.0, 0.0, 0.3]), 0.1
    edges = pinch_edge_rays(start[None], np.array([0.0]), np.array([depth]))
    rays = pinch_edge_rays(start[None], np.array([0.0]), np.array([depth]), finger_link=True)
    extra = slice(len(edges) // 2, None)
    assert len(rays) > len(edges)
    # The first rays of each finger are the pad rims, as without the links.
    left, right = rays.finger == 0, rays.finger == 1
    assert np.allclose(rays.origins_W[left][:len(edges) // 2], edges.origins_W[edges.finger == 0])
    bottom_z = start[2] - depth
    heights = rays.origins_W[left][extra][:, 2] - bottom_z
    pad_top = gripper.pad_center_from_tip_m + 0.0135
    assert heights.min() == pytest.approx(pad_top) and heights.max() == pytest.approx(gripper.finger_length_m)
    # Open, the faces stand the setback behind the inner pads; closed, the setback from the middle.
    assert np.allclose(np.abs(rays.origins_W[left | right][:, 0]).max(), gripper.stroke_m / 2 + FINGER_LINK_SETBACK_M)
    link_ends = np.concatenate([rays.ends_W[left][extra], rays.ends_W[right][extra]])
    assert np.allclose(np.abs(link_ends[:, 0]), FINGER_LINK_SETBACK_M)
    assert np.all(np.sign(rays.origins_W[left][extra][:, 0]) != np.sign(rays.origins_W[right][extra][:, 0]))


def test_body_blocking_on_evidence_only_leaves_unexplored_cells_free_for_the_body_and_known_ones_blocking():
    """On a grid with nothing touched, the body's path is predicted clear (the gains are the
    paper's sensor's), where the belief's probabilities halve the reach per unknown cell; a
    shoulder the grid has seen still stops the touch whose finger meets it."""
    fresh = make_grid(BOX)
    fresh.mark_free_outside_footprint()
    low = [TouchAction(np.array([0.12, 0.0, z]), np.array([-1.0, 0.0, 0.0]), 0.2) for z in (0.05, 0.1)]
    plain = expected_information_gain(fresh, low, free_at_clamp=True)
    assert expected_information_gain(fresh, low, free_at_clamp=True, body_blocking=True,
                                     body_blocking_evidence_only=True) == pytest.approx(plain)
    assert np.all(expected_information_gain(fresh, low, free_at_clamp=True, body_blocking=True) < 0.9 * plain)
    grid = make_grid(BOX)
    grid.mark_free_outside_footprint()
    centers = grid.cell_centers_W().reshape(-1, 3)
    radius = np.linalg.norm(centers[:, :2], axis=1)
    log_odds = grid.log_odds.reshape(-1)
    log_odds[(centers[:, 2] < 0.1) & (radius < 0.035)] = 3.0
    log_odds[(centers[:, 2] >= 0.1) & (radius >= 0.015)] = -2.0
    at_neck = TouchAction(np.array([0.12, 0.0, 0.113]), np.array([-1.0, 0.0, 0.0]), 0.2)
    above = TouchAction(np.array([0.12, 0.0, 0.14]), np.array([-1.0, 0.0, 0.0]), 0.2)
    plain = expected_information_gain(grid, [at_neck, above], free_at_clamp=True)
    evidence = expected_information_gain(grid, [at_neck, above], free_at_clamp=True, body_blocking=True,
                                         body_blocking_evidence_only=True)
    assert evidence[0] / plain[0] < 0.5 * evidence[1] / plain[1]


@pytest.mark.parametrize("name", ["finger_link_blocking", "body_blocking_evidence_only"])
def test_the_body_blockings_refinements_need_body_blocking(name):
    with pytest.raises(ConfigError, match=f"{name} needs body_blocking"):
        PlannerConfig(body_blocking=False, **{name: True})


def test_a_top_pinch_share_leaves_that_share_of_the_pinches_where_drawn():
    from actor_drake.planning.action_space import ActionSpaceConfig, enclosing_pinch_xy_m
    from actor_drake.planning.nbt import sample_candidates
    from actor_drake.planning.occupancy import BoundingBox2D

    box = BoundingBox2D.coerce(BOX)
    enclosed = sample_candidates(np.random.default_rng(2), box, 40, 0.3, ActionSpaceConfig(box_height_m=0.2))
    mixed = sample_candidates(np.random.default_rng(2), box, 40, 0.3, ActionSpaceConfig(box_height_m=0.2, top_pinch_share=0.25))
    # The same draws; the first 5 of 20 pinches stay over the box, the rest are enclosed as before.
    assert np.array_equal(enclosed.touch_start_W, mixed.touch_start_W)
    assert np.array_equal(enclosed.pinch_start_W[5:], mixed.pinch_start_W[5:])
    assert not np.allclose(enclosed.pinch_start_W[:5], mixed.pinch_start_W[:5])
    again = enclosing_pinch_xy_m(mixed.pinch_start_W[:5, :2], mixed.pinch_yaw_rad[:5], box, ActionSpaceConfig())
    assert np.allclose(again, enclosed.pinch_start_W[:5, :2])
    with pytest.raises(ConfigError, match="top_pinch_share"):
        ActionSpaceConfig(top_pinch_share=1.5)


def test_the_example_evaluation_scenario_runs_the_papers_planner():
    from pathlib import Path

    from actor_drake.pipeline.evaluate import load_evaluation_scenario

    path = Path(__file__).parents[1] / "examples" / "scenarios" / "evaluate_paper_planner.yaml"
    calibration = load_evaluation_scenario(path).explore.planner.gain_calibration
    assert not calibration.active
    assert PlannerConfig().gain_calibration.active  # the default corrects
