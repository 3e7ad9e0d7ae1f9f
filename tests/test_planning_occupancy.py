import numpy as np
import pytest

from actor_drake.errors import ConfigError
from actor_drake.planning.action_space import ActionSpaceConfig
from actor_drake.planning.nbt import sample_candidates
from actor_drake.planning.occupancy import (
    BoundingBox2D,
    OccupancyGridConfig,
    binary_entropy_bits,
    logit,
    make_grid,
    probability,
)
from actor_drake.planning.voxel_world import VoxelWorld

BOX = [[-0.04, -0.04], [0.04, 0.04]]


def test_grid_covers_box_plus_margin_up_to_preset_height():
    grid = make_grid(BOX)
    assert grid.shape == (12, 12, 40)  # 8 cm + 2 x 2 cm margin at 1 cm, 0.4 m high
    np.testing.assert_allclose(grid.geometry.lower_W, [-0.06, -0.06, 0.0])
    np.testing.assert_allclose(grid.probabilities(), 0.5)
    assert grid.entropy_bits() == pytest.approx(grid.num_cells)
    assert grid.nbytes == grid.num_cells * 8
    assert make_grid(BOX, OccupancyGridConfig(resolution_m=0.005)).shape == (24, 24, 80)


def test_binary_entropy_is_the_standard_formula():
    p = np.array([0.0, 0.12, 0.3, 0.5, 0.7, 0.97, 1.0])
    expected = [0.0, *(-(q * np.log2(q) + (1 - q) * np.log2(1 - q)) for q in p[1:-1]), 0.0]
    np.testing.assert_allclose(binary_entropy_bits(p), expected)
    assert binary_entropy_bits(0.5) == 1.0
    np.testing.assert_allclose(probability(logit([0.2, 0.7])), [0.2, 0.7])


def test_ray_update_marks_end_cell_hit_and_traversed_cells_miss():
    grid = make_grid(BOX)
    origin, end = np.array([-0.055, 0.005, 0.105]), np.array([-0.005, 0.005, 0.105])
    hits, misses = grid.integrate_rays([origin], [end], [True])
    p = grid.probabilities().reshape(-1)
    end_cell = grid.geometry.cell_of(end[None])[0][0]
    np.testing.assert_array_equal(hits, [end_cell])
    assert len(misses) == 5
    assert p[end_cell] == pytest.approx(0.7)
    np.testing.assert_allclose(p[misses], 0.4)
    assert np.count_nonzero(p != 0.5) == 6
    # A second identical scan moves the same cells further; many scans stop at the clamps.
    grid.integrate_rays([origin], [end], [True])
    assert grid.probabilities().reshape(-1)[end_cell] == pytest.approx(0.7 ** 2 / (0.7 ** 2 + 0.3 ** 2))
    for _ in range(30):
        grid.integrate_rays([origin], [end], [True])
    p = grid.probabilities().reshape(-1)
    assert p[end_cell] == pytest.approx(0.97) and np.allclose(p[misses], 0.12)


def test_one_update_per_cell_per_scan_and_hits_win():
    grid = make_grid(BOX)
    # Two parallel rays in the same cells: one stops in cell c, the other passes through c.
    origins = np.array([[-0.055, 0.002, 0.101], [-0.055, 0.004, 0.103]])
    ends = np.array([[-0.0251, 0.002, 0.101], [0.035, 0.004, 0.103]])
    hits, misses = grid.integrate_rays(origins, ends, [True, False])
    assert not set(hits) & set(misses)
    p = grid.probabilities().reshape(-1)
    assert p[hits[0]] == pytest.approx(0.7)  # not 0.7 then a miss, and not two misses
    np.testing.assert_allclose(p[misses], 0.4)  # once each, though both rays cross them


def test_hit_flag_of_a_ray_ending_outside_the_grid_is_ignored():
    grid = make_grid(BOX)
    hits, misses = grid.integrate_rays([[-0.05, 0.0, 0.35]], [[-0.05, 0.0, 0.45]], [True])
    assert len(hits) == 0 and len(misses) == 5


def test_contact_points_count_as_hits():
    grid = make_grid(BOX)
    hits, _ = grid.integrate_rays(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, bool), contact_points_W=[[0.0, 0.0, 0.05]])
    assert grid.probabilities().reshape(-1)[hits[0]] == pytest.approx(0.7)


def test_entropy_drops_with_observations_and_never_rises_for_consistent_data():
    grid = make_grid(BOX)
    truth = VoxelWorld.cylinder(grid.geometry, radius_m=0.035, height_m=0.12)
    # The nominal extent (in a 40 cm grid the executor's would keep pinches above the object).
    candidates = sample_candidates(np.random.default_rng(3), grid.bbox, 40, grid.config.height_m,
                                   ActionSpaceConfig(cut_to_executable=False))
    entropies = [grid.entropy_bits()]
    for action in candidates:
        grid.integrate_result(truth.execute(action))
        entropies.append(grid.entropy_bits())
    steps = np.diff(entropies)
    assert np.all(steps <= 1e-9)
    assert np.count_nonzero(steps < -1.0) >= 35  # almost every action observes new cells
    # Observed cells moved towards the truth and no further than the clamps.
    p = grid.probabilities().reshape(-1)
    seen = p != 0.5
    assert np.all((p[seen] > 0.5) == truth.occupied[seen])
    assert p.min() >= 0.12 - 1e-12 and p.max() <= 0.97 + 1e-12


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"resolution_m": 0.0}, "resolution_m"),
        ({"p_hit": 0.4}, "p_hit"),
        ({"p_miss": 0.6}, "p_miss"),
        ({"p_clamp_min": 0.6}, "clamping"),
        ({"margin_m": -1.0}, "margin_m"),
    ],
)
def test_invalid_grid_configs_raise_config_error(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        OccupancyGridConfig(**kwargs)


def test_bounding_box_validation_and_construction():
    with pytest.raises(ConfigError, match="empty"):
        BoundingBox2D((0.0, 0.0), (0.0, 1.0))
    with pytest.raises(ConfigError, match="shape"):
        BoundingBox2D.coerce([1.0, 2.0, 3.0])
    box = BoundingBox2D.from_points(np.array([[0.1, -0.2, 0.0], [0.3, 0.2, 0.5]]))
    np.testing.assert_allclose(box.center_xy_m, [0.2, 0.0])
    np.testing.assert_allclose(box.size_xy_m, [0.2, 0.4])


def test_voxel_world_from_a_mesh_matches_the_analytic_cylinder():
    trimesh = pytest.importorskip("trimesh")
    pytest.importorskip("open3d")
    grid = make_grid(BOX)
    mesh = trimesh.creation.cylinder(radius=0.035, height=0.12, sections=96)
    mesh.apply_translation([0.0, 0.0, 0.06])
    from_mesh = VoxelWorld.from_mesh(grid.geometry, mesh).occupied
    analytic = VoxelWorld.cylinder(grid.geometry, radius_m=0.035, height_m=0.12).occupied
    assert np.all(from_mesh[analytic])  # everything inside, plus a shell of at most one cell
    centers = grid.cell_centers_W()[from_mesh & ~analytic]
    outside_by = np.maximum(np.hypot(centers[:, 0], centers[:, 1]) - 0.035, centers[:, 2] - 0.12)
    assert outside_by.max() <= 0.5 * np.sqrt(3.0) * 0.01 + 1e-6


def test_a_blocked_motion_teaches_the_grid_where_it_was_blocked_only_when_asked():
    from actor_drake.actions.types import ActionResult, Outcome, TouchAction

    action = TouchAction(np.array([0.1, 0.0, 0.1]), np.array([-1.0, 0.0, 0.0]), 0.1)
    result = ActionResult(action, Outcome.MISS, ray_origins_W=np.array([[0.1, 0.0, 0.105]]),
                          ray_ends_W=np.array([[0.06, 0.0, 0.105]]), ray_hit=np.array([False]), blocked=True,
                          blocked_ray_origins_W=np.array([[0.1, 0.0, 0.085]]),
                          blocked_ray_ends_W=np.array([[0.057, 0.0, 0.085]]))
    def p_at(grid, x_m):
        cell, _ = grid.geometry.cell_of(np.array([[x_m, 0.0, 0.085]]))
        return grid.probabilities().reshape(-1)[cell[0]]

    learned, plain = make_grid([[-0.05, -0.05], [0.05, 0.05]]), make_grid([[-0.05, -0.05], [0.05, 0.05]])
    learned.integrate_result(result)
    plain.integrate_result(result, blocked_rays=False)
    assert p_at(learned, 0.0565) > 0.5 and p_at(learned, 0.085) < 0.5  # blocked there, free before it
    assert p_at(plain, 0.0565) == pytest.approx(0.5) and p_at(plain, 0.085) == pytest.approx(0.5)
    # Set back onto the finger's web: the hit moves 9 mm back along the ray, and the cell
    # where the rim's hit was stays unknown (the ray no longer reaches it).
    webbed = make_grid([[-0.05, -0.05], [0.05, 0.05]])
    webbed.integrate_result(result, blocked_setback_m=0.009)
    assert p_at(webbed, 0.065) > 0.5 and p_at(webbed, 0.0565) == pytest.approx(0.5)
