import numpy as np
import pytest

from actor_drake.planning.raycast import GridGeometry, traverse, traverse_reference

GRID = GridGeometry(lower_W=np.array([-0.1, -0.08, 0.0]), resolution_m=0.01, shape=(20, 16, 30))


def _random_segments(rng, n):
    """Segments starting inside, outside and across the grid, in every direction."""
    lower, upper = GRID.lower_W, GRID.upper_W
    span = upper - lower
    origins = rng.uniform(lower - 0.3 * span, upper + 0.3 * span, (n, 3))
    ends = rng.uniform(lower - 0.3 * span, upper + 0.3 * span, (n, 3))
    return origins, ends


def _assert_same(a, b):
    for name in ("ray_index", "cell_index", "t_enter_m", "t_exit_m"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_vectorised_traversal_matches_per_ray_loop(rng):
    origins, ends = _random_segments(rng, 400)
    # Axis-aligned, zero-length and grid-missing segments too.
    special_o = np.array([[-0.095, 0.0, 0.155], [0.0, -0.075, 0.005], [0.0, 0.0, 0.1], [0.5, 0.5, 0.5], [0.0, 0.0, 0.35]])
    special_e = np.array([[0.095, 0.0, 0.155], [0.0, 0.075, 0.005], [0.0, 0.0, 0.1], [0.6, 0.5, 0.5], [0.0, 0.0, -0.05]])
    origins, ends = np.vstack([origins, special_o]), np.vstack([ends, special_e])
    fast, slow = traverse(origins, ends, GRID), traverse_reference(origins, ends, GRID)
    assert len(fast) > 1000
    _assert_same(fast, slow)
    cells_only = traverse(origins, ends, GRID, distances=False)
    np.testing.assert_array_equal(cells_only.ray_index, slow.ray_index)
    np.testing.assert_array_equal(cells_only.cell_index, slow.cell_index)
    assert len(cells_only.t_enter_m) == len(cells_only.t_exit_m) == 0


def test_axis_aligned_segment_visits_the_expected_cells():
    result = traverse([[-0.095, 0.005, 0.155]], [[-0.031, 0.005, 0.155]], GRID)
    ijk = np.stack(np.unravel_index(result.cell_index, GRID.shape), axis=1)
    np.testing.assert_array_equal(ijk[:, 0], np.arange(0, 7))
    assert np.all(ijk[:, 1] == 8) and np.all(ijk[:, 2] == 15)
    assert result.t_enter_m[0] == 0.0 and result.t_exit_m[-1] == pytest.approx(0.064)


def test_zero_length_and_missing_segments():
    result = traverse([[0.0, 0.0, 0.1], [1.0, 1.0, 1.0]], [[0.0, 0.0, 0.1], [2.0, 1.0, 1.0]], GRID)
    assert result.num_rays == 2
    np.testing.assert_array_equal(result.ray_index, [0])
    assert result.cell_index[0] == GRID.cell_of(np.array([[0.0, 0.0, 0.1]]))[0][0]


def test_traversal_matches_dense_sampling_of_each_segment(rng):
    origins, ends = _random_segments(rng, 150)
    result = traverse(origins, ends, GRID)
    spacing = 1e-4
    for r in range(len(origins)):
        visits = result.ray_index == r
        cells, t_in, t_out = result.cell_index[visits], result.t_enter_m[visits], result.t_exit_m[visits]
        length = np.linalg.norm(ends[r] - origins[r])
        t = np.arange(0.0, length, spacing)
        points = origins[r] + np.outer(t / length, ends[r] - origins[r])
        sample_cells, inside = GRID.cell_of(points)
        sampled = sample_cells[inside]
        if len(cells) == 0:
            assert len(sampled) == 0
            continue
        # Every sampled cell is visited, every visited cell that spans more than two samples
        # is sampled, in the same order, and the visits tile the clipped segment.
        assert set(sampled) <= set(cells)
        long_visits = cells[(t_out - t_in) > 2 * spacing]
        assert set(long_visits) <= set(sampled)
        first_seen = sampled[np.sort(np.unique(sampled, return_index=True)[1])]
        np.testing.assert_array_equal(first_seen, [c for c in cells if c in set(first_seen)])
        np.testing.assert_allclose(t_in[1:], t_out[:-1])
        assert t_in[0] == pytest.approx(t[inside][0], abs=spacing)
        assert t_out[-1] == pytest.approx(t[inside][-1], abs=spacing)
        # Consecutive cells are face neighbours.
        ijk = np.stack(np.unravel_index(cells, GRID.shape), axis=1)
        assert np.all(np.abs(np.diff(ijk, axis=0)).sum(axis=1) == 1)


def test_mismatched_or_non_finite_segments_are_rejected():
    with pytest.raises(ValueError, match="differ in shape"):
        traverse(np.zeros((2, 3)), np.zeros((3, 3)), GRID)
    with pytest.raises(ValueError, match="finite"):
        traverse([[np.nan, 0, 0]], [[0, 0, 0]], GRID)
