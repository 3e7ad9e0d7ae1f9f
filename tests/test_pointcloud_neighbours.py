"""The package's nearest-neighbour index against brute force and scipy's tree."""

import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

from actor_drake.pointcloud import NeighbourIndex, nearest_neighbours


def test_the_k_nearest_are_the_brute_force_ones_in_order_and_match_scipys_tree():
    rng = np.random.default_rng(0)
    reference, queries = rng.normal(size=(300, 3)), rng.normal(size=(50, 3))
    distances, indices = nearest_neighbours(reference, queries, k=5)
    brute = cdist(queries, reference)
    order = np.argsort(brute, axis=1)[:, :5]
    assert distances.shape == indices.shape == (50, 5) and indices.dtype == np.intp
    np.testing.assert_array_equal(indices, order)
    np.testing.assert_allclose(distances, np.take_along_axis(brute, order, axis=1), rtol=0, atol=1e-12)
    scipy_distances, scipy_indices = cKDTree(reference).query(queries, k=5)
    np.testing.assert_array_equal(indices, scipy_indices)
    np.testing.assert_allclose(distances, scipy_distances, rtol=0, atol=1e-12)


def test_one_neighbour_gives_flat_arrays_and_a_single_point_query_works():
    reference = np.array([[0.0, 0, 0], [1.0, 0, 0], [0.0, 2, 0]])
    index = NeighbourIndex(reference)
    distances, indices = index.query([[0.9, 0.1, 0.0], [0.0, 1.5, 0.0]])
    assert distances.shape == indices.shape == (2,) and indices.tolist() == [1, 2]
    distances, indices = index.query([0.1, 0.0, 0.0])
    assert indices.tolist() == [0] and distances[0] == pytest.approx(0.1)
    assert len(index) == 3 and index.query(np.zeros((0, 3)), k=2)[1].shape == (0, 2)


def test_float32_points_are_searched_in_float64():
    rng = np.random.default_rng(1)
    reference = rng.normal(size=(100, 3)).astype(np.float32)
    distances, indices = nearest_neighbours(reference, reference[:10].astype(np.float64), k=2)
    assert distances.dtype == np.float64 and indices[:, 0].tolist() == list(range(10))


@pytest.mark.parametrize("k", [0, 4, -1])
def test_more_neighbours_than_points_or_none_are_refused(k):
    with pytest.raises(ValueError, match="neighbours among 3 points"):
        NeighbourIndex(np.eye(3)).query(np.zeros((1, 3)), k=k)


def test_an_empty_or_flat_reference_is_refused():
    with pytest.raises(ValueError, match="N >= 1"):
        NeighbourIndex(np.zeros((0, 3)))
    with pytest.raises(ValueError, match="N >= 1"):
        NeighbourIndex(np.zeros(3))
