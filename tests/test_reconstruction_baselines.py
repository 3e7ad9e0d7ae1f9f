"""The convex-hull and raw-input baselines, and merging the input into a reconstruction."""

import numpy as np
import pytest

from actor_drake.errors import PointCloudError
from actor_drake.metrics import chamfer, nearest_distances
from actor_drake.reconstruction.baselines import convex_hull_mesh, hull_reconstruct, input_reconstruct
from actor_drake.reconstruction.inference import merge_input


def _box_corners_and_faces(rng, n=200):
    """Points on the faces of a 4 x 6 x 10 cm box."""
    p = rng.uniform(0.0, 1.0, (n, 3))
    face = rng.integers(0, 3, n)
    p[np.arange(n), face] = rng.integers(0, 2, n)
    return p * [0.04, 0.06, 0.10]


def test_hull_samples_lie_on_the_hull_of_the_input():
    rng = np.random.default_rng(0)
    points = _box_corners_and_faces(rng)
    dense = hull_reconstruct(points, n_out=2048, seed=1)
    assert dense.shape == (2048, 3)
    mesh = convex_hull_mesh(points)
    assert mesh.is_volume and mesh.volume == pytest.approx(0.04 * 0.06 * 0.10, rel=0.1)
    # Every sample lies on the hull surface, inside the input's box.
    assert np.all(dense >= points.min(axis=0) - 1e-9) and np.all(dense <= points.max(axis=0) + 1e-9)
    assert mesh.nearest.signed_distance(dense[:200]) == pytest.approx(0.0, abs=1e-9)
    # Of a convex object the hull is a near-perfect reconstruction.
    truth = _box_corners_and_faces(np.random.default_rng(5), 2048)
    assert chamfer(dense, truth) < 0.006


def test_hull_of_a_flat_or_tiny_cloud_is_a_named_error():
    flat = np.column_stack([np.random.default_rng(0).random((30, 2)), np.zeros(30)])
    with pytest.raises(PointCloudError, match="convex hull"):
        hull_reconstruct(flat)
    with pytest.raises(PointCloudError, match="at least 4"):
        hull_reconstruct(np.eye(3))


def test_input_baseline_is_a_copy_of_the_input():
    points = np.random.default_rng(1).random((50, 3))
    out = input_reconstruct(points)
    np.testing.assert_array_equal(out, points)
    assert out is not points


def test_merge_swaps_each_input_point_for_one_output_point():
    rng = np.random.default_rng(2)
    dense, sparse = rng.random((300, 3)), rng.random((40, 3))
    merged = merge_input(dense, sparse)
    assert merged.shape == dense.shape
    assert nearest_distances(sparse, merged).max() == 0.0  # every input point is in the output
    assert np.count_nonzero(np.any(merged != dense, axis=1)) == 40  # and replaced exactly one point each
    with pytest.raises(PointCloudError, match="cannot merge"):
        merge_input(sparse, dense)
