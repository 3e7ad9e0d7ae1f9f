"""The main job end to end (``actor-drake explore``), ACTOR scenario files and the
``diagram`` command."""

import json
import shutil

import numpy as np
import pytest

from actor_drake.cli import main
from actor_drake.errors import ConfigError


def _one_line_error(capsys, argv, needle):
    assert main(argv) == 2
    err = [line for line in capsys.readouterr().err.strip().splitlines() if "Meshcat listening" not in line]
    assert len(err) == 1 and needle in err[0], err


def test_explore_rejects_bad_input_with_one_line(capsys, tmp_path):
    out = str(tmp_path / "run")
    _one_line_error(capsys, ["explore", "--object", "no_such_object", "--out", out], "unknown object")
    _one_line_error(capsys, ["explore", "--object", "can", "--actions", "0", "--out", out], "--actions")
    _one_line_error(capsys, ["explore", "--out", out], "either --object")
    _one_line_error(capsys, ["explore", "--object", "can", "--category", "teapot", "--out", out],
                    "unknown category")
    _one_line_error(capsys, ["explore", "--object", "can", "--weights", str(tmp_path / "none.pt"),
                             "--out", out], "weights")
    _one_line_error(capsys, ["explore", "--object", str(tmp_path / "missing.obj"), "--out", out],
                    "not found")
    _one_line_error(capsys, ["explore", "--object", "can", "--strategy", "greedy", "--out", out],
                    "explore.planner.strategy: unknown strategy 'greedy'")
    _one_line_error(capsys, ["explore", "--object", "can", "--reconstruction", "gpis", "--yaw-hypotheses", "4",
                             "--out", out], "actor method only")
    _one_line_error(capsys, ["explore", "--object", "can", "--yaw-hypotheses", "0", "--out", out],
                    "--yaw-hypotheses")


def test_actor_scenario_reads_world_and_explore_settings(tmp_path):
    from actor_drake.pipeline.scenario import load_actor_scenario

    path = tmp_path / "s.yaml"
    path.write_text("world:\n  object: {name: cup_2, rpy_deg: [0, 0, 45]}\n"
                    "explore: {actions: 7, planner: {strategy: uniform}}\n")
    scenario = load_actor_scenario(path)
    assert scenario.world.object.rpy_deg == [0, 0, 45]
    assert (scenario.explore.object, scenario.explore.planner.strategy, scenario.explore.actions) == (
        "cup_2", "uniform", 7)

    path.write_text("object: {name: bottle, seed: 4}\n")  # a plain world scenario
    scenario = load_actor_scenario(path)
    assert scenario.explore.object == "bottle:4" and scenario.explore.planner.strategy == "nbt"

    for text, needle in (("worlds: {}\nexplore: {}\n", "worlds"), ("worlds: {}\n", "worlds"),
                         ("explore: {budget: 3}\n", "budget"), ("world: {object: {nam: can}}\n", "nam"),
                         ("- 1\n", "mapping"), ("explore: {planner: {grid_height_m: nan}}\n", "explore.planner.grid_height_m: must be"),
                         ("explore: {actions: true}\n", "explore.actions: expected an integer"), ("explore: {actions: 0}\n", "explore.actions"),
                         ("explore: {planner: {strategy: greedy}}\n", "explore.planner.strategy"),
                         ("world: {plant_config: {time_step: 0}}\nexplore: {}\n", "plant_config.time_step")):
        path.write_text(text)
        with pytest.raises(ConfigError, match=needle):
            load_actor_scenario(path)


def test_every_shipped_actor_scenario_loads():
    from pathlib import Path

    from actor_drake.pipeline.scenario import load_actor_scenario

    files = sorted((Path(__file__).parents[1] / "diagrams").glob("actor_*.yaml"))
    assert files
    for path in files:
        assert load_actor_scenario(path).explore.actions >= 1


@pytest.mark.skipif(shutil.which("dot") is None, reason="Graphviz is installed by scripts/setup.sh")
def test_diagram_command_draws_every_system(tmp_path, capsys):
    out = tmp_path / "actor.svg"
    assert main(["diagram", "--scenario", "diagrams/actor_bottle.yaml", "--out", str(out)]) == 0
    svg = out.read_text()
    assert svg.lstrip().startswith("<?xml") and "<svg" in svg
    for name in ("tactile_sensor", "action_executor", "nbt_planner", "reconstruction", "pose_estimator"):
        assert name in svg


@pytest.mark.slow
def test_explore_writes_every_output_and_sane_metrics(capsys, tmp_path):
    from actor_drake.pointcloud import read_ply

    out = tmp_path / "run"
    assert main(["explore", "--object", "can", "--strategy", "nbt", "--actions", "10",
                 "--seed", "1", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "CD" in printed and "ADI" in printed

    actions = json.loads((out / "actions.json").read_text())
    executed = [a for a in actions["actions"] if a["outcome"] != "rejected"]
    assert len(executed) == 10 and all(a["sim_duration_s"] > 0 for a in executed)
    # The paper's condition: the touches leave the object where it stood (under 1 mm).
    assert all(0.0 <= a["object_displacement_m"] < 1e-3 for a in actions["actions"])

    points, normals = read_ply(out / "tactile_points.ply", with_normals=True)
    assert len(points) > 20 and normals is not None
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-3)
    # The test can (radius 33 mm, 115 mm tall) stands at the origin: every contact is on it.
    radius = np.linalg.norm(points[:, :2], axis=1)
    assert radius.max() < 0.040 and points[:, 2].min() > 0.0 and points[:, 2].max() < 0.12

    reconstruction = read_ply(out / "reconstruction.ply")
    assert reconstruction.shape == (2048, 3) and np.isfinite(reconstruction).all()
    assert (out / "surface.ply").stat().st_size > 0

    pose = json.loads((out / "pose.json").read_text())
    for level in ("instance", "category"):
        estimate = pose[level]
        R = np.asarray(estimate["rotation"])
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-6)
        assert len(estimate["translation"]) == 3 and len(estimate["scale"]) == 3
        # The confidence, with the free space of the planner's grid (globally initialised).
        confidence = estimate["confidence"]
        assert 0.0 <= confidence["inlier_fraction"] <= 1.0 and confidence["residual_m"] > 0.0
        assert 0.0 <= confidence["free_space_fraction"] < 0.2 and estimate["hypotheses"] > 1
    assert pose["true"]["scale"] == [1.0, 1.0, 1.0]

    metrics = json.loads((out / "metrics.json").read_text())
    for key in ("chamfer", "hausdorff", "emd", "adi"):
        assert 0.0 < metrics[key] < 0.05, (key, metrics[key])
    assert metrics["hausdorff"] >= metrics["chamfer"] / 2
    assert metrics["num_actions"] == 10 and metrics["sim_time_s"] > 0 and metrics["wall_time_s"] > 0
    html = (out / "replay.html").read_text()
    assert "<html" in html[:2000].lower()
    recorded = _replay_payload(html)
    for path in (b"/drake/world/ur5", b"/drake/world/object", b"/drake/contact_forces", b"/drake/tactile_points",
                 b"/drake/taxels/left_outer", b"/drake/occupancy_grid", b"/drake/reconstruction", b"/drake/surface",
                 b"/drake/actions/action_010"):
        assert path in recorded, path


def _replay_payload(html: str) -> bytes:
    """The Meshcat messages a static replay embeds (base64 blobs), concatenated."""
    import base64
    import re

    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    return b"".join(base64.b64decode(blob) for blob in blobs)


@pytest.mark.slow
def test_a_repeated_random_action_is_executed_again_and_every_action_is_kept(capsys, tmp_path):
    """Seed 68 with replacement repeats the can's first patch: both actions run (the episode
    hung here when actions were recognised by value); actions.json grows after each action."""
    out = tmp_path / "can68"
    sizes = []

    def progress_then_stop(record):
        sizes.append(len(json.loads((out / "actions.json").read_text())["actions"]))

    from actor_drake.pipeline.config import explore_config
    from actor_drake.pipeline.explore import run_explore

    config = explore_config(object="can", strategy="random", random_with_replacement=True, seed=68,
                            actions=3, html=False)
    result = run_explore(config, out, progress=progress_then_stop)
    first, second = (record.result for record in result.records[:2])
    assert first.action.to_dict() | {"action_id": 0} == second.action.to_dict() | {"action_id": 0}
    assert (first.action.action_id, second.action.action_id) == (1, 2)
    assert len(result.records) == 3 and all(r.result.sim_duration_s > 0.3 for r in result.records)
    assert sizes == [1, 2, 3]
    saved = json.loads((out / "actions.json").read_text())["actions"]
    assert [a["action"]["action_id"] for a in saved] == [1, 2, 3]


@pytest.mark.slow
def test_an_interrupted_explore_keeps_the_actions_it_finished(capsys, tmp_path, monkeypatch):
    from actor_drake.pipeline import explore

    real = explore.write_progress

    def interrupt_after_second(out_dir, config, category, records, *arrays):
        real(out_dir, config, category, records, *arrays)
        if len(records) == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(explore, "write_progress", interrupt_after_second)
    out = tmp_path / "run"
    assert main(["explore", "--object", "can", "--strategy", "uniform", "--actions", "5", "--no-html",
                 "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert "interrupted; kept 2 finished actions" in err
    assert len(json.loads((out / "actions.json").read_text())["actions"]) == 2
    from actor_drake.pointcloud import read_ply

    assert len(read_ply(out / "tactile_points.ply")) == sum(
        a["num_contact_points"] for a in json.loads((out / "actions.json").read_text())["actions"])


@pytest.mark.slow
@pytest.mark.parametrize("signal_name", ["SIGINT", "SIGTERM"])
def test_a_signal_inside_the_executors_output_gives_the_clean_interrupt(capsys, tmp_path, monkeypatch, signal_name):
    """Issue 47: Ctrl-C landing inside a Drake call ended in a TypeError traceback about one
    time in ten: a KeyboardInterrupt raised while pybind11 converts SetFromVector's argument
    (in the executor's finger output) makes the conversion fail, and pybind11 reports no
    matching overload. Here the signal is sent from inside that conversion, once the first
    action is kept."""
    import os
    import signal

    from actor_drake.actions.executor import ActionExecutor
    from actor_drake.pipeline import explore

    kept = []
    real_progress, real_fingers = explore.write_progress, ActionExecutor._calc_fingers

    def note_kept(out_dir, config, category, records, *arrays):
        real_progress(out_dir, config, category, records, *arrays)
        kept.append(len(records))

    class SignalsWhenConverted:
        def __init__(self, values):
            self.values = values

        def __array__(self, dtype=None, copy=None):
            os.kill(os.getpid(), getattr(signal, signal_name))
            return np.asarray(self.values, dtype=dtype)

    class Output:
        def __init__(self, output):
            self.output = output

        def SetFromVector(self, values):
            self.output.SetFromVector(SignalsWhenConverted(values))

    def fingers_then_signal(self, context, output):
        if kept == [1]:
            kept.append("sent")
            output = Output(output)
        real_fingers(self, context, output)

    monkeypatch.setattr(explore, "write_progress", note_kept)
    monkeypatch.setattr(ActionExecutor, "_calc_fingers", fingers_then_signal)
    # (a test run in the background has SIGINT ignored: give both signals a handler)
    previous = {number: signal.signal(number, signal.default_int_handler) for number in (signal.SIGINT, signal.SIGTERM)}
    try:
        out = tmp_path / "run"
        assert main(["explore", "--object", "can", "--strategy", "uniform", "--actions", "3", "--no-html",
                     "--out", str(out)]) == 130
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
    err = capsys.readouterr().err
    assert "sent" in kept and "Traceback" not in err and "TypeError" not in err
    assert "interrupted; kept 1 finished actions" in err
    assert len(json.loads((out / "actions.json").read_text())["actions"]) == 1
