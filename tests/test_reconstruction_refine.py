"""The refinements of a dense reconstruction: the even spread of its points within their
tangent planes and the snap onto the planes of its measured points."""

import numpy as np
import pytest

from actor_drake.reconstruction.refine import (median_spacing_m, smallest_eigenvectors, snap_to_measured, spread_evenly,
                                               symmetric_eigenvalues)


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


def test_smallest_eigenvectors_agree_with_eigh_and_stay_in_the_eigenspace_when_it_is_not_unique():
    rng = np.random.default_rng(5)
    spread = rng.normal(size=(500, 12, 3)) * rng.uniform(0.001, 1.0, (500, 1, 3))
    spread -= spread.mean(axis=1, keepdims=True)
    matrices = np.swapaxes(spread, 1, 2) @ spread
    expected = np.linalg.eigh(matrices)[1][:, :, 0]
    np.testing.assert_allclose(np.abs(np.einsum("mi,mi->m", smallest_eigenvectors(matrices), expected)), 1.0,
                               atol=1e-9)
    repeated = np.array([np.eye(3), np.diag([1.0, 1.0, 2.0]), np.diag([2.0, 1.0, 1.0]), np.zeros((3, 3)),
                         np.diag([0.0, 0.0, 1.0])])
    vectors = smallest_eigenvectors(repeated)
    np.testing.assert_allclose(np.linalg.norm(vectors, axis=1), 1.0)
    smallest = np.linalg.eigvalsh(repeated)[:, 0]
    np.testing.assert_allclose(np.einsum("mij,mj->mi", repeated, vectors), smallest[:, None] * vectors, atol=1e-12)



def test_closed_form_eigenvalues_agree_with_eigvalsh_in_every_case():
    rng = np.random.default_rng(6)
    spread = rng.normal(size=(500, 12, 3)) * rng.uniform(0.001, 1.0, (500, 1, 3))
    matrices = np.swapaxes(spread, 1, 2) @ spread
    special = np.array([np.eye(3), np.diag([1.0, 1.0, 2.0]), np.diag([2.0, 1.0, 1.0]), np.zeros((3, 3)),
                        np.diag([0.0, 0.0, 1.0]), np.diag([3.0, 1.0, 2.0])])
    for batch in (matrices, special):
        expected = np.linalg.eigvalsh(batch)
        scale = np.abs(expected).max(axis=1, keepdims=True) + 1e-300
        # arccos near +-1 keeps half the digits where eigenvalues repeat: 1e-7 of the largest.
        np.testing.assert_allclose(symmetric_eigenvalues(batch) / scale, expected / scale, atol=1e-7)

def _clumped(rng, n=2048):
    """A unit-square sample with half its points in a few tight clumps: the gaps a network leaves."""
    centres = rng.uniform(0.1, 0.9, (12, 2))
    clumps = centres[rng.integers(0, 12, n // 2)] + rng.normal(0.0, 0.02, (n // 2, 2))
    return np.clip(np.vstack([rng.uniform(0.0, 1.0, (n - n // 2, 2)), clumps]), 0.0, 1.0)


def test_the_spread_closes_the_gaps_of_a_clumped_sample_and_keeps_it_on_its_plane():
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(6)
    flat = _clumped(rng)
    tilt = np.linalg.qr(rng.normal(size=(3, 3)))[0]  # any plane, not only z = 0
    dense = np.column_stack([flat, np.zeros(len(flat))]) @ tilt.T
    spread = spread_evenly(dense)
    np.testing.assert_allclose((spread @ tilt)[:, 2], 0.0, atol=1e-12)  # within the plane only
    grid = np.column_stack([*(g.ravel() for g in np.meshgrid(*2 * [np.linspace(0.1, 0.9, 60)])), np.zeros(3600)])
    gap = lambda cloud: cKDTree(cloud @ tilt).query(grid)[0].mean()  # noqa: E731  (the cover half of Chamfer)
    assert gap(spread) < 0.92 * gap(dense)
    spacing = lambda cloud: cKDTree(cloud).query(cloud, k=2)[0][:, 1]  # noqa: E731
    assert spacing(spread).std() / spacing(spread).mean() < 0.9 * spacing(dense).std() / spacing(dense).mean()
    moved = np.linalg.norm(spread - dense, axis=1)
    assert moved.max() <= 2 * 0.5 * median_spacing_m(dense) + 1e-12  # two pushes of half a spacing at most


def test_the_spread_keeps_a_curved_surface_and_covers_it_better():
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(7)
    flat = _clumped(rng)
    radius = 0.03
    angle, height = 2 * np.pi * flat[:, 0], 0.1 * flat[:, 1]
    dense = np.column_stack([radius * np.cos(angle), radius * np.sin(angle), height])
    spread = spread_evenly(dense)
    off = np.abs(np.linalg.norm(spread[:, :2], axis=1) - radius)
    # A step along the tangent leaves the surface by little (0.1 mm at most against 0.9 mm pushes).
    assert off.max() < 0.2 * median_spacing_m(dense) and off.mean() < 0.02 * median_spacing_m(dense)
    a, h = rng.uniform(0, 2 * np.pi, 20000), rng.uniform(0.01, 0.09, 20000)
    truth = np.column_stack([radius * np.cos(a), radius * np.sin(a), h])
    assert cKDTree(spread).query(truth)[0].mean() < 0.9 * cKDTree(dense).query(truth)[0].mean()


@pytest.mark.parametrize("dense", [np.zeros((50, 3)), np.random.default_rng(8).normal(size=(6, 3))])
def test_a_cloud_at_one_place_or_smaller_than_a_neighbourhood_is_returned_as_it_is(dense):
    np.testing.assert_array_equal(spread_evenly(dense), dense)


def test_the_spread_leaves_its_input_unchanged_and_names_bad_clouds():
    from actor_drake.errors import PointCloudError

    dense = np.random.default_rng(9).normal(size=(100, 3))
    before = dense.copy()
    spread_evenly(dense)
    np.testing.assert_array_equal(dense, before)
    with pytest.raises(PointCloudError, match="reconstruction has 4 point"):
        spread_evenly(np.full((4, 3), np.nan))


def test_reconstruct_spreads_the_network_points_before_the_snap_by_default(tiny_weights):
    from actor_drake.reconstruction.inference import reconstruct

    rng = np.random.default_rng(10)
    angle, height = rng.uniform(0, 2 * np.pi, 50), rng.uniform(0.0, 0.1, 50)
    sparse = np.column_stack([0.03 * np.cos(angle), 0.03 * np.sin(angle), height])
    network = reconstruct(sparse, weights=tiny_weights, merge=False, snap=False, spread=False)
    np.testing.assert_allclose(reconstruct(sparse, weights=tiny_weights, merge=False, snap=False),
                               spread_evenly(network), atol=1e-12)
    np.testing.assert_allclose(reconstruct(sparse, weights=tiny_weights, merge=False),
                               snap_to_measured(spread_evenly(network), sparse), atol=1e-12)
    assert not np.allclose(spread_evenly(network), network)


@pytest.mark.slow
def test_the_latency_benchmark_times_each_stage_of_a_reconstruction_alone():
    from benchmarks.bench_reconstruction import inference_latency_s

    latency = inference_latency_s(repeats=1)
    assert all(latency[f"{stage}_median_s"] > 0.0 for stage in ("actor", "forward", "spread", "snap"))
    assert latency["num_points"] == 120 and latency["gpis_s"] > 0.0


def test_the_latency_line_judges_the_call_against_each_bound(capsys):
    from benchmarks.bench_reconstruction import _print_latency

    stages = {f"{stage}_median_s": 0.005 for stage in ("forward", "spread", "snap")}
    _print_latency({"num_points": 120, "threads": 2, "actor_median_s": 0.015, "gpis_s": 1.0, **stages})
    line = capsys.readouterr().out
    assert "target 20 ms: MET" in line and "target 10 ms: MISSED" in line


def test_covariance_entries_of_coordinate_first_neighbourhoods_are_the_scatter_matrices():
    from actor_drake.reconstruction.refine import covariance_entries

    rng = np.random.default_rng(8)
    near = rng.normal(size=(300, 7, 3)) * rng.uniform(0.001, 1.0, (300, 1, 3))
    centred = near - near.mean(axis=1, keepdims=True)
    matrices = np.swapaxes(centred, 1, 2) @ centred
    entries = covariance_entries(np.ascontiguousarray(np.moveaxis(centred, 2, 0)))
    expected = (matrices[:, 0, 0], matrices[:, 1, 1], matrices[:, 2, 2], matrices[:, 0, 1], matrices[:, 0, 2],
                matrices[:, 1, 2])
    for entry, value in zip(entries, expected):
        np.testing.assert_allclose(entry, value, rtol=1e-12, atol=1e-15)
