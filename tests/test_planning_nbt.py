import numpy as np
import pytest

from actor_drake.actions.types import ActionResult, Outcome, PinchAction, TouchAction
from actor_drake.errors import ConfigError
from actor_drake.planning.baselines import bounding_box_patches
from actor_drake.planning.action_space import ActionSpaceConfig, touch_ring_radius_m
from actor_drake.planning.nbt import (
    MEASUREMENT_MODELS,
    choose_next_best_touch,
    expected_information_gain,
    expected_information_gain_brute_force,
    near_blocked,
    sample_candidates,
    sample_pinches,
    sample_touches,
)
from actor_drake.planning.occupancy import BoundingBox2D, OccupancyGridConfig, binary_entropy_bits, make_grid
from actor_drake.planning.raycast import traverse
from actor_drake.planning.planner import NbtStrategy, PlannerConfig, make_planner
from actor_drake.planning.sensor_model import touch_rays
from actor_drake.planning.voxel_world import VoxelWorld

BOX = [[-0.04, -0.04], [0.04, 0.04]]


def _explored_grid(n_actions=16, seed=5):
    """A grid after some actions in the voxel world, so that gains vary and rays stop."""
    grid = make_grid(BOX)
    truth = VoxelWorld.cylinder(grid.geometry, radius_m=0.035, height_m=0.12)
    # The nominal extent: the grid is 40 cm tall, and the executor's extent (pinches end 8.5 cm
    # below the grid top) would keep most rays off the 12 cm object.
    nominal = ActionSpaceConfig(cut_to_executable=False)
    for action in sample_candidates(np.random.default_rng(seed), grid.bbox, n_actions, grid.config.height_m, nominal):
        grid.integrate_result(truth.execute(action))
    return grid


def test_candidates_are_half_touches_half_pinches_around_the_box():
    box = BoundingBox2D(*BOX)
    candidates = sample_candidates(np.random.default_rng(0), box, 100, 0.4)
    touches = [c for c in candidates if isinstance(c, TouchAction)]
    pinches = [c for c in candidates if isinstance(c, PinchAction)]
    assert len(touches) == len(pinches) == 50
    radius = touch_ring_radius_m(box, PlannerConfig().action_space)
    starts = np.array([t.start_W for t in touches])
    np.testing.assert_allclose(np.hypot(starts[:, 0], starts[:, 1]), radius)
    assert np.all((starts[:, 2] >= 0.03) & (starts[:, 2] <= 0.4 - 0.0135))  # fingertips 1 cm above the table
    inward = np.array([-t.start_W[:2] / np.linalg.norm(t.start_W[:2]) @ t.direction_W[:2] for t in touches])
    assert np.all(inward >= np.cos(0.3) - 1e-12)
    pinch_starts = np.array([p.start_W for p in pinches])
    assert np.all(np.abs(pinch_starts[:, :2]) <= 0.04) and np.all(pinch_starts[:, 2] == 0.4)
    depths = np.array([p.depth_m for p in pinches])
    assert np.all((depths >= 0.05) & (depths <= 0.39))


def test_sampled_pinches_enclose_the_box_with_both_open_pads_outside_it():
    """The paper's pinch is an enclosure grasp: along its closing axis both open inner pads
    (7 cm either side of the centre) clear the footprint by the margin; off the axis the
    sampled offset stays. Over a box wider than the open gripper, the centre line."""
    from actor_drake.planning.action_space import enclosing_pinch_xy_m

    space = ActionSpaceConfig()
    for corners, fits in ((BOX, True), ([[-0.03, -0.07], [0.04, 0.01]], True), ([[-0.08, -0.08], [0.08, 0.08]], False)):
        box = BoundingBox2D(*corners)
        pinches = sample_pinches(np.random.default_rng(3), box, 400, 0.3, space)
        xy = np.array([p.start_W[:2] for p in pinches]) - box.center_xy_m
        yaw = np.array([p.yaw_rad for p in pinches])
        axis, across = np.column_stack([np.cos(yaw), np.sin(yaw)]), np.column_stack([-np.sin(yaw), np.cos(yaw)])
        half_extent = np.abs(axis) @ (0.5 * box.size_xy_m)
        along = np.einsum("ij,ij->i", xy, axis)
        pad_clearance = 0.07 - (np.abs(along) + half_extent)
        if fits:
            assert np.all(pad_clearance >= 0.005 - 1e-12)
        else:  # wider than 14 cm along every axis: centred on it
            np.testing.assert_allclose(along, 0.0, atol=1e-12)
        free = sample_pinches(np.random.default_rng(3), box, 400, 0.3, ActionSpaceConfig(enclose_pinches=False))
        free_xy = np.array([p.start_W[:2] for p in free]) - box.center_xy_m
        np.testing.assert_allclose(np.einsum("ij,ij->i", xy, across), np.einsum("ij,ij->i", free_xy, across), atol=1e-12)
        moved = np.linalg.norm(xy - free_xy, axis=1) > 1e-12
        assert 0 < np.count_nonzero(moved) < 400 if fits else np.all(moved)
    # Unchanged where the sampled pinch already encloses the box.
    centre = enclosing_pinch_xy_m(np.array([[0.005, 0.01]]), np.array([0.3]), BoundingBox2D(*BOX), space)
    np.testing.assert_allclose(centre, [[0.005, 0.01]])


def test_candidate_set_builds_the_same_actions_as_the_list_samplers():
    box = BoundingBox2D(*BOX)
    candidates = sample_candidates(np.random.default_rng(9), box, 7, 0.4)
    rng = np.random.default_rng(9)
    listed = sample_touches(rng, box, 4, 0.4) + sample_pinches(rng, box, 3, 0.4)
    assert len(candidates) == 7 and candidates.num_touches == 4
    assert [a.to_dict() for a in candidates] == [a.to_dict() for a in listed]
    np.testing.assert_allclose(expected_information_gain(make_grid(BOX), candidates),
                               expected_information_gain(make_grid(BOX), listed))
    with pytest.raises(IndexError):
        candidates.action(7)


@pytest.mark.parametrize("model", MEASUREMENT_MODELS)
def test_candidate_through_unknown_space_gains_more_than_through_known_free_space(model):
    grid = make_grid(BOX)
    through = TouchAction([-0.07, 0.0, 0.2], [1.0, 0.0, 0.0], max_travel_m=0.14)
    rays = touch_rays([through.start_W], [through.direction_W], through.max_travel_m)
    for _ in range(5):  # observe that corridor as free until the cells are clamped
        grid.integrate_rays(rays.origins_W, rays.ends_W, np.zeros(len(rays), bool))
    unknown = TouchAction([-0.07, 0.0, 0.1], [1.0, 0.0, 0.0], max_travel_m=0.14)
    gains = expected_information_gain(grid, [through, unknown], model)
    per_cell_miss = 1.0 - binary_entropy_bits(0.4)
    if model == "most_likely":
        # Known free cells stay clamped; each unknown cell is expected free, a miss from 0.5.
        assert gains[0] == pytest.approx(0.0, abs=1e-12)
        assert gains[1] > 40 * per_cell_miss
    else:
        # A hit in a believed-free cell would raise its entropy: the expectation is <= 0.
        assert gains[0] <= 1e-12
        # Each of the 4 distinct ray lines enters unknown cells (p = 0.5) at once.
        per_first_cell = 0.5 * (1.0 - binary_entropy_bits(0.7)) + 0.5 * per_cell_miss
        assert gains[1] > 4 * per_first_cell


@pytest.mark.parametrize("model", MEASUREMENT_MODELS)
def test_candidates_whose_rays_miss_the_grid_gain_nothing(model):
    far_away = TouchAction([1.0, 1.0, 0.1], [1.0, 0.0, 0.0], max_travel_m=0.1)
    np.testing.assert_array_equal(expected_information_gain(make_grid(BOX), [far_away, far_away], model), [0.0, 0.0])


@pytest.mark.parametrize("blocking_edges", [False, True], ids=["whole sweeps", "blocking edges"])
@pytest.mark.parametrize("model", MEASUREMENT_MODELS)
def test_vectorised_gain_equals_brute_force_and_the_planner_picks_its_argmax(model, blocking_edges):
    grid = _explored_grid()
    assert np.count_nonzero(grid.probabilities() > 0.5) > 20  # some rays are expected to stop
    decision = choose_next_best_touch(np.random.default_rng(11), grid, 60, model=model, blocking_edges=blocking_edges)
    brute = expected_information_gain_brute_force(grid, decision.candidates, model, blocking_edges=blocking_edges)
    np.testing.assert_allclose(decision.gains_bits, brute, rtol=1e-9, atol=1e-9)
    assert decision.best == int(np.argmax(brute))
    assert np.ptp(brute) > 0.5  # the comparison is not between equal numbers


def test_expected_gain_of_separate_rays_is_the_mean_over_sampled_measurements():
    # At 5 mm the 9 taxel rays of a touch (9 mm apart) never share a cell, so the expected
    # model's gain is the exact mean entropy drop over measurements drawn from the grid.
    config = OccupancyGridConfig(resolution_m=0.005, height_m=0.1, margin_m=0.0)
    grid = make_grid([[-0.03, -0.03], [0.03, 0.03]], config)
    rng = np.random.default_rng(4)
    grid.log_odds[:] = rng.uniform(*config.log_odds_limits, grid.shape)
    touch = TouchAction([-0.04, 0.001, 0.05], [1.0, 0.02, 0.0], max_travel_m=0.08)
    rays = touch_rays([touch.start_W], [touch.direction_W], touch.max_travel_m)
    traversal = traverse(rays.origins_W, rays.ends_W, grid.geometry)
    assert len(np.unique(traversal.cell_index)) == len(traversal)
    analytic = expected_information_gain(grid, [touch], "expected")[0]

    p, prior = grid.probabilities().reshape(-1), grid.entropy_bits()
    drops = []
    for _ in range(1500):
        hits, misses = [], []
        for r in range(len(rays)):
            cells = traversal.cell_index[traversal.ray_index == r]
            stops = np.flatnonzero(rng.random(len(cells)) < p[cells])
            end = stops[0] if len(stops) else len(cells)
            misses.extend(cells[:end])
            hits.extend(cells[end:end + 1])
        posterior = grid.copy()
        posterior.integrate_scan(hits, misses)
        drops.append(prior - posterior.entropy_bits())
    standard_error = np.std(drops) / np.sqrt(len(drops))
    assert abs(np.mean(drops) - analytic) < 4 * standard_error
    assert standard_error < 0.1 * abs(analytic)  # a meaningful comparison


def test_guarded_gain_is_the_mean_over_sampled_motions_that_stop_at_their_first_contact():
    # The same touch, but the whole pad stops where its first taxel meets an occupied cell:
    # the guarded model's gain is then the exact mean entropy drop (no two rays share a cell).
    config = OccupancyGridConfig(resolution_m=0.005, height_m=0.1, margin_m=0.0)
    grid = make_grid([[-0.03, -0.03], [0.03, 0.03]], config)
    rng = np.random.default_rng(5)
    grid.log_odds[:] = rng.uniform(*config.log_odds_limits, grid.shape) - 1.0  # mostly free, some walls
    touch = TouchAction([-0.04, 0.001, 0.05], [1.0, 0.02, 0.0], max_travel_m=0.08)
    rays = touch_rays([touch.start_W], [touch.direction_W], touch.max_travel_m)
    traversal = traverse(rays.origins_W, rays.ends_W, grid.geometry)
    assert len(np.unique(traversal.cell_index)) == len(traversal)
    analytic = expected_information_gain(grid, [touch], "guarded")[0]
    assert analytic < 0.8 * expected_information_gain(grid, [touch], "expected")[0]  # a different number

    p, prior = grid.probabilities().reshape(-1), grid.entropy_bits()
    drops = []
    for _ in range(3000):
        occupied = rng.random(len(traversal)) < p[traversal.cell_index]
        stop = traversal.t_enter_m[occupied].min() if occupied.any() else np.inf
        seen = traversal.t_enter_m <= stop
        hit = seen & occupied
        posterior = grid.copy()
        posterior.integrate_scan(traversal.cell_index[hit], traversal.cell_index[seen & ~hit])
        drops.append(prior - posterior.entropy_bits())
    standard_error = np.std(drops) / np.sqrt(len(drops))
    assert abs(np.mean(drops) - analytic) < 4 * standard_error
    assert standard_error < 0.1 * abs(analytic)


def test_a_guarded_pinch_whose_descent_meets_a_believed_wall_gains_nothing_from_its_closing():
    # Free space but for an unknown block low in the middle, which the open fingertips (7 cm
    # either side) pass on their way down and the closing pads sweep.
    grid = make_grid([[-0.1, -0.1], [0.1, 0.1]])
    centers = grid.geometry.cell_centers_W()
    height = centers[:, 2].reshape(grid.shape)
    low, high = grid.config.log_odds_limits
    grid.log_odds[:] = np.where(((np.abs(centers[:, 0]) < 0.04) & (centers[:, 2] < 0.2)).reshape(grid.shape), 0.0, low)
    pinch = PinchAction([0.0, 0.0, 0.4], yaw_rad=0.0, depth_m=0.28)  # closes 12 to 14 cm up
    open_top = {model: expected_information_gain(grid, [pinch], model)[0] for model in ("expected", "guarded")}
    assert open_top["guarded"] > 0.5  # the descent reaches the unknown cells and closes in them
    grid.log_odds[(height > 0.28) & (height < 0.3)] = high  # a lid the fingertips cannot pass
    lidded = {model: expected_information_gain(grid, [pinch], model)[0] for model in ("expected", "guarded")}
    assert lidded["guarded"] < 0.1 * open_top["guarded"]  # a guarded descent stops on the lid
    assert lidded["expected"] > 0.9 * open_top["expected"]  # rays alone: the closing still counts


def test_nbt_initialises_with_random_touches_until_twenty_points():
    world = make_grid(BOX)
    truth = VoxelWorld.cylinder(world.geometry, radius_m=0.035, height_m=0.12)
    planner = make_planner(PlannerConfig(strategy="nbt", n_nbt=20), BOX)
    rng = np.random.default_rng(1)
    probe = planner.next_action(rng)  # the top probe first, then the paper's random touches
    assert probe.kind == "pinch" and planner.last_decision is None
    planner.update(truth.execute(probe))
    while planner.num_tactile_points < 20:
        action = planner.next_action(rng)
        assert isinstance(action, TouchAction) and planner.last_decision is None
        planner.update(truth.execute(action))
    action = planner.next_action(rng)
    assert planner.last_decision is not None and action.to_dict() == planner.last_decision.action.to_dict()
    assert len(planner.last_decision.candidates) == 20


def _run(strategy, seed, n_actions=8, n_init_points=5):
    world = make_grid(BOX)
    truth = VoxelWorld.cylinder(world.geometry, radius_m=0.035, height_m=0.12)
    planner = make_planner(PlannerConfig(strategy=strategy, n_nbt=30, n_init_points=n_init_points), BOX)
    rng = np.random.default_rng(seed)
    actions, entropies = [], []
    for _ in range(n_actions):
        action = planner.next_action(rng)
        planner.update(truth.execute(action))
        actions.append(action.to_dict())
        entropies.append(planner.grid.entropy_bits())
    return actions, entropies


@pytest.mark.parametrize("strategy", ["nbt", "random"])
def test_strategies_are_reproducible_by_seed(strategy):
    first, second, other = _run(strategy, 7), _run(strategy, 7), _run(strategy, 8)
    assert first == second
    assert first[0] != other[0]


def test_nbt_reduces_entropy_faster_than_random():
    nbt, random = _run("nbt", 3, n_actions=10)[1], _run("random", 3, n_actions=10)[1]
    assert nbt[-1] < random[-1]


def _patch_sensed_by(action, patches, config):
    """Recover, from the action's geometry alone, the patches its pad senses (and the taxels
    where they meet the box side, for touches)."""
    centers = np.array([p.center_W for p in patches])
    normals = np.array([p.normal_W for p in patches])
    tops = np.array([p.face == "top" for p in patches])
    if isinstance(action, PinchAction):
        return np.flatnonzero(tops & np.all(np.isclose(centers[:, :2], action.start_W[:2]), axis=1)), None
    rays = touch_rays([action.start_W], [action.direction_W], action.max_travel_m)
    on_face = rays.origins_W + action.direction_W * config.action_space.touch_standoff_m
    center = on_face.mean(axis=0)
    facing = np.all(np.isclose(-normals, action.direction_W), axis=1)
    aligned = np.all(np.isclose(centers[:, :2], center[:2]), axis=1)
    level = np.abs(centers[:, 2] - center[2]) < config.patch_size_m / 2
    return np.flatnonzero(facing & aligned & level), on_face


def test_uniform_covers_every_patch_once_per_pass():
    box = BoundingBox2D(*BOX)
    config = PlannerConfig(strategy="uniform")
    planner = make_planner(config, box)
    patches = bounding_box_patches(box, config.grid_height_m, config.patch_size_m, config.action_space)
    # 12 rows (pad centres 3 cm to 36 cm) of 3 cells on 4 sides, and 3 x 3 on top.
    assert len(patches) == 12 * 4 * 3 + 9
    rng = np.random.default_rng(0)
    actions = [planner.next_action(rng) for _ in range(len(patches) + 1)]
    sensed = []
    for action in actions[:-1]:
        matches, on_face = _patch_sensed_by(action, patches, config)
        assert len(matches) == 1
        patch = patches[matches[0]]
        if on_face is not None:  # every taxel lies inside the patch it senses
            assert np.all(np.abs(on_face - patch.center_W).max(axis=0) <= config.patch_size_m / 2)
        sensed.append(matches[0])
    assert sorted(sensed) == list(range(len(patches)))
    assert actions[-1].to_dict() == actions[0].to_dict()  # a second pass starts over
    # The lowest row is as low as the fingertips allow (2 cm under the pad, 1 cm above the table).
    assert min(a.start_W[2] for a in actions if isinstance(a, TouchAction)) == pytest.approx(0.03)


def test_random_baseline_picks_patch_actions():
    box = BoundingBox2D(*BOX)
    planner = make_planner(PlannerConfig(strategy="random"), box)
    uniform = make_planner(PlannerConfig(strategy="uniform"), box)
    rng = np.random.default_rng(0)
    all_patch_actions = [str(uniform.next_action(rng).to_dict()) for _ in range(len(uniform.patches))]
    picks = [str(planner.next_action(rng).to_dict()) for _ in range(30)]
    assert set(picks) <= set(all_patch_actions) and len(set(picks)) == 30  # no repeats


def test_random_baseline_uses_every_patch_once_before_repeating_unless_asked_not_to():
    box = BoundingBox2D(*BOX)
    planner = make_planner(PlannerConfig(strategy="random"), box)
    n = len(planner.random_patches.patches)
    rng = np.random.default_rng(3)
    first_round = [str(planner.next_action(rng).to_dict()) for _ in range(n)]
    assert len(set(first_round)) == n
    second_round = [str(planner.next_action(rng).to_dict()) for _ in range(n)]
    assert set(second_round) == set(first_round) and second_round != first_round
    with_replacement = make_planner(PlannerConfig(strategy="random", random_with_replacement=True), box)
    picks = [str(with_replacement.next_action(rng).to_dict()) for _ in range(n)]
    assert len(set(picks)) < n  # n draws with replacement from n patches repeat (almost surely)


def test_nbt_starts_with_the_random_baselines_patches_or_with_its_own_touches():
    box = BoundingBox2D(*BOX)
    random_baseline = make_planner(PlannerConfig(strategy="random"), box)
    nbt = make_planner(PlannerConfig(strategy="nbt", init_actions="patches", top_probe=False), box)
    assert nbt.initialising
    rng_a, rng_b = np.random.default_rng(5), np.random.default_rng(5)
    baseline_picks = [str(random_baseline.next_action(rng_a).to_dict()) for _ in range(12)]
    start_picks = [str(nbt.next_action(rng_b).to_dict()) for _ in range(12)]
    assert start_picks == baseline_picks and nbt.last_decision is None
    touches = make_planner(PlannerConfig(strategy="nbt", top_probe=False), box)  # the paper's start
    rng_c, rng_d = np.random.default_rng(5), np.random.default_rng(5)
    assert touches.next_action(rng_c).to_dict() == sample_touches(rng_d, box, 1, 0.4)[0].to_dict()
    with pytest.raises(ConfigError, match="unknown init_actions 'pinches'"):
        PlannerConfig(init_actions="pinches")


def test_planner_config_validation_and_from_dict():
    assert PlannerConfig.from_dict({"strategy": "uniform", "action_space": {"touch_jitter_rad": 0.1}}).action_space.touch_jitter_rad == 0.1
    with pytest.raises(ConfigError, match="unknown planner setting"):
        PlannerConfig.from_dict({"n_candidates": 3})
    with pytest.raises(ConfigError, match="unknown action space setting"):
        PlannerConfig.from_dict({"action_space": {"jitter": 0.1}})
    with pytest.raises(ConfigError, match="enclose_pinches must be true or false"):
        PlannerConfig.from_dict({"action_space": {"enclose_pinches": "no"}})
    with pytest.raises(ConfigError, match="pinch_enclosure_margin_m must be a non-negative number"):
        PlannerConfig.from_dict({"action_space": {"pinch_enclosure_margin_m": float("nan")}})
    with pytest.raises(ConfigError, match="strategy"):
        PlannerConfig(strategy="greedy")
    with pytest.raises(ConfigError, match="n_nbt"):
        PlannerConfig(n_nbt=1)
    with pytest.raises(ConfigError, match="p_hit"):
        PlannerConfig(p_hit=0.3)
    assert isinstance(make_planner(PlannerConfig(), BOX), NbtStrategy)


def test_the_sampler_keeps_exactly_the_touches_the_executor_accepts():
    """executable_touch_travel_m (all candidates at once) says of every touch what the
    executor's own rule, touch_line on that one touch, says: feasible ones plan with the
    same travel, the others (NaN) are rejected."""
    from actor_drake.actions.action_plan import touch_line
    from actor_drake.actions.motion import Aabb, GripperEnvelope, MotionConfig, MotionRejected
    from actor_drake.planning.action_space import executable_touch_travel_m
    from actor_drake.planning.nbt import _draw_touch_arrays
    from actor_drake.planning.action_space import ActionSpaceConfig
    from actor_drake.tactile.layout import DEFAULT_GRIPPER

    rng = np.random.default_rng(3)
    envelope = GripperEnvelope(*DEFAULT_GRIPPER.body_box_G(), DEFAULT_GRIPPER)
    checked = rejected = 0
    for _ in range(6):
        half, height = rng.uniform(0.02, 0.1, 2), rng.uniform(0.05, 0.35)
        bbox = BoundingBox2D(tuple(-half), tuple(half))
        starts, directions, travel = _draw_touch_arrays(rng, bbox, 40, height + 0.03, ActionSpaceConfig())
        starts[:, 2] = rng.uniform(-0.05, height + 0.05, 40)  # some at the table, some over the box
        travel = travel * rng.uniform(0.2, 1.5, 40)
        executable = executable_touch_travel_m(starts, directions, travel, bbox, height)
        box = Aabb([*bbox.min_xy_m, 0.0], [*bbox.max_xy_m, height])
        for start, direction, length, planned in zip(starts, directions, travel, executable):
            try:
                line_travel = touch_line(TouchAction(start, direction, float(length)), box, envelope, MotionConfig())[2]
                accepted = True
            except MotionRejected:
                accepted = False
            assert accepted == (not np.isnan(planned))
            if accepted:
                assert line_travel == pytest.approx(planned, abs=1e-12)
            checked += 1
            rejected += not accepted
    assert checked == 240 and 20 < rejected < 220


def test_near_blocked_finds_repeats_of_a_blocked_touch_or_pinch_and_nothing_else():
    from actor_drake.planning.nbt import CandidateSet

    candidates = CandidateSet(
        touch_start_W=[[0.1, 0.0, 0.1], [0.1, 0.01, 0.1], [0.1, 0.0, 0.1], [0.2, 0.0, 0.1]],
        touch_direction_W=[[-1.0, 0, 0], [-1.0, 0, 0], [0, -1.0, 0], [-1.0, 0, 0]],
        touch_travel_m=[0.1] * 4,
        pinch_start_W=[[0.0, 0.0, 0.4], [0.0, 0.015, 0.4], [0.0, 0.0, 0.4], [0.05, 0.0, 0.4]],
        pinch_yaw_rad=[0.0, 1.0, 0.0, 0.0], pinch_depth_m=[0.2, 0.2, 0.15, 0.2])
    blocked = [TouchAction(np.array([0.1, 0.0, 0.1]), np.array([-1.0, 0, 0]), 0.1),
               PinchAction(np.array([0.0, 0.0, 0.4]), yaw_rad=0.0, depth_m=0.2)]
    # Same start and direction, 1 cm off; not another direction or 10 cm off. A pinch whose
    # fingertips end 1.5 cm off, at any yaw; not 5 cm higher or 5 cm aside.
    assert near_blocked(candidates, blocked, 0.02).tolist() == [True, True, False, False, True, True, False, False]
    assert not near_blocked(candidates, blocked, 0.0).any()  # the paper's rule: nothing left out
    assert not near_blocked(candidates, [], 0.02).any()


def test_nbt_does_not_choose_again_what_a_blocked_empty_pinch_tried():
    grid = _explored_grid()
    best = choose_next_best_touch(np.random.default_rng(3), grid, 40).action
    again = choose_next_best_touch(np.random.default_rng(3), grid, 40, blocked=[best], blocked_radius_m=0.02).action
    assert again.to_dict() != best.to_dict()
    # The planner keeps the blocked actions that found nothing, not those that found points.
    planner = make_planner(PlannerConfig(strategy="nbt"), BOX)
    planner.update(ActionResult(best, Outcome.MISS, blocked=True))
    planner.update(ActionResult(best, Outcome.MISS))
    planner.update(ActionResult(best, Outcome.CONTACT, contact_points_W=np.zeros((1, 3)), blocked=True))
    assert len(planner.blocked_actions) == 1
    with pytest.raises(ConfigError, match="avoid_blocked_radius_m"):
        PlannerConfig(avoid_blocked_radius_m=-1.0)
    with pytest.raises(ConfigError, match="blocked_hit_setback_m"):
        PlannerConfig(blocked_hit_setback_m=-0.001)


def test_the_planners_pinch_depths_are_the_executors_to_the_last_bit():
    """All candidates' depths at once (the planner) equal the executor's descent rule for
    one pinch at a time: the body's box swept down every 2 mm against the inflated box."""
    from actor_drake.actions.action_plan import pinch_depths_m
    from actor_drake.actions.motion import max_clear_travel, pinch_pose
    from actor_drake.planning.action_space import _planner_world
    from actor_drake.tactile.layout import DEFAULT_GRIPPER

    rng = np.random.default_rng(0)
    box, envelope, config = _planner_world(BoundingBox2D.coerce(BOX), 0.15, DEFAULT_GRIPPER)
    n = 400
    starts = np.column_stack([rng.uniform(-0.08, 0.08, (n, 2)), rng.uniform(0.0, 0.45, n)])
    yaws, depths = rng.uniform(-4.0, 4.0, n), rng.uniform(0.0, 0.3, n)
    together = pinch_depths_m(starts, yaws, depths, box, envelope, config)
    one_by_one = []
    for start, yaw, depth in zip(starts, yaws, depths):
        pose = pinch_pose(PinchAction(start, yaw_rad=float(yaw), depth_m=float(depth)), envelope.geometry)
        one_by_one.append(max_clear_travel(pose, np.array([0.0, 0.0, -1.0]), min(depth, start[2] - config.table_clearance_m),
                                           envelope.body_lower_G, envelope.body_upper_G,
                                           box.inflated(config.clearance_m)))
    assert np.array_equal(together, one_by_one)
    assert 0 < np.count_nonzero(together < np.minimum(depths, starts[:, 2] - config.table_clearance_m)) < n  # both cases


def test_a_finger_whose_lower_edge_would_meet_an_occupied_cell_first_sweeps_no_further():
    """A touch at the height of a neck above a wide shoulder: its pad's rays pass over the
    shoulder's occupied cells, but the pad's lower edge meets them, and the executor stops
    there; with blocking edges the predicted sweep ends there too, so it gains less."""
    from actor_drake.planning.sensor_model import touch_edge_rays, touch_rays

    grid = make_grid(BOX)
    start, direction, travel = np.array([[0.1, 0.0, 0.1]]), np.array([[-1.0, 0.0, 0.0]]), np.array([0.15])
    edge = touch_edge_rays(start, direction, travel)
    rays = touch_rays(start, direction, travel)
    assert edge.origins_W[:, 2].max() < rays.origins_W[:, 2].min()  # the edge lies below every taxel
    # An occupied cell on the edge's path, [0.01, 0.02] m in x (entered 8 cm along the line),
    # below the taxel rays' cells.
    cell, _ = grid.geometry.cell_of(edge.origins_W[1:2] + [-0.085, 0.0, -0.001])
    grid.log_odds.reshape(-1)[cell] = 3.0
    touch = TouchAction(start[0], direction[0], float(travel[0]))
    whole = expected_information_gain(grid, [touch])[0]
    blocked = expected_information_gain(grid, [touch], blocking_edges=True)[0]
    shorter = expected_information_gain(grid, [TouchAction(start[0], direction[0], 0.08)])[0]
    assert blocked == pytest.approx(shorter, rel=1e-12) and 0.0 < blocked < whole


def test_the_top_probe_brings_the_left_fingertip_down_on_the_footprints_centre():
    from actor_drake.actions.motion import R_WG
    from actor_drake.actions.types import ActionResult, Outcome
    from actor_drake.planning.action_space import ActionSpaceConfig, top_probe_pinches
    from actor_drake.planning.occupancy import BoundingBox2D
    from actor_drake.planning.planner import PlannerConfig, make_planner
    from actor_drake.tactile.layout import DEFAULT_GRIPPER

    bbox = BoundingBox2D.coerce([[0.0, -0.02], [0.12, 0.04]])  # 12 x 6 cm: the shorter side along y
    probe, = top_probe_pinches(bbox, 0.2, ActionSpaceConfig(box_height_m=0.15))
    tip_G, _ = DEFAULT_GRIPPER.taxels_G(DEFAULT_GRIPPER.stroke_m)[("left", "tip")]
    tip_xy = probe.start_W[:2] + R_WG(probe.yaw_rad)[:2, :2] @ tip_G.mean(axis=0)[:2]
    np.testing.assert_allclose(tip_xy, bbox.center_xy_m, atol=1e-9)
    assert probe.yaw_rad == pytest.approx(np.pi / 2) and probe.start_W[2] == 0.2
    assert 0.05 <= probe.depth_m <= 0.2 - ActionSpaceConfig().min_tip_height_m
    rng = np.random.default_rng(0)
    probing = make_planner(PlannerConfig(top_probe=True, grid_height_m=0.2), bbox)
    first = probing.next_action(rng)
    assert first.kind == "pinch" and np.allclose(first.start_W, top_probe_pinches(bbox, 0.2, ActionSpaceConfig())[0].start_W)
    assert make_planner(PlannerConfig(grid_height_m=0.2, top_probe=False), bbox).next_action(rng).kind == "touch"
    # The edge probe: the tip pad across the longer edge's middle, its outer taxel at the edge.
    centre, edge = top_probe_pinches(bbox, 0.2, ActionSpaceConfig(box_height_m=0.15), edge=True)
    assert np.allclose(centre.start_W, probe.start_W)
    taxels_W = edge.start_W[:2] + tip_G[:, :2] @ R_WG(edge.yaw_rad)[:2, :2].T
    np.testing.assert_allclose(taxels_W[:, 0], bbox.center_xy_m[0], atol=1e-9)  # across the edge (along x)
    pitch = np.ptp(tip_G[:, 1]) / (len(tip_G) - 1)
    assert taxels_W[:, 1].max() + pitch / 2 == pytest.approx(bbox.max_xy_m[1])  # the outer end on the edge
    two = make_planner(PlannerConfig(grid_height_m=0.2, edge_probe=True), bbox)
    firsts = []
    for _ in range(3):
        firsts.append(two.next_action(rng))
        two.update(ActionResult(firsts[-1], Outcome.MISS))
    assert [a.kind for a in firsts[:2]] == ["pinch", "pinch"] and np.allclose(firsts[1].start_W, edge.start_W)
    assert firsts[2].kind == "touch"
    with pytest.raises(ConfigError, match="edge_probe needs the top probe"):
        PlannerConfig(edge_probe=True, top_probe=False)


def test_the_top_probe_finds_the_height_when_none_is_given():
    from actor_drake.actions.types import ActionResult, Outcome
    from actor_drake.planning.occupancy import BoundingBox2D
    from actor_drake.planning.planner import GRID_MARGIN_ABOVE_M, PlannerConfig, fitted_to_box, make_planner

    bbox = BoundingBox2D.coerce([[-0.04, -0.04], [0.04, 0.04]])
    planner = make_planner(PlannerConfig(height_from_probe=True), bbox)  # the preset 0.4 m grid
    probe = planner.next_action(np.random.default_rng(0))
    assert probe.kind == "pinch" and probe.depth_m == pytest.approx(0.4 - 0.01)  # down to the table's margin
    planner.update(ActionResult(probe, Outcome.CONTACT, contact_points_W=np.array([[0.0, 0.0, 0.118], [0.0, 0.01, 0.12]])))
    assert planner.config.action_space.box_height_m == pytest.approx(0.12)
    assert planner.config.grid_height_m == pytest.approx(0.12 + GRID_MARGIN_ABOVE_M)
    assert planner.grid.config.height_m == pytest.approx(0.15) and planner.num_tactile_points == 2
    assert all(a.start_W[2] <= 0.15 + 1e-9 for a in [planner.next_action(np.random.default_rng(i)) for i in range(5)])
    # A probe that finds nothing leaves the preset height; with a known height it changes nothing.
    missed = make_planner(PlannerConfig(height_from_probe=True), bbox)
    missed.update(ActionResult(missed.next_action(np.random.default_rng(0)), Outcome.MISS))
    assert missed.config.grid_height_m == 0.4
    known = make_planner(fitted_to_box(PlannerConfig(height_from_probe=True), box_height_m=0.2), bbox)
    known.update(ActionResult(known.next_action(np.random.default_rng(0)), Outcome.CONTACT,
                              contact_points_W=np.array([[0.0, 0.0, 0.1]])))
    assert known.config.action_space.box_height_m == 0.2
    with pytest.raises(ConfigError, match="height_from_probe"):
        PlannerConfig(height_from_probe=True, top_probe=False)


def test_two_top_probes_find_a_vessels_rim_above_its_floor():
    from actor_drake.actions.types import ActionResult, Outcome
    from actor_drake.planning.occupancy import BoundingBox2D
    from actor_drake.planning.planner import PlannerConfig, make_planner

    bbox = BoundingBox2D.coerce([[-0.04, -0.04], [0.04, 0.04]])
    planner = make_planner(PlannerConfig(height_from_probe=True, edge_probe=True), bbox)
    centre = planner.next_action(np.random.default_rng(0))
    planner.update(ActionResult(centre, Outcome.CONTACT, contact_points_W=np.array([[0.0, 0.0, 0.01]])))  # the floor
    assert planner.config.grid_height_m == 0.4  # not fitted before the last probe
    edge = planner.next_action(np.random.default_rng(0))
    planner.update(ActionResult(edge, Outcome.CONTACT, contact_points_W=np.array([[0.0, 0.038, 0.1]])))  # the rim
    assert planner.config.action_space.box_height_m == pytest.approx(0.1)
    assert planner.num_tactile_points == 2 and planner.grid.config.height_m == pytest.approx(0.13)
    floor_cell, inside = planner.grid.geometry.cell_of(np.array([[0.0, 0.0, 0.01]]))
    assert inside[0] and planner.grid.probabilities().reshape(-1)[floor_cell[0]] > 0.5  # the first probe kept
