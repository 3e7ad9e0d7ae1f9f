"""The aspect canonicalisation and the yaw hypotheses: pure functions, the ranges they rest on,
and what they do for the shipped weights on a shape outside the training proportions."""

import numpy as np
import pytest

from actor_drake.errors import ConfigError
from actor_drake.metrics import chamfer
from actor_drake.reconstruction.canonical import (TRAINING_ASPECT_RANGES, AspectCanonicalization, cloud_proportions,
                                                  input_fit_m, measure_training_aspect_ranges, section_coverage,
                                                  section_frame, yaw_turns)
from actor_drake.reconstruction.inference import reconstruct


def _box_cloud(extents_m, yaw_rad=0.0, count=400, seed=0):
    """Points on the surface of a box standing on z = 0, turned about z."""
    rng = np.random.default_rng(seed)
    half = np.asarray(extents_m) / 2.0
    points = rng.uniform(-half, half, size=(count, 3))
    faces = rng.integers(0, 3, size=count)
    points[np.arange(count), faces] = np.where(rng.random(count) < 0.5, -1.0, 1.0) * half[faces]
    points[:, 2] += half[2]
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    return points @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]).T + [0.3, -0.2, 0.0]


def test_the_section_frame_finds_the_widest_axis_whatever_the_yaw():
    points = _box_cloud([0.10, 0.04, 0.08], yaw_rad=0.7)
    rotation, centre = section_frame(points)
    assert np.isclose(np.linalg.det(rotation), 1.0)
    assert abs(abs(rotation[:, 0] @ [np.cos(0.7), np.sin(0.7)]) - 1.0) < 1e-2  # widest axis first
    np.testing.assert_allclose(centre, [0.3, -0.2], atol=5e-3)
    height_to_width, section_ratio = cloud_proportions(points, floor_z_m=0.0)
    assert height_to_width == pytest.approx(0.8, abs=0.02) and section_ratio == pytest.approx(0.4, abs=0.02)


def test_a_squat_flat_tin_is_stretched_into_the_trained_proportions_and_mapped_back_exactly():
    points = _box_cloud([0.10, 0.05, 0.04], yaw_rad=-0.4)  # section 0.5, height 0.4: both below a can's
    canonical = AspectCanonicalization.fit(points, category="can", floor_z_m=0.0)
    stretched = canonical.apply(points)
    height_to_width, section_ratio = cloud_proportions(stretched, floor_z_m=0.0)
    bounds = TRAINING_ASPECT_RANGES["can"]
    assert section_ratio == pytest.approx(bounds.section_ratio[0], abs=0.01)
    assert height_to_width == pytest.approx(bounds.height_to_width[0], abs=0.01)
    assert stretched[:, 2].min() == pytest.approx(points[:, 2].min())  # stretched about the floor
    np.testing.assert_allclose(canonical.invert(stretched), points, atol=1e-12)


def test_a_cloud_within_the_range_or_of_unknown_category_is_only_turned():
    bottle_like = _box_cloud([0.06, 0.055, 0.20], yaw_rad=1.1)
    for category in ("bottle", None):
        canonical = AspectCanonicalization.fit(bottle_like, category=category, floor_z_m=0.0)
        np.testing.assert_array_equal(canonical.scale, np.ones(3))
        np.testing.assert_allclose(canonical.invert(canonical.apply(bottle_like)), bottle_like, atol=1e-12)


def test_a_cloud_from_one_side_is_left_as_it_is():
    rng = np.random.default_rng(0)
    azimuth, z = rng.uniform(-np.pi, np.pi, 200), rng.uniform(0.035, 0.2, 200)
    around = np.column_stack([0.03 * np.cos(azimuth), 0.015 * np.sin(azimuth), z])  # a flat bottle's wall
    assert section_coverage(around) == 12
    one_side = around[np.abs(azimuth) < 1.0]  # touches on one flank
    assert section_coverage(one_side) < 12
    canonical = AspectCanonicalization.fit(one_side, category="can", floor_z_m=0.0)
    np.testing.assert_array_equal(canonical.scale, np.ones(3))
    np.testing.assert_array_equal(canonical.apply(one_side), one_side)


def test_no_axis_is_stretched_more_than_the_cap():
    sheet = _box_cloud([0.10, 0.002, 0.30])
    canonical = AspectCanonicalization.fit(sheet, category="can", floor_z_m=0.0)
    assert np.all(canonical.scale <= 4.0) and np.all(canonical.scale >= 0.25)


@pytest.mark.slow
def test_the_ranges_are_those_of_the_training_generator():
    assert measure_training_aspect_ranges() == TRAINING_ASPECT_RANGES


def test_yaw_turns_and_the_input_fit():
    turns = yaw_turns(4)
    assert len(turns) == 4 and np.allclose(turns[0], np.eye(3))
    np.testing.assert_allclose(turns[1] @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-12)
    cloud = _box_cloud([0.05, 0.05, 0.05])
    assert input_fit_m(cloud, cloud[:50]) == 0.0
    assert input_fit_m(cloud, cloud[:50] + [0.0, 0.0, 0.01]) > 0.0


def test_a_floor_that_is_not_finite_is_a_point_cloud_error(tiny_weights):
    from actor_drake.errors import PointCloudError

    cloud = _box_cloud([0.05, 0.05, 0.10], count=60)
    for floor in (float("nan"), float("inf")):
        with pytest.raises(PointCloudError, match="floor height must be finite"):
            AspectCanonicalization.fit(cloud, category="can", floor_z_m=floor)
        with pytest.raises(PointCloudError, match="floor height must be finite"):
            reconstruct(cloud, category="can", weights=tiny_weights, floor_z_m=floor, canonical_aspect=True)


@pytest.mark.parametrize("bad", [0, -1, 2.5, True, "4"])
def test_bad_yaw_hypotheses_raise_a_config_error(tiny_weights, bad):
    cloud = _box_cloud([0.05, 0.05, 0.10], count=60)
    with pytest.raises(ConfigError, match="yaw_hypotheses must be a positive integer"):
        reconstruct(cloud, weights=tiny_weights, yaw_hypotheses=bad)


def test_the_options_follow_a_shift_of_the_cloud(tiny_weights):
    cloud = _box_cloud([0.09, 0.05, 0.04], yaw_rad=0.3, count=100)
    dense = reconstruct(cloud, category="can", weights=tiny_weights, canonical_aspect=True, yaw_hypotheses=3)
    moved = reconstruct(cloud + [0.5, 0.25, 0.1], category="can", weights=tiny_weights, canonical_aspect=True,
                        yaw_hypotheses=3)
    np.testing.assert_allclose(moved, dense + [0.5, 0.25, 0.1], atol=1e-5)


def test_reconstruct_canonicalises_with_one_turn_by_default(tiny_weights):
    from actor_drake.reconstruction import inference

    assert (inference.CANONICAL_ASPECT, inference.YAW_HYPOTHESES) == (True, 1)
    cloud = np.random.default_rng(12).normal(0.0, 0.03, (60, 3)) * [1.0, 0.5, 1.0] + [0.0, 0.0, 0.06]
    default = reconstruct(cloud, category="can", weights=tiny_weights, floor_z_m=0.0)
    np.testing.assert_array_equal(default, reconstruct(cloud, category="can", weights=tiny_weights, floor_z_m=0.0,
                                                       canonical_aspect=True, yaw_hypotheses=1))
    assert not np.allclose(default, reconstruct(cloud, category="can", weights=tiny_weights, floor_z_m=0.0,
                                                canonical_aspect=False))

def test_the_shipped_weights_keep_an_oval_tin_to_its_height_only_with_the_canonicalisation():
    """The held-out oval tin (44 mm tall, 97 mm long) is squatter than any training can;
    without the canonicalisation the network (with the spread) puts a seventh of its points
    more than 5 mm above or below it; with it (the default, one turn) less than half as many."""
    from benchmarks.bench_reconstruction import FAMILY_SEED_START, tactile_clouds
    from actor_drake.objects.families import make_family_object

    mesh = make_family_object("can", FAMILY_SEED_START, "oval")
    truth, sparse = next(tactile_clouds(mesh, "can/oval#0", 1, 0, 0.005))
    low, high = truth[:, 2].min() - 0.005, truth[:, 2].max() + 0.005

    def share_outside_the_height(dense):
        return float(np.mean((dense[:, 2] < low) | (dense[:, 2] > high)))

    plain = reconstruct(sparse, "can", floor_z_m=0.0, merge=False, canonical_aspect=False)
    canonical = reconstruct(sparse, "can", floor_z_m=0.0, merge=False)
    assert share_outside_the_height(plain) > 0.08
    assert share_outside_the_height(canonical) < 0.5 * share_outside_the_height(plain)
    assert chamfer(canonical, truth) < 0.8 * chamfer(plain, truth)


def test_the_ab_benchmark_counts_the_objects_lost_to_the_hull(capsys):
    from benchmarks.bench_reconstruction import print_ab_tables

    cd = {"a": {"as shipped": 0.008, "canonical": 0.006, "hull": 0.007},
          "b": {"as shipped": 0.004, "canonical": 0.005, "hull": 0.010}}
    records = [{"object": o, "set": "families", "reach": "base", "cloud": 0, "method": m, "chamfer": v,
                "emd": 2 * v, "seconds": 0.01} for o, methods in cd.items() for m, v in methods.items()]
    means = print_ab_tables(records, "the test's runs")
    printed = capsys.readouterr().out
    assert "== families/base: the test's runs; mm ==" in printed
    assert "as shipped: CD 29.4 % below the hull on average, worst object -14.3 %; loses to the hull on 1 of 2" in printed
    assert "canonical: CD 35.3 % below the hull on average, worst object 14.3 %; loses to the hull on 0 of 2" in printed
    assert "canonical against as shipped: CD 8.3 % lower, EMD 8.3 % lower (mean of objects); lower CD on 1 of 2" in printed
    assert means["families/base"]["canonical"]["chamfer"] == pytest.approx(0.0055)


@pytest.mark.slow
def test_the_weights_ab_runs_both_files_on_the_same_clouds(tmp_path):
    import torch

    from actor_drake.reconstruction.network import ActorNet, NetworkConfig
    from actor_drake.reconstruction.train import save_weights
    from benchmarks.bench_reconstruction import ab_records, weights_runs

    paths = []
    for seed in (0, 1):
        torch.manual_seed(seed)
        net = ActorNet(NetworkConfig.tiny())
        with torch.no_grad():
            net(torch.rand(8, 50, 3))
        paths.append(tmp_path / f"tiny{seed}.pt")
        save_weights(net.eval(), paths[-1], categories=("bottle", "can", "cup", "wineglass", "spray", "detergent"))
    records = ab_records(1, weights_runs(*map(str, paths)), sets=("test",), reaches=("robot",))
    assert [r["method"] for r in records[:3]] == ["reference", "candidate", "hull"] and len(records) == 27
    by = {(r["object"], r["method"]): r["chamfer"] for r in records}
    assert all(np.isfinite(v) and v > 0 for v in by.values())
    assert any(by[(o, "reference")] != by[(o, "candidate")] for o, _ in by)  # two different networks
    same = ab_records(1, weights_runs(str(paths[0]), str(paths[0])), sets=("test",), reaches=("robot",))
    assert all(a["chamfer"] == b["chamfer"] for a, b in zip(same[::3], same[1::3]))  # same file, same clouds


@pytest.mark.parametrize("make_runs, step", [("snap_runs", "snap"), ("spread_runs", "spread")])
def test_the_refinement_ab_runs_reconstruct_without_and_with_the_step(tiny_weights, make_runs, step):
    import benchmarks.bench_reconstruction as bench
    from actor_drake.metrics import chamfer
    from actor_drake.reconstruction.inference import reconstruct

    runs = getattr(bench, make_runs)(tiny_weights)
    assert list(runs) == [f"no {step}", step]
    name, category, _, _, _, truth, sparse = next(bench.benchmark_clouds(1, 0, ("test",), ("robot",), 1))
    assert chamfer(runs[step](sparse, category), truth) == chamfer(
        reconstruct(sparse, category, weights=tiny_weights, floor_z_m=0.0), truth)
    assert chamfer(runs[f"no {step}"](sparse, category), truth) == chamfer(
        reconstruct(sparse, category, weights=tiny_weights, floor_z_m=0.0, **{step: False}), truth)
    assert chamfer(runs[f"no {step}"](sparse, category), truth) != chamfer(runs[step](sparse, category), truth)


def test_the_category_ab_runs_a_conditioned_file_unknown_and_told_and_refuses_an_unconditioned_one(
        tmp_path, tiny_weights, capsys):
    from dataclasses import replace

    import torch

    from actor_drake.metrics import chamfer
    from actor_drake.objects import CATEGORIES
    from actor_drake.reconstruction.inference import reconstruct
    from actor_drake.reconstruction.network import ActorNet, NetworkConfig
    from actor_drake.reconstruction.train import save_weights
    from benchmarks.bench_reconstruction import benchmark_clouds, category_runs, main

    torch.manual_seed(0)
    net = ActorNet(replace(NetworkConfig.tiny(), category_count=len(CATEGORIES)))
    with torch.no_grad():
        net.category_embedding.weight.normal_(0.0, 1.0)
        net(torch.rand(8, 50, 3))
    path = tmp_path / "told.pt"
    save_weights(net.eval(), path, categories=tuple(CATEGORIES))
    runs = category_runs(path)
    assert list(runs) == ["unknown", "told"]
    name, category, _, _, _, truth, sparse = next(benchmark_clouds(1, 0, ("test",), ("robot",), 1))
    assert chamfer(runs["told"](sparse, category), truth) == chamfer(
        reconstruct(sparse, category, weights=path, floor_z_m=0.0), truth)
    assert chamfer(runs["unknown"](sparse, category), truth) == chamfer(
        reconstruct(sparse, None, weights=path, floor_z_m=0.0), truth)
    assert chamfer(runs["unknown"](sparse, category), truth) != chamfer(runs["told"](sparse, category), truth)
    with pytest.raises(SystemExit) as stop:
        main(["--category-ab", "--weights", str(tiny_weights)])
    err = capsys.readouterr().err.strip()
    assert stop.value.code == 2 and len(err.splitlines()) == 1 and "not told the category" in err


def test_the_benchmark_names_a_missing_weights_file_in_one_line(capsys):
    from benchmarks.bench_reconstruction import main

    with pytest.raises(SystemExit) as stop:
        main(["--weights-ab", "/no/such/weights.pt"])
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "/no/such/weights.pt" in err


def test_the_benchmarks_patches_reach_clusters_its_clouds_where_the_robot_reach_spreads_them():
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    from benchmarks.bench_reconstruction import REACH_FLOOR_M, tactile_clouds

    def groups(points, gap_m=0.012):
        tree = cKDTree(points)
        return connected_components(tree.sparse_distance_matrix(tree, gap_m))[0]

    for name in ("can", "bottle_1"):
        for truth, sparse in tactile_clouds(name, name, 2, 0, REACH_FLOOR_M):
            assert groups(sparse) >= 15  # spread over the reachable surface
        patches = list(tactile_clouds(name, name, 2, 0, REACH_FLOOR_M, patches=True))
        for truth, sparse in patches:
            assert 100 <= len(sparse) <= 120 and sparse[:, 2].min() >= REACH_FLOOR_M - 1e-9
            assert cKDTree(truth).query(sparse)[0].max() < 1e-9  # surface samples
            assert groups(sparse) <= 8  # at most 8 touched places


def test_the_weights_ab_scores_the_pose_each_files_reconstruction_of_an_explored_cloud_leads_to(tmp_path, capsys):
    from benchmarks.bench_reconstruction import REACH_FLOOR_M, explored_pose_errors, print_pose_table, tactile_clouds

    # A recorded cloud as benchmarks.explored_clouds writes it: about 110 touches on the test can.
    truth, points = next(tactile_clouds("can", "can", 1, 0, REACH_FLOOR_M))
    np.savez_compressed(tmp_path / "can_seed0.npz", points=points, normals=np.zeros_like(points), truth=truth,
                        category="can")
    records = explored_pose_errors(tmp_path, {"reference": None, "candidate": None})
    assert [(r["object"], r["method"]) for r in records] == [("can_seed0", "reference"), ("can_seed0", "candidate")]
    assert records[0]["adi"] == records[1]["adi"] and records[0]["chamfer"] == records[1]["chamfer"]
    # The shipped weights' can, placed on its touches, lies within a centimetre of the true surface.
    assert 0 < records[0]["adi"] < 0.01 and 0 < records[0]["chamfer"] < 0.015
    assert 0 < records[0]["in_place"] < records[0]["chamfer"]  # one way of the two Chamfer sums
    summary = print_pose_table(records)
    assert summary["mean"]["candidate"]["adi"] == pytest.approx(records[0]["adi"])
    assert "pose error lower on 0 of 1 clouds" in capsys.readouterr().out
    # A cloud too small for any method is left out, as the A/B tables leave it out.
    np.savez_compressed(tmp_path / "bottle_2_seed9.npz", points=points[:5], normals=np.zeros((5, 3)), truth=truth,
                        category="bottle")
    assert [r["object"] for r in explored_pose_errors(tmp_path, {"reference": None})] == ["can_seed0"]


def test_the_benchmark_names_an_explored_directory_without_episodes_in_one_line(tmp_path, capsys):
    from benchmarks.bench_reconstruction import main

    with pytest.raises(SystemExit) as stop:
        main(["--snap-ab", "--explored", str(tmp_path / "none")])
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no recorded explore episodes" in err


@pytest.mark.parametrize("argv, message", [
    (["--snap-ab", "--yaw-hypotheses", "2"], "apply to the tables (and --yaw-hypotheses to --aspect-ab) only"),
    (["--aspect-ab", "--no-canonical-aspect"], "apply to the tables (and --yaw-hypotheses to --aspect-ab) only"),
    (["--yaw-hypotheses", "0"], "must be a positive integer"),
])
def test_the_benchmark_refuses_yaw_hypotheses_it_would_not_use_in_one_line(argv, message, capsys):
    from benchmarks.bench_reconstruction import main

    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2
    assert message in capsys.readouterr().err.strip().splitlines()[-1]


def test_the_aspect_ab_and_the_tables_run_the_yaw_hypotheses_asked_for(tiny_weights, monkeypatch):
    import benchmarks.bench_reconstruction as bench
    from actor_drake.reconstruction import inference

    seen = []
    original = inference.reconstruct

    def recording(*args, **kwargs):
        seen.append((kwargs.get("canonical_aspect"), kwargs.get("yaw_hypotheses")))
        return original(*args, **kwargs)

    monkeypatch.setattr(inference, "reconstruct", recording)
    sparse = np.random.default_rng(11).normal(0.0, 0.03, (60, 3)) + [0.0, 0.0, 0.06]
    bench.aspect_runs(tiny_weights, 2)["canonical"](sparse, "can")
    bench.aspect_runs(tiny_weights)["no canonical"](sparse, "can")
    bench.reconstructions(sparse, "can", tiny_weights, 0, canonical_aspect=False, yaw_hypotheses=3)
    bench.reconstructions(sparse, "can", tiny_weights, 0)
    assert seen == [(True, 2), (False, 1)] + 2 * [(False, 3)] + 2 * [(None, None)]  # None: reconstruct's default
