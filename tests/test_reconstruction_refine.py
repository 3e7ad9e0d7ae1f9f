"""The snap of a dense reconstruction onto the planes of its measured points."""

import numpy as np
import pytest

from actor_drake.reconstruction.refine import median_spacing_m, snap_to_measured


def _grid(spacing_m=0.01, n=6):
    xs = np.arange(n) * spacing_m
    x, y = np.meshgrid(xs, xs)
    return np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])


def test_points_near_a_measured_plane_land_on_it_and_keep_their_place_along_it():
    measured = _grid()
    rng = np.random.default_rng(0)
    near = np.column_stack([rng.uniform(0.0, 0.05, (200, 2)), rng.normal(0.0, 0.002, 200)])
    snapped = snap_to_measured(near, measured)
    np.testing.assert_allclose(snapped[:, :2], near[:, :2], atol=1e-12)  # along the normal only
    # What is left of each height is what the weight of its distance leaves: exactly, on a plane.
    from scipy.spatial import cKDTree

    distance = cKDTree(measured).query(near)[0]
    kept = 1.0 - np.exp(-(distance / (2.0 * median_spacing_m(measured))) ** 2)
    np.testing.assert_allclose(snapped[:, 2], kept * near[:, 2], atol=1e-12)
    assert np.abs(snapped[:, 2]).mean() < 0.2 * np.abs(near[:, 2]).mean()


def test_the_snap_fades_with_the_distance_from_the_measured_points():
    measured = _grid()
    radius = 2.0 * median_spacing_m(measured)
    assert median_spacing_m(measured) == pytest.approx(0.01)
    heights = np.array([0.001, 0.5 * radius, radius, 4.0 * radius])
    dense = np.column_stack([np.full(4, 0.02), np.full(4, 0.02), heights])
    moved = heights - snap_to_measured(dense, measured)[:, 2]
    np.testing.assert_allclose(moved / heights, np.exp(-(heights / radius) ** 2), rtol=1e-9)
    assert moved[-1] < 1e-6 * heights[-1]  # far from every measurement: the prior's point


def test_a_curved_surface_measured_sparsely_is_approached_from_a_noisy_prior():
    rng = np.random.default_rng(1)
    angle, height = rng.uniform(0, 2 * np.pi, 120), rng.uniform(0.0, 0.1, 120)
    measured = np.column_stack([0.03 * np.cos(angle), 0.03 * np.sin(angle), height])
    angle, height = rng.uniform(0, 2 * np.pi, 2048), rng.uniform(0.0, 0.1, 2048)
    radius = 0.03 + rng.normal(0.0, 0.0015, 2048)  # a prior 1.5 mm off the surface
    dense = np.column_stack([radius * np.cos(angle), radius * np.sin(angle), height])
    error = lambda cloud: np.abs(np.linalg.norm(cloud[:, :2], axis=1) - 0.03).mean()  # noqa: E731
    assert error(snap_to_measured(dense, measured)) < 0.7 * error(dense)


@pytest.mark.parametrize("measured", [
    np.column_stack([np.arange(8) * 0.004, np.zeros(8), np.zeros(8)]),  # a row of taxels: no plane
    np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]]),  # two points
    np.zeros((12, 3)),  # one place, many times
])
def test_measurements_that_span_no_plane_move_nothing(measured):
    dense = np.random.default_rng(2).normal(0.0, 0.01, (50, 3))
    snapped = snap_to_measured(dense, measured)
    assert np.all(np.isfinite(snapped))
    np.testing.assert_array_equal(snapped, dense)


def test_repeated_measured_points_change_nothing_and_the_input_is_not_changed():
    measured = _grid()
    dense = np.random.default_rng(3).normal(0.02, 0.005, (100, 3))
    before = dense.copy()
    np.testing.assert_array_equal(snap_to_measured(dense, np.vstack([measured, measured[:10]])),
                                  snap_to_measured(dense, measured))
    np.testing.assert_array_equal(dense, before)


def test_reconstruct_snaps_before_it_merges_by_default(tiny_weights):
    from actor_drake.reconstruction.inference import merge_input, reconstruct

    rng = np.random.default_rng(4)
    angle, height = rng.uniform(0, 2 * np.pi, 50), rng.uniform(0.0, 0.1, 50)  # all merged
    sparse = np.column_stack([0.03 * np.cos(angle), 0.03 * np.sin(angle), height])
    plain = reconstruct(sparse, weights=tiny_weights, merge=False, snap=False)
    np.testing.assert_allclose(reconstruct(sparse, weights=tiny_weights, merge=False),
                               snap_to_measured(plain, sparse), atol=1e-12)
    np.testing.assert_allclose(reconstruct(sparse, weights=tiny_weights),
                               merge_input(snap_to_measured(plain, sparse), sparse), atol=1e-12)


@pytest.mark.parametrize("dense, measured, message", [
    (np.full((4, 3), np.nan), _grid(), "reconstruction has 4 point"),
    (np.zeros((4, 3)), np.vstack([_grid(), [np.inf, 0.0, 0.0]]), "measured points has 1 point"),
    (np.zeros((4, 3)), np.zeros((0, 3)), "measured points is empty"),
    (np.zeros((4, 2)), _grid(), "shape"),
])
def test_bad_clouds_are_named_errors_not_nans(dense, measured, message):
    from actor_drake.errors import PointCloudError

    with pytest.raises(PointCloudError, match=message):
        snap_to_measured(dense, measured)
