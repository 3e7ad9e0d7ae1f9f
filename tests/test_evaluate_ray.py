"""``actor-drake evaluate --ray``: an episode as a task on a real local Ray gives the numbers
the process pool gives; a re-run reuses them without starting Ray's work again; a
crashed task is reported and the others go on. Short episodes keep this beside
test_evaluate_quick (which runs the whole CI protocol) within the suite's time."""

import sys

import pytest

from cli_run import csv_rows, run_cli

pytestmark = pytest.mark.slow
ray = pytest.importorskip("ray")

#: Columns of episodes.csv that are results (not timings).
RESULT_COLUMNS = ("object", "strategy", "seed", "actions", "num_points", "final_chamfer_m", "final_hausdorff_m",
                  "final_emd_m", "sim_time_s", "error")
#: One NBT episode of four actions on the can, one pose trial (several tasks: the crash test);
#: one worker (one episode: the pool runs it in this process, Ray on a one-CPU local Ray).
SHORT = ["evaluate", "--quick", "--objects", "can", "--strategies", "nbt", "--actions", "4", "--pose-trials", "1",
         "--workers", "1"]


def test_ray_gives_the_pools_numbers_and_a_rerun_reuses_its_episodes(tmp_path):
    code, printed = run_cli(SHORT + ["--out", str(tmp_path / "pool")])
    assert code == 0 and "Ray" not in printed
    code, printed = run_cli(SHORT + ["--ray", "--out", str(tmp_path / "ray")])
    assert code == 0 and "a local Ray with" in printed

    keyed = lambda name: {(r["object"], r["strategy"]): r for r in csv_rows(tmp_path / name / "episodes.csv")}
    on_ray, in_pool = keyed("ray"), keyed("pool")
    assert set(on_ray) == set(in_pool) == {("can", "nbt")}
    for key, row in on_ray.items():
        assert row["error"] == "" and int(row["actions"]) == 4 and int(row["num_points"]) > 0
        assert {c: row[c] for c in RESULT_COLUMNS} == {c: in_pool[key][c] for c in RESULT_COLUMNS}
    pose = lambda name: [{k: v for k, v in r.items() if k != "seconds"} for r in csv_rows(tmp_path / name / "pose_raw.csv")]
    assert pose("ray") == pose("pool")

    code, printed = run_cli(SHORT + ["--ray", "--out", str(tmp_path / "ray")])  # nothing runs, not even Ray
    assert code == 0 and "1 reused" in printed and "a local Ray" in printed
    assert {key: row["num_points"] for key, row in keyed("ray").items()} == {
        key: row["num_points"] for key, row in on_ray.items()}


def test_a_crashed_task_on_ray_is_reported_and_the_rest_go_on(tmp_path):
    import test_evaluate
    from actor_drake.pipeline.evaluate import evaluation_config, run_evaluation

    # The fake tasks live in a test module the Ray workers cannot import: send them by value.
    ray.cloudpickle.register_pickle_by_value(sys.modules["test_evaluate"])
    config = evaluation_config(objects=("can", "cup_1"), seeds=1, strategies=("nbt", "uniform"), actions=6,
                               pose_point_counts=(20,), pose_trials=1, pose_methods=("tiqf",), workers=2)
    evaluation = run_evaluation(config, progress=None, episode_task=test_evaluate.flaky_task, backend="ray",
                                out_dir=tmp_path)
    failed = sorted((f["strategy"], f["object"], f["error"]) for f in evaluation.failures)
    assert failed == [("uniform", "can", "RuntimeError: can broke"), ("uniform", "cup_1", "RuntimeError: cup_1 broke")]
    assert sum(not o.failed for o in evaluation.outcomes) == 2
