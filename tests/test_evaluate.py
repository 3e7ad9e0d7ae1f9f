"""The evaluation's analysis on synthetic episodes (no simulation): cloud cuts, the action
count of the exploration curve, initial poses, pose and reconstruction rows, tables, the
report files and the worker orchestration."""

import csv
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from actor_drake.actions.types import ActionResult, Outcome, TouchAction
from actor_drake.cli import main as cli_main
from actor_drake.errors import ConfigError, PointCloudError
from actor_drake.metrics import adi, placement_error, rotation_angle_deg
from actor_drake.objects import make_test_object
from actor_drake.pipeline.evaluate import (
    EvaluationConfig,
    evaluation_config,
    analyse_episode,
    exploration_rows,
    perturbed_pose,
    pose_rows,
    reconstruction_cloud,
    reconstruction_rows,
    run_evaluation,
)
from actor_drake.pipeline.evaluation_report import write_report
from actor_drake.pipeline.evaluation_tables import exploration_table, headline, pose_table, reconstruction_table
from actor_drake.pipeline.config import ExploreConfig, explore_config
from actor_drake.pipeline.results import ActionRecord, ExploreResult
from actor_drake.pointcloud import sample_surface
from actor_drake.reconstruction.inference import CANONICAL_ASPECT

_SURFACES = {}


def _surface(name):
    if name not in _SURFACES:
        _SURFACES[name] = sample_surface(make_test_object(name), 2048, seed=0, return_normals=True)
    return _SURFACES[name]


def _record(index, outcome, num_points, chamfer_m=None):
    action = TouchAction(start_W=[0.3, 0.0, 0.05], direction_W=[-1.0, 0.0, 0.0])
    metrics = None if chamfer_m is None else {"chamfer": chamfer_m, "hausdorff": 3 * chamfer_m, "emd": 2 * chamfer_m}
    return ActionRecord(index=index, result=ActionResult(action, outcome), num_points=num_points, metrics=metrics)


def synthetic_result(name="can", strategy="nbt", seed=0, n_points=130, actions=6, yaw_rad=0.7,
                     reconstruction_noise_m=0.002) -> ExploreResult:
    """An episode as run_explore returns it, from the true surface: a tactile cloud of
    ``n_points`` off the bottom face (0.5 mm noise), a reconstruction = truth + noise,
    and a Chamfer curve that falls with the actions (rejected proposals interleaved)."""
    rng = np.random.default_rng(seed)
    model_O, normals_O = _surface(name)
    from pydrake.math import RigidTransform, RotationMatrix

    R, t = Rotation.from_euler("z", yaw_rad).as_matrix(), np.array([0.05, -0.02, 0.0])
    X_WO = RigidTransform(RotationMatrix(R), t)
    truth_W = model_O @ R.T + t
    reachable = np.flatnonzero(model_O[:, 2] > 0.005)
    pick = rng.choice(reachable, n_points, replace=False)
    tactile_W = truth_W[pick] + rng.normal(0.0, 5e-4, (n_points, 3))
    records, executed = [], 0
    for index in range(actions + 2):
        outcome = Outcome.REJECTED if index in (2, 5) else Outcome.CONTACT
        executed += outcome != Outcome.REJECTED
        cd = 0.02 / executed * (1 + 0.1 * seed) if executed >= 4 else None
        records.append(_record(index, outcome, min(n_points, 20 * executed), cd))
    return ExploreResult(
        config=explore_config(object=name, category="can" if name == "can" else "cup", strategy=strategy,
                              actions=actions, seed=seed, html=False),
        category="can" if name == "can" else "cup", X_WO=X_WO, truth_points_W=truth_W, model_points_O=model_O,
        tactile_points_W=tactile_W, tactile_normals_W=normals_O[pick] @ R.T, records=records,
        reconstruction_W=truth_W + rng.normal(0.0, reconstruction_noise_m, truth_W.shape),
        wall_time_s=1.0, sim_time_s=2.0)


def fake_reconstructors(truth_W):
    """'actor' returns the true surface with 1 mm noise, 'gpis' a 20 % inflated copy, 'hull'
    a 30 % inflated one and 'input' the input."""
    def actor(points, normals, category):
        assert normals is not None and normals.shape == points.shape
        return truth_W + np.random.default_rng(0).normal(0.0, 1e-3, truth_W.shape)

    def gpis(points, normals, category):
        centre = truth_W.mean(axis=0)
        return centre + 1.2 * (truth_W - centre)

    def hull(points, normals, category):
        centre = truth_W.mean(axis=0)
        return centre + 1.3 * (truth_W - centre)

    return {"actor": actor, "gpis": gpis, "hull": hull, "input": lambda points, normals, category: points}


def fake_episode_task(episode: ExploreConfig, config: EvaluationConfig):
    """A worker task without simulation (module level, so that it pickles for spawn)."""
    result = synthetic_result(episode.object, episode.planner.strategy, episode.seed, actions=episode.actions)
    return analyse_episode(result, config, fake_reconstructors(result.truth_points_W))


def failing_episode_task(episode: ExploreConfig, config: EvaluationConfig):
    if episode.object == "cup_1":
        raise ValueError("no cup today")
    return fake_episode_task(episode, config)


# --- experiment inputs ------------------------------------------------------------------------

def test_reconstruction_cloud_is_cut_into_the_range_and_keeps_normals_aligned():
    rng = np.random.default_rng(0)
    points = rng.random((300, 3))
    normals = points * 2.0  # a function of the point, to check the pairing survives the cut
    sizes = set()
    for _ in range(40):
        cut, cut_normals, short = reconstruction_cloud(points, normals, rng)
        assert 100 <= len(cut) <= 120 and not short
        np.testing.assert_array_equal(cut_normals, cut * 2.0)
        sizes.add(len(cut))
    assert len(sizes) > 5
    small, _, short = reconstruction_cloud(points[:80], normals[:80], rng)
    assert len(small) == 80 and short


def test_exploration_rows_count_executed_actions_only():
    result = synthetic_result(actions=6)
    rows = exploration_rows(result)
    # 8 proposals, 2 rejected: metrics from the 4th executed action to the 6th.
    assert [r["actions"] for r in rows] == [4, 5, 6]
    np.testing.assert_allclose([r["chamfer_m"] for r in rows], [0.005, 0.004, 0.02 / 6])
    assert rows[0]["emd_m"] == pytest.approx(0.01)
    assert all(r["strategy"] == "nbt" and r["object"] == "can" for r in rows)


def test_perturbed_pose_stays_within_its_bounds_about_the_centroid():
    rng = np.random.default_rng(1)
    R = Rotation.from_euler("z", 1.0).as_matrix()
    t = np.array([0.1, 0.2, 0.0])
    centre_O = np.array([0.0, 0.0, 0.1])
    angles = []
    for _ in range(200):
        R0, t0 = perturbed_pose(R, t, centre_O, rng, max_angle_rad=np.deg2rad(30.0), max_offset_m=0.02)
        angles.append(rotation_angle_deg(R, R0))
        assert np.linalg.norm((R0 @ centre_O + t0) - (R @ centre_O + t)) <= 0.02 + 1e-12
        np.testing.assert_allclose(R0.T @ R0, np.eye(3), atol=1e-12)
    assert max(angles) <= 30.0 + 1e-9 and max(angles) > 25.0
    R0, t0 = perturbed_pose(R, t, centre_O, rng, max_angle_rad=0.0, max_offset_m=0.0)
    np.testing.assert_allclose(R0, R, atol=1e-12)
    np.testing.assert_allclose(t0, t, atol=1e-12)


def test_placement_error_equals_adi_for_the_true_model():
    model_O, _ = _surface("can")
    R_true = Rotation.from_euler("z", 0.3).as_matrix()
    t_true = np.array([0.1, 0.0, 0.0])
    R_est = Rotation.from_euler("xz", [0.1, 0.35]).as_matrix()
    t_est = np.array([0.105, 0.003, -0.002])
    placed = model_O @ R_est.T + t_est
    assert placement_error(model_O @ R_true.T + t_true, placed) == pytest.approx(
        adi(model_O, R_true, t_true, R_est, t_est), rel=1e-12)


# --- rows -------------------------------------------------------------------------------------

def test_pose_rows_share_scenes_and_starts_and_recover_the_pose():
    result = synthetic_result(n_points=70)
    rows = pose_rows(result, np.random.default_rng(0), point_counts=(20, 60, 100), trials=2,
                     methods=("tiqf", "icp"), max_angle_rad=np.deg2rad(20.0), max_offset_m=0.01)
    # 100 points exceed the 70-point cloud: skipped. 2 counts x 2 trials x 2 levels x 2 methods.
    assert len(rows) == 16 and {r["num_points"] for r in rows} == {20, 60}
    for n in (20, 60):
        for trial in range(2):
            starts = {r["initial_rotation_error_deg"] for r in rows if r["num_points"] == n and r["trial"] == trial}
            assert len(starts) == 1  # one start for every method and level
    assert all(not r["error"] and math.isfinite(r["adi_m"]) for r in rows)
    instance = [r for r in rows if r["level"] == "instance" and r["method"] == "tiqf" and r["num_points"] == 60]
    assert np.median([r["adi_m"] for r in instance]) < 0.005
    category = [r for r in rows if r["level"] == "category"]
    floor = placement_error(result.truth_points_W, result.reconstruction_W)
    assert all(r["error_at_true_pose_m"] == pytest.approx(floor) for r in category)
    assert all(r["adi_m"] >= 0.9 * floor for r in category)
    assert all(r["scale_x"] is not None for r in category)


def test_pose_rows_without_a_reconstruction_give_instance_rows_only():
    result = synthetic_result(n_points=40)
    result.reconstruction_W = None
    rows = pose_rows(result, np.random.default_rng(0), point_counts=(20,), trials=1, methods=("icp",))
    assert [r["level"] for r in rows] == ["instance"]


def test_reconstruction_rows_record_failures_instead_of_numbers():
    result = synthetic_result()

    def broken(points, normals, category):
        raise PointCloudError("degenerate cloud")

    methods = {**fake_reconstructors(result.truth_points_W), "gpis": broken}
    rows = reconstruction_rows(result, methods, np.random.default_rng(0))
    by_method = {r["method"]: r for r in rows}
    assert 100 <= by_method["actor"]["num_points"] <= 120 and not by_method["actor"]["short"]
    assert by_method["actor"]["chamfer_m"] < 0.004
    assert by_method["gpis"]["chamfer_m"] is None and "degenerate" in by_method["gpis"]["error"]
    table = reconstruction_table(rows, ["can"])
    assert table[0]["clouds"] == 0 and table[0]["gpis_failures"] == 1
    assert table[0]["chamfer_improvement"] is None  # no paired cloud, no number


# --- tables -----------------------------------------------------------------------------------

@pytest.mark.slow
def test_reconstruction_table_compares_paired_clouds():
    results = [synthetic_result(name, seed=s) for name in ("can", "cup_1") for s in range(2)]
    rec = [row for result in results for row in reconstruction_rows(
        result, fake_reconstructors(result.truth_points_W), np.random.default_rng(result.config.seed))]
    table = reconstruction_table(rec, ["can", "cup_1"])
    assert [row["object"] for row in table] == ["can", "cup_1", "mean"]
    for row in table[:2]:
        assert row["clouds"] == 2 and row["short_clouds"] == 0
        assert row["gpis_chamfer_m"] > row["actor_chamfer_m"] > 0
        expected = 1 - row["actor_chamfer_m"] / row["gpis_chamfer_m"]
        assert row["chamfer_improvement"] == pytest.approx(expected)
    assert table[2]["chamfer_improvement"] == pytest.approx(
        np.mean([table[0]["chamfer_improvement"], table[1]["chamfer_improvement"]]))


def test_exploration_table_averages_objects_per_seed_before_the_spread():
    results = [synthetic_result(name, strategy, seed) for name in ("can", "cup_1")
               for strategy in ("nbt", "random") for seed in range(3)]
    explo = [row for result in results for row in exploration_rows(result)]
    table = exploration_table(explo, ["can", "cup_1"], ["nbt", "random"])
    mean6 = next(r for r in table if r["object"] == "mean" and r["strategy"] == "nbt" and r["actions"] == 6)
    per_seed = [0.02 / 6 * (1 + 0.1 * s) for s in range(3)]  # both objects share the synthetic curve
    assert mean6["n"] == 3
    assert mean6["chamfer_mean_m"] == pytest.approx(np.mean(per_seed))
    assert mean6["chamfer_std_m"] == pytest.approx(np.std(per_seed))
    assert mean6["chamfer_q25_m"] <= mean6["chamfer_median_m"] <= mean6["chamfer_q75_m"]
    assert {r["actions"] for r in table} == {4, 5, 6}


def test_nbt_is_compared_with_each_baseline_on_the_objects_both_reconstruct():
    """A baseline that never reconstructs an object (uniform on the wine glass) is compared
    with NBT on the other objects; NBT's curve is averaged over the same objects."""
    from actor_drake.pipeline.evaluation_tables import nbt_against_baselines

    def rows(strategy, name, curve):
        return [{"object": name, "strategy": strategy, "actions": n, "chamfer_mean_m": v} for n, v in curve]

    table = (rows("nbt", "can", ((4, 0.020), (5, 0.010), (6, 0.008))) + rows("nbt", "wineglass", ((5, 0.030), (6, 0.012)))
             + rows("random", "can", ((6, 0.012),)) + rows("random", "wineglass", ((6, 0.014),))
             + rows("uniform", "can", ((6, 0.005),))
             + [{"object": "mean", "strategy": "nbt", "actions": 6, "chamfer_mean_m": 0.0}])
    versus = nbt_against_baselines(table, ("nbt", "uniform", "random"))
    assert versus["random"]["objects"] == ["can", "wineglass"]
    assert versus["random"]["nbt_m"] == pytest.approx(0.010) and versus["random"]["other_m"] == pytest.approx(0.013)
    assert versus["random"]["actions_to_reach"] == 6  # at 5 the mean over both objects is 0.020
    assert versus["uniform"]["objects"] == ["can"]
    assert versus["uniform"]["nbt_m"] == pytest.approx(0.008) and versus["uniform"]["actions_to_reach"] is None
    head = headline(reconstruction_table([], ["can"]), table, [], ("nbt", "uniform", "random"), ("tiqf",))
    assert head["exploration"]["nbt_lowest_at_final"] is False


def test_pose_table_reports_the_reduction_against_each_baseline():
    rows = []
    for trial in range(5):
        for method, adi_m in (("tiqf", 0.004 + 1e-4 * trial), ("icp", 0.008 + 1e-4 * trial)):
            rows.append({"level": "instance", "method": method, "num_points": 20, "adi_m": adi_m, "error": "",
                         "rotation_error_deg": 1.0, "translation_error_m": 0.001, "error_at_true_pose_m": 0.0,
                         "seconds": 0.01})
    rows.append({**rows[-1], "adi_m": None, "error": "EstimationError: collinear"})
    table = pose_table(rows, ("tiqf", "icp"))
    by_method = {r["method"]: r for r in table}
    assert by_method["icp"]["failures"] == 1 and by_method["icp"]["n"] == 5
    assert by_method["tiqf"]["adi_median_m"] == pytest.approx(0.0042)
    assert by_method["icp"]["tiqf_reduction"] == pytest.approx(1 - 0.0042 / 0.0082)
    assert by_method["tiqf"]["tiqf_reduction"] is None
    head = headline(reconstruction_table([], ["can"]), [], table, ("nbt",), ("tiqf", "icp"))
    assert head["pose"]["instance"]["num_points"] == 20 and head["pose"]["instance"]["tiqf_under_bound"]
    assert head["pose"]["category"]["num_points"] is None


# --- orchestration and files ------------------------------------------------------------------

def _small_config(**overrides):
    values = dict(objects=("can", "cup_1"), seeds=2, strategies=("nbt", "uniform"), actions=6,
                  pose_point_counts=(20, 40), pose_trials=1, pose_methods=("tiqf", "icp"), workers=1)
    values.update(overrides)
    return evaluation_config(**values)


@pytest.mark.slow
def test_run_evaluation_and_report_write_every_file(tmp_path):
    lines = []
    evaluation = run_evaluation(_small_config(), progress=lines.append, episode_task=fake_episode_task)
    assert len(evaluation.outcomes) == 8 and not evaluation.failures
    assert len(lines) == 9 and lines[-1].startswith("[8/8]")
    assert [o.episode["strategy"] for o in evaluation.outcomes[:4]] == ["nbt", "uniform"] * 2
    # only NBT clouds are analysed
    assert all(bool(o.reconstruction) == (o.episode["strategy"] == "nbt") for o in evaluation.outcomes)
    for outcome in evaluation.outcomes:  # as if each episode had simulated for 15 min, analyses at once
        outcome.episode["episode_wall_s"], outcome.episode["analysis_wall_s"] = 900.0, 0.0
    paths, summary = write_report(evaluation, tmp_path)
    expected = {"reconstruction.csv", "exploration.csv", "pose.csv", "final.csv", "final_by_object.csv", "episodes.csv",
                "reconstruction_raw.csv",
                "exploration_raw.csv", "pose_raw.csv", "reconstruction.png", "exploration.png", "pose.png",
                "gain_calibration.csv", "gains_raw.csv", "gain_calibration.png", "summary.md", "summary.json"}
    assert {p.name for p in paths.values()} == expected
    assert all((tmp_path / name).stat().st_size > 0 for name in expected)
    for name in ("reconstruction.png", "exploration.png", "pose.png", "gain_calibration.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with open(tmp_path / "pose_raw.csv") as handle:
        pose = list(csv.DictReader(handle))
    assert len(pose) == 2 * 2 * 2 * 2 * 2  # episodes x counts x levels x methods x 1 trial
    loaded = json.loads((tmp_path / "summary.json").read_text())
    improvement = loaded["headline"]["reconstruction"]["improvement"]
    assert all(0.0 < improvement[m] < 1.0 for m in ("chamfer", "hausdorff", "emd"))
    assert loaded["headline"]["exploration"]["final_actions"] == 6
    assert loaded["settings"]["episodes"] == 8
    text = (tmp_path / "summary.md").read_text()
    assert "paper 45.0 %" in text and "## 3. Pose" in text
    assert "sums to 2.00 worker-hours" in text  # 8 episodes x 15 min, reused ones included
    assert "| can | " in text and "| cup_1 | " in text and "(2/2, " in text  # the per-object table, 2 seeds each
    assert "| 900.0 (" in text  # the median episode wall time


@pytest.mark.slow
def test_run_evaluation_in_spawned_workers_matches_one_process():
    config = _small_config(seeds=1, strategies=("nbt",), pose_point_counts=(20,))
    serial = run_evaluation(config, progress=None, episode_task=fake_episode_task)
    parallel = run_evaluation(EvaluationConfig(**{**config.__dict__, "workers": 2}), progress=None,
                              episode_task=fake_episode_task)
    assert parallel.workers == 2
    for a, b in zip(serial.outcomes, parallel.outcomes):
        assert a.episode["object"] == b.episode["object"]
        assert [r["chamfer_m"] for r in a.reconstruction] == [r["chamfer_m"] for r in b.reconstruction]
        assert [r["adi_m"] for r in a.pose] == pytest.approx([r["adi_m"] for r in b.pose])


@pytest.mark.slow
def test_a_failed_episode_is_reported_not_fatal(monkeypatch):
    import actor_drake.pipeline.explore as explore
    from actor_drake.pipeline.evaluate import format_outcome

    def stuck(config, out_dir=None, progress=None):
        if config.object == "cup_1":
            raise RuntimeError("the executor is stuck\nsecond line")
        return synthetic_result(config.object, config.planner.strategy, config.seed, actions=config.actions)

    monkeypatch.setattr(explore, "run_explore", stuck)
    monkeypatch.setattr("actor_drake.pipeline.evaluate.default_reconstructors",
                        lambda weights, **options: fake_reconstructors(synthetic_result("can", "nbt", 0).truth_points_W))
    config = _small_config(seeds=1, strategies=("nbt", "random"), workers=1)
    lines = []
    evaluation = run_evaluation(config, progress=lines.append)  # the real episode task, one process
    failed = [o for o in evaluation.outcomes if o.failed]
    assert [o.episode["object"] for o in failed] == ["cup_1", "cup_1"]
    assert all(o.episode["error"] == "RuntimeError: the executor is stuck" for o in failed)
    assert all(not o.failed and o.reconstruction for o in evaluation.outcomes
               if o.episode["object"] != "cup_1" and o.episode["strategy"] == "nbt")
    assert sum("FAILED" in line for line in lines) == 2 and "FAILED" in format_outcome(failed[0])
    # Any episode task (not only the default one, which catches for itself) is guarded the same way.
    evaluation = run_evaluation(config, progress=None, episode_task=failing_episode_task)
    assert [o.episode["error"] for o in evaluation.outcomes if o.failed] == ["ValueError: no cup today"] * 2
    assert len(evaluation.outcomes) == 4 and len(evaluation.failures) == 2


@pytest.mark.parametrize("overrides, message", [
    ({"objects": ("can", "teapot")}, "teapot"),
    ({"actions": 3}, "at least 4"),
    ({"seeds": 0}, "seeds"),
    ({"workers": 0}, "workers"),
    ({"strategies": ("uniform",)}, "nbt"),
    ({"pose_methods": ("ndt",)}, "pose methods"),
    ({"yaw_hypotheses": 0}, "yaw_hypotheses"),
    ({"canonical_aspect": "yes"}, "canonical_aspect"),
])
def test_bad_settings_raise_config_errors(overrides, message):
    with pytest.raises(ConfigError, match=message):
        _small_config(**overrides)


def test_quick_mode_and_defaults():
    quick = EvaluationConfig.quick_mode()
    assert quick.quick and quick.objects == ("can", "bottle_1") and quick.seeds == 1 and quick.explore.actions == 10
    full = EvaluationConfig()
    assert len(full.objects) == 9 and full.seeds == 10 and full.explore.actions == 20
    assert len(full.episode_configs()) == 270 and all(not e.html for e in full.episode_configs())
    # Seed by seed, object by object, NBT first: a sweep stopped early compares whole sets.
    first = [(e.seed, e.object, e.planner.strategy) for e in full.episode_configs()[:4]]
    assert [f[:2] for f in first[:3]] == [(0, full.objects[0])] * 3 and first[0][2] == "nbt"
    assert {f[2] for f in first[:3]} == set(full.strategies) and first[3][:2] == (0, full.objects[1])
    assert EvaluationConfig.quick_mode(workers=8).num_workers() <= 6


def test_cli_rejects_an_unknown_object_in_one_line(tmp_path, capsys):
    assert cli_main(["evaluate", "--out", str(tmp_path), "--objects", "can,teapot"]) == 2
    err = capsys.readouterr().err.strip()
    assert "teapot" in err and len(err.splitlines()) == 1


@pytest.mark.slow
def test_default_reconstructors_run_the_network_gpis_and_the_baselines(tmp_path):
    import torch

    from actor_drake.pipeline.evaluate import default_reconstructors
    from actor_drake.reconstruction.network import ActorNet, NetworkConfig
    from actor_drake.reconstruction.train import save_weights

    torch.manual_seed(0)
    net = ActorNet(NetworkConfig.tiny())
    with torch.no_grad():
        net(torch.rand(8, 50, 3))
    weights = tmp_path / "tiny.pt"
    save_weights(net.eval(), weights, categories=("bottle", "can", "cup", "wineglass", "spray", "detergent"))
    result = synthetic_result(n_points=110)
    rows = reconstruction_rows(result, default_reconstructors(str(weights)), np.random.default_rng(0))
    assert [r["method"] for r in rows] == ["actor", "gpis", "hull", "input"]
    assert all(not r["error"] and math.isfinite(r["chamfer_m"]) and r["emd_m"] > 0 for r in rows)
    # GPIS and the hull through a dense tactile cloud of the true surface lie close to it.
    by_method = {r["method"]: r for r in rows}
    assert by_method["gpis"]["chamfer_m"] < 0.02 and by_method["hull"]["chamfer_m"] < 0.02
    table = reconstruction_table(rows, [result.config.object])
    assert table[0]["clouds"] == 1 and table[0]["hull_chamfer_m"] == pytest.approx(by_method["hull"]["chamfer_m"])
    assert table[0]["chamfer_improvement_vs_hull"] == pytest.approx(
        1 - by_method["actor"]["chamfer_m"] / by_method["hull"]["chamfer_m"])


def test_the_networks_test_time_options_reach_the_episodes_experiment_1_and_the_summary(monkeypatch):
    from actor_drake.pipeline.evaluate import default_reconstructors
    from actor_drake.pipeline.evaluation_report import _test_time_options

    config = _small_config(canonical_aspect=True, yaw_hypotheses=4)
    assert all(e.reconstruction.canonical_aspect and e.reconstruction.yaw_hypotheses == 4
               for e in config.episode_configs())
    # Not given: reconstruct's default (None), which is on since version 0.4.0.
    assert all(e.reconstruction.canonical_aspect is None and e.reconstruction.yaw_hypotheses == 1
               for e in _small_config().episode_configs())
    seen = {}
    monkeypatch.setattr("actor_drake.reconstruction.inference.reconstruct",
                        lambda points, category, **options: seen.update(options) or points)
    default_reconstructors(canonical_aspect=True, yaw_hypotheses=4)["actor"](np.zeros((5, 3)), None, "can")
    assert seen["canonical_aspect"] is True and seen["yaw_hypotheses"] == 4 and seen["floor_z_m"] == 0.0
    assert _test_time_options(config) == " (4 yaw hypotheses)"  # the aspect is canonical by default
    assert _test_time_options(_small_config(canonical_aspect=False)) == " (no canonical aspect)"
    assert _test_time_options(_small_config()) == ""


def test_final_table_counts_episodes_without_a_reconstruction_and_reads_csv_rows():
    from actor_drake.pipeline.evaluation_tables import final_table

    rows = [{"strategy": "nbt", "final_chamfer_m": 0.010, "num_points": 40, "error": "",
             "max_object_displacement_m": 0.0004},
            {"strategy": "nbt", "final_chamfer_m": None, "num_points": 18, "error": "",
             "max_object_displacement_m": "0.0021"},
            {"strategy": "random", "final_chamfer_m": "0.020", "num_points": "30", "error": ""},
            {"strategy": "random", "final_chamfer_m": "0.040", "num_points": "50", "error": ""},
            {"strategy": "random", "final_chamfer_m": "", "num_points": "", "error": "ActorError: stuck"}]
    nbt, random_ = final_table(rows, ("nbt", "random"))
    assert (nbt["episodes"], nbt["reconstructed"], nbt["final_chamfer_mean_m"], nbt["num_points_mean"]) == (2, 1, 0.010, 29.0)
    assert nbt["max_object_displacement_m"] == pytest.approx(0.0021)
    assert (random_["episodes"], random_["reconstructed"]) == (2, 2)
    assert random_["final_chamfer_mean_m"] == pytest.approx(0.030) and random_["final_chamfer_median_m"] == pytest.approx(0.030)
    assert (nbt["moved_episodes"], random_["moved_episodes"]) == (1, 0)


# --- F-scores beside Chamfer --------------------------------------------------------------------

@pytest.mark.slow
def test_reconstruction_rows_and_table_carry_the_fscores():
    from actor_drake.metrics import fscore

    results = [synthetic_result(name, seed=s) for name in ("can", "cup_1") for s in range(2)]
    rec = [row for result in results for row in reconstruction_rows(
        result, fake_reconstructors(result.truth_points_W), np.random.default_rng(result.config.seed))]
    actor_can = [r for r in rec if r["method"] == "actor" and r["object"] == "can"]
    # The fake ACTOR is the truth with 1 mm noise: every point within 5 mm both ways.
    assert [r["fscore_5mm"] for r in actor_can] == [1.0, 1.0]
    gpis = next(r for r in rec if r["method"] == "gpis")
    truth = results[0].truth_points_W
    centre = truth.mean(axis=0)
    assert gpis["fscore_10mm"] == pytest.approx(fscore(centre + 1.2 * (truth - centre), truth, 0.010))
    table = reconstruction_table(rec, ["can", "cup_1"])
    can, cup, mean = table
    assert can["actor_fscore_5mm"] == 1.0 and can["actor_fscore_5mm_std"] == 0.0
    assert can["gpis_fscore_10mm"] == pytest.approx(np.mean([r["fscore_10mm"] for r in rec
                                                             if r["method"] == "gpis" and r["object"] == "can"]))
    assert mean["gpis_fscore_10mm"] == pytest.approx(np.mean([can["gpis_fscore_10mm"], cup["gpis_fscore_10mm"]]))
    assert "fscore_5mm_improvement" not in mean  # a ratio of shares is not a distance's reduction
    head = headline(table, [], [], ("nbt",), ("tiqf",))
    assert head["reconstruction"]["fscore_mean"]["gpis"]["fscore_10mm"] == mean["gpis_fscore_10mm"]


def _explo_row(name, strategy, seed, actions, chamfer_m, f5=None, f10=None):
    row = {"object": name, "strategy": strategy, "seed": seed, "actions": actions, "chamfer_m": chamfer_m,
           "num_points": 40}
    if f5 is not None:
        row.update(fscore_5mm=f5, fscore_10mm=f10)
    return row


def test_exploration_table_averages_the_fscores_like_chamfer():
    rows = [_explo_row("can", "nbt", 0, 6, 0.004, 0.5, 0.9), _explo_row("can", "nbt", 1, 6, 0.006, 0.3, 0.7),
            _explo_row("cup_1", "nbt", 0, 6, 0.008, 0.1, 0.5),
            _explo_row("cup_1", "nbt", 1, 6, 0.010)]  # stored before the F-scores: Chamfer only
    table = exploration_table(rows, ["can", "cup_1"], ["nbt"])
    can, cup, mean = table
    assert can["fscore_5mm_mean"] == pytest.approx(0.4) and can["fscore_5mm_std"] == pytest.approx(0.1)
    assert (cup["n"], cup["fscore_10mm_mean"]) == (2, pytest.approx(0.5))
    # Per seed over objects first, on the seeds every object has: only seed 0 for the F-scores.
    assert mean["n"] == 2 and mean["fscore_5mm_mean"] == pytest.approx(0.3) and mean["fscore_5mm_std"] == 0.0
    old = exploration_table([_explo_row("can", "nbt", 0, 6, 0.004)], ["can"], ["nbt"])
    assert old[0]["chamfer_mean_m"] == 0.004 and old[0]["fscore_5mm_mean"] is None


def test_final_tables_average_the_final_fscores_and_read_old_and_csv_rows():
    from actor_drake.pipeline.evaluation_tables import final_by_object_table, final_table

    rows = [{"object": "can", "strategy": "nbt", "final_chamfer_m": 0.010, "num_points": 40, "error": "",
             "final_fscore_5mm": 0.6, "final_fscore_10mm": 0.9},
            {"object": "can", "strategy": "nbt", "final_chamfer_m": "0.020", "num_points": "30", "error": "",
             "final_fscore_5mm": "0.2", "final_fscore_10mm": "0.5"},
            {"object": "cup_1", "strategy": "nbt", "final_chamfer_m": 0.030, "num_points": 50, "error": ""}]
    (nbt,) = final_table(rows, ("nbt",))
    assert nbt["final_fscore_5mm_mean"] == pytest.approx(0.4) and nbt["final_fscore_10mm_mean"] == pytest.approx(0.7)
    can, cup = final_by_object_table(rows, ("can", "cup_1"), ("nbt",))
    assert can["final_fscore_5mm_mean"] == pytest.approx(0.4) and cup["final_fscore_5mm_mean"] is None


def test_a_reanalysis_from_the_trace_measures_the_fscores_after_each_action(monkeypatch):
    from actor_drake.metrics import fscore
    from actor_drake.pipeline.episode_trace import replayed_result, trace_of

    # The reconstruction is the cloud itself: no network, and the numbers can be checked.
    monkeypatch.setattr("actor_drake.reconstruction.system.reconstruct_cloud", lambda points, system: points)
    result = synthetic_result()
    replayed = replayed_result(trace_of(result), result.config)
    outcome = analyse_episode(replayed, _small_config(), fake_reconstructors(result.truth_points_W))
    last = outcome.exploration[-1]
    cloud = result.tactile_points_W[:replayed.records[-1].num_points]
    assert last["fscore_10mm"] == pytest.approx(fscore(cloud, result.truth_points_W, 0.010)) and last["fscore_10mm"] > 0
    assert all(row["fscore_5mm"] is not None for row in outcome.exploration)
    assert outcome.episode["final_fscore_10mm"] == last["fscore_10mm"]
    assert all(row["fscore_5mm"] is not None for row in outcome.reconstruction)


@pytest.mark.slow
def test_the_summary_shows_the_fscores_and_a_dash_for_rows_stored_before_them(tmp_path):
    from actor_drake.pipeline.evaluation_report import short_table

    evaluation = run_evaluation(_small_config(seeds=1), progress=None, episode_task=fake_episode_task)
    _, summary = write_report(evaluation, tmp_path / "new")
    text = (tmp_path / "new" / "summary.md").read_text()
    assert "| object | ACTOR F@5mm / F@10mm | GPIS F@5mm / F@10mm |" in text
    assert "| mean | 100.0 / 100.0 | " in text  # the fake ACTOR: the truth with 1 mm noise
    assert "ACTOR vs GPIS F@5mm       100.0 % vs" in short_table(summary["headline"], 60.0)
    # The synthetic episodes' records, like those measured before the F-scores, have none.
    assert "| can | - / - | - / - |" in text
    # Rows stored by an earlier version lack every F-score key: the tables show dashes.
    for outcome in evaluation.outcomes:
        for row in outcome.reconstruction + outcome.exploration:
            for name in ("fscore_5mm", "fscore_10mm"):
                row.pop(name)
        for name in ("final_fscore_5mm", "final_fscore_10mm"):
            outcome.episode.pop(name)
    _, old = write_report(evaluation, tmp_path / "old")
    old_text = (tmp_path / "old" / "summary.md").read_text()
    assert "| mean | - / - | - / - | - / - | - / - |" in old_text
    assert "| can | 1 (0) | " in old_text  # the Chamfer table as before
    assert "F@10mm - / - %" in short_table(old["headline"], 60.0)

def test_exploration_plot_keeps_each_strategys_colour_where_another_has_no_data(tmp_path, monkeypatch):
    import actor_drake.pipeline.evaluation_report as report

    figures = []
    make_figure = report._figure
    monkeypatch.setattr(report, "_figure", lambda *a: figures.append(make_figure(*a)) or figures[-1])
    row = dict(chamfer_mean_m=0.01, chamfer_std_m=0.001, n=2)
    table = [{**row, "object": "can", "strategy": s, "actions": k} for s in ("nbt", "uniform", "random") for k in (4, 5)]
    table += [{**row, "object": "cup_1", "strategy": s, "actions": k} for s in ("nbt", "random") for k in (4, 5)]
    report.plot_exploration(table, ("can", "cup_1"), ("nbt", "uniform", "random"), tmp_path / "e.png")
    figure, axes = figures[0]
    colours = [{line.get_label(): line.get_color() for line in axes[0][i].get_lines()} for i in (0, 1)]
    assert set(colours[1]) == {"NBT", "random"}
    assert colours[1]["random"] == colours[0]["random"] != colours[0]["uniform"]
    assert [t.get_text() for t in axes[0][0].get_legend().get_texts()] == ["NBT", "uniform", "random"]


def test_final_table_per_object_keeps_objects_apart_and_takes_median_times():
    from actor_drake.pipeline.evaluation_tables import final_by_object_table

    rows = [{"object": "can", "strategy": "nbt", "final_chamfer_m": "0.010", "num_points": "100", "error": "",
             "episode_wall_s": "50", "sim_time_s": "60", "analysis_wall_s": "10"},
            {"object": "can", "strategy": "nbt", "final_chamfer_m": "0.020", "num_points": "80", "error": "",
             "episode_wall_s": "70", "sim_time_s": "62", "analysis_wall_s": "14"},
            {"object": "cup_1", "strategy": "nbt", "final_chamfer_m": "", "num_points": "12", "error": "",
             "episode_wall_s": "30", "sim_time_s": "40", "analysis_wall_s": "1"}]
    can, cup, can_random = (final_by_object_table(rows, ("can", "cup_1"), ("nbt", "random"))[i] for i in (0, 2, 1))
    assert (can["object"], can["episodes"], can["reconstructed"]) == ("can", 2, 2)
    assert can["final_chamfer_mean_m"] == pytest.approx(0.015) and can["num_points_mean"] == 90.0
    assert (can["episode_wall_median_s"], can["sim_time_median_s"], can["analysis_wall_median_s"]) == (60.0, 61.0, 12.0)
    assert (cup["object"], cup["episodes"], cup["reconstructed"], cup["final_chamfer_mean_m"]) == ("cup_1", 1, 0, None)
    assert (can_random["strategy"], can_random["episodes"], can_random["final_chamfer_mean_m"]) == ("random", 0, None)


# --- resuming, failures and backends -----------------------------------------------------------

_CALLS = []


def counting_task(episode: ExploreConfig, config: EvaluationConfig):
    """The fake task, recording which episodes ran (in this process: one worker)."""
    _CALLS.append((episode.planner.strategy, episode.object, episode.seed))
    return fake_episode_task(episode, config)


def flaky_task(episode: ExploreConfig, config: EvaluationConfig):
    """The fake task, raising for the uniform episodes (a crash outside run_episode's guard)."""
    if episode.planner.strategy == "uniform":
        raise RuntimeError(f"{episode.object} broke\nsecond line")
    return fake_episode_task(episode, config)


def _numbers(outcome):
    """An episode's results without its timings."""
    episode = {k: v for k, v in outcome.episode.items() if not k.endswith("wall_s")}
    pose = [{k: v for k, v in row.items() if k != "seconds"} for row in outcome.pose]
    reconstruction = [{k: v for k, v in row.items() if k != "seconds"} for row in outcome.reconstruction]
    return episode, outcome.exploration, reconstruction, pose


@pytest.mark.slow
def test_finished_episodes_are_kept_and_a_rerun_reuses_them(tmp_path):
    config = _small_config(seeds=1)
    _CALLS.clear()
    first = run_evaluation(config, progress=None, episode_task=counting_task, out_dir=tmp_path)
    assert len(_CALLS) == 4 and len(list((tmp_path / "episodes").glob("*.json"))) == 4
    # Gone half way (one file lost): only that episode runs again; the others come back the same.
    (tmp_path / "episodes" / "uniform-cup_1-seed0.json").unlink()
    _CALLS.clear()
    lines = []
    second = run_evaluation(config, progress=lines.append, episode_task=counting_task, out_dir=tmp_path)
    assert _CALLS == [("uniform", "cup_1", 0)] and "3 reused" in lines[0]
    assert [_numbers(a) for a in first.outcomes] == [_numbers(b) for b in second.outcomes]
    # Keys stored before a setting existed (here the network's test-time options, removed
    # from the files) count it at its default: the episodes are reused, not run again.
    for path in (tmp_path / "episodes").glob("*.json"):
        data = json.loads(path.read_text())
        del data["key"]["episode"]["reconstruction"]["canonical_aspect"]
        del data["key"]["episode"]["reconstruction"]["yaw_hypotheses"]
        path.write_text(json.dumps(data))
    _CALLS.clear()
    run_evaluation(config, progress=None, episode_task=counting_task, out_dir=tmp_path)
    assert _CALLS == []
    # ... but a stored setting away from its default is compared: the option on reruns them.
    _CALLS.clear()
    run_evaluation(_small_config(seeds=1, canonical_aspect=False), progress=None, episode_task=counting_task,
                   out_dir=tmp_path)
    assert len(_CALLS) == 4
    _CALLS.clear()
    run_evaluation(config, progress=None, episode_task=counting_task, out_dir=tmp_path)
    assert len(_CALLS) == 4  # the files now hold the option's episodes
    # The canonicalisation named (as the default is) is the default's episodes, and a
    # stored key that names it is read the same: reused both ways round.
    _CALLS.clear()
    explicit = _small_config(seeds=1, canonical_aspect=CANONICAL_ASPECT)
    run_evaluation(explicit, progress=None, episode_task=counting_task, out_dir=tmp_path)
    assert _CALLS == []
    for path in (tmp_path / "episodes").glob("*.json"):
        data = json.loads(path.read_text())
        data["key"]["analysis"]["canonical_aspect"] = CANONICAL_ASPECT
        path.write_text(json.dumps(data))
    run_evaluation(config, progress=None, episode_task=counting_task, out_dir=tmp_path)
    assert _CALLS == []
    # Other settings (another analysis seed) make other numbers: nothing is reused.
    _CALLS.clear()
    run_evaluation(EvaluationConfig(**{**config.__dict__, "seed": 1}), progress=None, episode_task=counting_task,
                   out_dir=tmp_path)
    assert len(_CALLS) == 4


@pytest.mark.slow
def test_a_crashed_task_is_reported_with_its_error_and_the_rest_go_on(tmp_path):
    config = _small_config(seeds=1, workers=2)
    lines = []
    evaluation = run_evaluation(config, progress=lines.append, episode_task=flaky_task, out_dir=tmp_path)
    failed = {(f["strategy"], f["object"]): f["error"] for f in evaluation.failures}
    assert failed == {("uniform", "can"): "RuntimeError: can broke", ("uniform", "cup_1"): "RuntimeError: cup_1 broke"}
    assert all(not o.failed for o in evaluation.outcomes if o.episode["strategy"] == "nbt")
    assert sum("FAILED" in line for line in lines) == 2 and "2 failed" in lines[-1]
    # A re-run tries the failed episodes again, and only them.
    _CALLS.clear()
    run_evaluation(EvaluationConfig(**{**config.__dict__, "workers": 1}), progress=None,
                   episode_task=counting_task, out_dir=tmp_path)
    assert sorted(_CALLS) == [("uniform", "can", 0), ("uniform", "cup_1", 0)]


# --- the explore template and evaluation scenarios ----------------------------------------------

GOLDEN_KEY = Path(__file__).parent / "golden" / "evaluation_key_0.4.1.json"


def _stored_episode(tmp_path, key: dict):
    """An episode file holding ``key`` (its version made this one's) and a fake outcome."""
    from actor_drake import __version__
    from actor_drake.pipeline.evaluation_runs import EpisodeStore

    key = {**key, "version": __version__}
    path = EpisodeStore(tmp_path, EvaluationConfig()).path(explore_config(object="can", strategy="nbt", seed=0))
    # Any outcome: the key alone decides (a small analysis keeps this quick).
    outcome = fake_episode_task(explore_config(object="can", strategy="nbt", seed=0, actions=6),
                                _small_config(pose_point_counts=(20,)))
    path.write_text(json.dumps({"key": key, "outcome": outcome.to_dict()}, default=float))
    return path


def _can_nbt(config):
    """The episode can / nbt / seed 0 of ``config`` (its analysis key holds no object, seed or strategy)."""
    (episode,) = replace(config, objects=("can",), seeds=1, strategies=("nbt",)).episode_configs()
    return episode


def test_an_episode_stored_before_the_explore_template_is_the_same_episode_at_the_same_settings(tmp_path):
    """The key of a stored episode of the full protocol at its defaults (written by 0.4.1,
    whose evaluation named the explore settings itself) is recognised by the template's
    defaults; another setting, of the template or of the analysis, is another episode."""
    from actor_drake.pipeline.evaluation_runs import EpisodeStore

    from actor_drake.planning.gain_calibration import GainCalibrationConfig

    key = json.loads(GOLDEN_KEY.read_text())["key"]
    _stored_episode(tmp_path, key)
    default = EvaluationConfig()
    # 0.4.1's NBT had no gain correction, no top probe and no body-blocking prediction: its
    # episodes are the paper's planner's, not the default's.
    paper = EvaluationConfig(explore=replace(default.explore, planner=replace(
        default.explore.planner, top_probe=False, body_blocking=False,
        gain_calibration=GainCalibrationConfig(by_region=False, by_kind=False))))
    probing = EvaluationConfig(explore=replace(paper.explore, planner=replace(paper.explore.planner, top_probe=True)))
    blocking = EvaluationConfig(explore=replace(paper.explore, planner=replace(paper.explore.planner,
                                                                                 body_blocking=True)))
    assert EpisodeStore(tmp_path, probing).load(_can_nbt(probing)) is None
    assert EpisodeStore(tmp_path, blocking).load(_can_nbt(blocking)) is None
    assert EpisodeStore(tmp_path, default).load(_can_nbt(default)) is None
    assert EpisodeStore(tmp_path, paper).load(_can_nbt(paper)) is not None
    for other in (evaluation_config(paper, contact="dynamic"), evaluation_config(paper, actions=19),
                  evaluation_config(paper, seed=1), evaluation_config(paper, weights="other.pt"),
                  EvaluationConfig(explore=replace(paper.explore, planner=replace(paper.explore.planner, n_nbt=50)))):
        assert EpisodeStore(tmp_path, other).load(_can_nbt(other)) is None
    # A stored episode away from the defaults (here 10 actions) is that setting's, in the template.
    key["episode"]["actions"] = key["analysis"]["actions"] = 10
    _stored_episode(tmp_path, key)
    ten = evaluation_config(paper, actions=10)
    assert EpisodeStore(tmp_path, ten).load(_can_nbt(ten)) is not None
    assert EpisodeStore(tmp_path, paper).load(_can_nbt(paper)) is None


def test_each_episode_is_the_template_with_its_object_seed_and_strategy():
    template = evaluation_config(contact="dynamic", weights="w.pt").explore
    template = replace(template, planner=replace(template.planner, n_nbt=40))
    config = replace(_small_config(), explore=template)
    for episode in config.episode_configs():
        assert episode == replace(template, object=episode.object, category=episode.category, seed=episode.seed,
                                  planner=replace(template.planner, strategy=episode.planner.strategy))
    assert {(e.object, e.seed, e.planner.strategy) for e in config.episode_configs()} == {
        (o, s, p) for o in ("can", "cup_1") for s in (0, 1) for p in ("nbt", "uniform")}
    # The analysis's network (experiment 1) is the episodes'.
    assert config.template_settings()["weights"] == "w.pt" and config.summary_settings()["contact"] == "dynamic"


@pytest.mark.parametrize("text, message", [
    ("evaluation:\n  explore:\n    planner: {n_nbtx: 3}\n", "evaluation.explore.planner.n_nbtx: unknown setting"),
    ("evaluation:\n  explore:\n    planner: {n_nbt: 1}\n", "evaluation.explore.planner.n_nbt"),
    ("evaluation:\n  explore: {planner: {strategy: uniform}}\n", "evaluation.explore.planner.strategy: set by evaluation.strategies"),
    ("evaluation:\n  explore: {object: can}\n", "evaluation.explore.object: set by evaluation.objects"),
    ("evaluation:\n  explore: {html: true}\n", "evaluation.explore.html"),
    ("evaluation:\n  seeds: 0\n", "evaluation.seeds: must be a positive integer"),
    ("evaluation:\n  explore: {actions: 3}\n", "evaluation.explore.actions must be an integer of at least 4"),
    ("evaluation:\n  seedz: 2\n", "evaluation.seedz: unknown setting"),
    ("explore: {actions: 3}\n", "unknown section 'explore'"),
])
def test_a_bad_evaluation_scenario_is_a_one_line_error_naming_its_path(tmp_path, capsys, text, message):
    scenario = tmp_path / "bad.yaml"
    scenario.write_text(text)
    assert cli_main(["evaluate", "--scenario", str(scenario), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "out").exists()


def test_evaluate_scenario_sets_any_explore_setting_and_the_flags_override_it(tmp_path, monkeypatch):
    """``evaluate --scenario`` on top of --quick's protocol, the flags on top of it; the run
    writes the resolved scenario, which gives the same evaluation back."""
    import actor_drake.pipeline.evaluate as evaluate

    from actor_drake.pipeline.evaluate import load_evaluation_scenario

    ran = []

    def no_run(config, **kwargs):
        ran.append(config)
        raise ConfigError("stop here")

    monkeypatch.setattr(evaluate, "run_evaluation", no_run)
    scenario = tmp_path / "ablation.yaml"
    scenario.write_text("evaluation:\n  pose_trials: 3\n  explore:\n    actions: 12\n"
                        "    planner: {n_nbt: 40}\n    episode: {motion: {touch_force_n: 0.5}}\n"
                        "    reconstruction: {n_min: 30}\n    estimator: {method: icp}\n")
    out = tmp_path / "out"
    assert cli_main(["evaluate", "--quick", "--scenario", str(scenario), "--actions", "8", "--out", str(out)]) == 2
    (config,) = ran
    assert config.quick and config.objects == ("can", "bottle_1") and config.pose_trials == 3
    episode = config.episode_configs()[0]
    assert episode.actions == 8  # the flag over the scenario
    assert episode.planner.n_nbt == 40 and episode.episode.motion.touch_force_n == 0.5
    assert episode.reconstruction.n_min == 30 and episode.estimator.method == "icp"
    assert episode.contact == "quasi_static" and not episode.html  # the template's defaults kept
    written = out / "evaluation.yaml"
    assert load_evaluation_scenario(written) == config
    assert load_evaluation_scenario(written, EvaluationConfig.quick_mode()) == config
