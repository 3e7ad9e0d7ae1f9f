"""``actor-drake evaluate --quick`` for real: simulated episodes in worker processes, all
three experiments, every file (the CI protocol), and two of the same episodes as tasks on a
local Ray with 2 CPUs giving the same numbers; a re-run reuses the finished episodes."""

import contextlib
import csv
import io
import json
import sys

import pytest

from actor_drake.cli import main

pytestmark = pytest.mark.slow

#: Columns of episodes.csv that are results (not timings).
RESULT_COLUMNS = ("object", "strategy", "seed", "actions", "num_points", "final_chamfer_m", "final_hausdorff_m",
                  "final_emd_m", "sim_time_s", "error")


def _rows(path):
    with open(path, newline="") as stream:
        return list(csv.DictReader(stream))


def _run(argv):
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        code = main(argv)
    return code, printed.getvalue()


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("quick") / "evaluation"
    code, printed = _run(["evaluate", "--quick", "--out", str(out)])
    return code, printed, out


def test_quick_evaluation_runs_every_experiment_and_writes_every_file(quick):
    code, printed, out = quick
    assert code == 0
    assert "paper" in printed and "45.0 % lower" in printed

    episodes = _rows(out / "episodes.csv")
    assert {(r["object"], r["strategy"]) for r in episodes} == {
        (o, s) for o in ("can", "bottle_1") for s in ("nbt", "uniform", "random")}
    assert all(r["error"] == "" and int(r["actions"]) == 10 for r in episodes)
    assert all(int(r["num_points"]) > 0 for r in episodes)
    assert len(list((out / "episodes").glob("*.json"))) == 6

    reconstruction = _rows(out / "reconstruction_raw.csv")
    assert {r["method"] for r in reconstruction} == {"actor", "gpis", "hull", "input"}
    assert any(r["chamfer_m"] and 0 < float(r["chamfer_m"]) < 0.1 for r in reconstruction)
    exploration = _rows(out / "exploration_raw.csv")
    assert exploration and {r["strategy"] for r in exploration} <= {"nbt", "uniform", "random"}
    pose = _rows(out / "pose_raw.csv")
    assert {r["method"] for r in pose} == {"tiqf", "icp", "sparse-icp"}

    summary = json.loads((out / "summary.json").read_text())
    assert summary and (out / "summary.md").read_text().startswith("# ACTOR evaluation")
    for plot in ("reconstruction.png", "exploration.png", "pose.png"):
        assert (out / plot).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_ray_gives_the_same_numbers_and_a_rerun_reuses_its_episodes(quick, tmp_path):
    pytest.importorskip("ray")
    _, _, pool_out = quick
    out = tmp_path / "ray"
    # Two of the can's three episodes, one per Ray CPU (a third would add minutes to the suite).
    argv = ["evaluate", "--quick", "--objects", "can", "--strategies", "nbt,random", "--ray", "--workers", "2",
            "--out", str(out)]
    code, printed = _run(argv)
    assert code == 0 and "a local Ray with 2 CPU(s)" in printed
    on_ray = {(r["object"], r["strategy"]): r for r in _rows(out / "episodes.csv")}
    in_pool = {(r["object"], r["strategy"]): r for r in _rows(pool_out / "episodes.csv")
               if r["object"] == "can" and r["strategy"] != "uniform"}
    assert set(on_ray) == set(in_pool) and len(on_ray) == 2
    for key, row in on_ray.items():
        assert {c: row[c] for c in RESULT_COLUMNS} == {c: in_pool[key][c] for c in RESULT_COLUMNS}
    pose = lambda path: [{k: v for k, v in r.items() if k != "seconds"} for r in _rows(path) if r["object"] == "can"]
    assert pose(out / "pose_raw.csv") == pose(pool_out / "pose_raw.csv")

    code, printed = _run(argv)  # every episode is reused: nothing runs, not even Ray
    assert code == 0 and "2 reused" in printed and "a local Ray" in printed
    assert {(r["object"], r["strategy"]): r["num_points"] for r in _rows(out / "episodes.csv")} == {
        key: row["num_points"] for key, row in on_ray.items()}


def test_a_crashed_task_on_ray_is_reported_and_the_rest_go_on(tmp_path):
    ray = pytest.importorskip("ray")
    import test_evaluate
    from actor_drake.pipeline.evaluate import EvaluationConfig, run_evaluation

    # The fake tasks live in a test module the Ray workers cannot import: send them by value.
    ray.cloudpickle.register_pickle_by_value(sys.modules["test_evaluate"])
    config = EvaluationConfig(objects=("can", "cup_1"), seeds=1, strategies=("nbt", "uniform"), actions=6,
                              pose_point_counts=(20,), pose_trials=1, pose_methods=("tiqf",), workers=2)
    evaluation = run_evaluation(config, progress=None, episode_task=test_evaluate.flaky_task, backend="ray",
                                out_dir=tmp_path)
    failed = sorted((f["strategy"], f["object"], f["error"]) for f in evaluation.failures)
    assert failed == [("uniform", "can", "RuntimeError: can broke"), ("uniform", "cup_1", "RuntimeError: cup_1 broke")]
    assert sum(not o.failed for o in evaluation.outcomes) == 2
