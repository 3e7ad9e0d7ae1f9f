"""``actor-drake evaluate --quick`` for real: simulated episodes, all three experiments, every
file (the CI protocol), run once for the suite on one worker (conftest's quick_evaluation;
several worker processes are test_evaluate's spawned-workers test). The same on Ray:
test_evaluate_ray."""

import json

import pytest

from cli_run import csv_rows, run_cli

pytestmark = pytest.mark.slow


@pytest.fixture
def quick(quick_evaluation):
    """The suite's one ``evaluate --quick`` run (conftest's quick_evaluation, on one worker)."""
    return quick_evaluation


def test_quick_evaluation_runs_every_experiment_and_writes_every_file(quick):
    code, printed, out = quick
    assert code == 0
    assert "paper" in printed and "45.0 % lower" in printed

    episodes = csv_rows(out / "episodes.csv")
    assert {(r["object"], r["strategy"]) for r in episodes} == {
        (o, s) for o in ("can", "bottle_1") for s in ("nbt", "uniform", "random")}
    assert all(r["error"] == "" and int(r["actions"]) == 10 for r in episodes)
    assert all(int(r["num_points"]) > 0 for r in episodes)
    assert len(list((out / "episodes").glob("*.json"))) == 6

    reconstruction = csv_rows(out / "reconstruction_raw.csv")
    assert {r["method"] for r in reconstruction} == {"actor", "gpis", "hull", "input"}
    assert any(r["chamfer_m"] and 0 < float(r["chamfer_m"]) < 0.1 for r in reconstruction)
    exploration = csv_rows(out / "exploration_raw.csv")
    assert exploration and {r["strategy"] for r in exploration} <= {"nbt", "uniform", "random"}
    pose = csv_rows(out / "pose_raw.csv")
    assert {r["method"] for r in pose} == {"tiqf", "icp", "sparse-icp"}

    # Every executed action's predicted and realised gain, and the per-object reach columns.
    gains = csv_rows(out / "gains_raw.csv")
    assert len(gains) == sum(int(r["actions"]) for r in episodes)
    assert all(r["predicted_gain_bits"] != "" and float(r["realised_new_surface_cells"]) >= 0 for r in gains)
    assert {r["kind"] for r in gains} <= {"touch", "pinch"}
    assert all(0.0 <= float(r["blocked_share"]) <= 1.0 and float(r["top_gap_m"]) >= 0.0 for r in episodes)

    summary = json.loads((out / "summary.json").read_text())
    assert summary and (out / "summary.md").read_text().startswith("# ACTOR evaluation")
    assert "Gain calibration" in (out / "summary.md").read_text()
    for plot in ("reconstruction.png", "exploration.png", "pose.png", "gain_calibration.png"):
        assert (out / plot).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_rerun_that_changes_only_the_analysis_recomputes_the_rows_from_the_stored_simulations(
        quick, tmp_path, monkeypatch):
    """Other weights (here a copy of the shipped file: the same network under another name)
    change the episodes' settings but not their simulations: the re-run analyses each stored
    trace again, simulates nothing, and gets the rows the simulating run got."""
    import shutil

    import actor_drake.pipeline.explore as explore
    from actor_drake.reconstruction.inference import SHIPPED_WEIGHTS

    _, _, first = quick
    out = tmp_path / "evaluation"
    shutil.copytree(first, out)
    assert len(list((out / "episodes").glob("*.trace.pickle"))) == 6
    weights = tmp_path / "same_network.pt"
    shutil.copy(SHIPPED_WEIGHTS, weights)
    monkeypatch.setattr(explore, "run_explore", lambda *args, **kwargs: pytest.fail("an episode was simulated again"))
    code, printed = run_cli(["evaluate", "--quick", "--out", str(out), "--weights", str(weights), "--workers", "1"])
    assert code == 0
    assert "6 analysed again from their simulations" in printed
    timings = {"seconds", "analysis_wall_s"}
    for table in ("episodes.csv", "exploration_raw.csv", "reconstruction_raw.csv", "pose_raw.csv"):
        before, after = csv_rows(first / table), csv_rows(out / table)
        assert len(before) == len(after) > 0, table
        for old, new in zip(before, after):
            assert {k: v for k, v in old.items() if k not in timings} == \
                   {k: v for k, v in new.items() if k not in timings}, table
