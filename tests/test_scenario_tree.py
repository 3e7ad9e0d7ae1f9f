"""One scenario tree: every section of ``explore`` is its system's own config, read from a
scenario with each check naming its path, reaching its system, and written back whole."""

import json

import numpy as np
import pytest

pytest.importorskip("pydrake")

from actor_drake.cli import main  # noqa: E402
from actor_drake.pipeline.scenario import load_actor_scenario  # noqa: E402

#: One nested setting of each section, none of them a default.
CHANGED = """\
world:
  object: {name: can}
explore:
  actions: 1
  html: false
  contact: quasi_static
  planner: {n_nbt: 30, action_space: {touch_jitter_rad: 0.1}}
  episode:
    motion: {touch_force_n: 0.5}
    executor: {period_s: 0.004}
    free_space: {margin_m: 0.02}
    quasi_static: {scan_step_m: 0.003}
  reconstruction: {n_min: 25}
  estimator: {tiqf: {pairs_per_update: 40}, initialization: {yaw_steps_n: 8}}
"""


def _reaches_the_systems(actor):
    assert (actor.planner.config.n_nbt, actor.planner.config.action_space.touch_jitter_rad) == (30, 0.1)
    episode = actor.stack.config
    assert (episode.contact, episode.motion.touch_force_n, episode.executor.period_s,
            episode.free_space.margin_m, episode.quasi_static.scan_step_m) == ("quasi_static", 0.5, 0.004, 0.02, 0.003)
    assert (actor.reconstruction.config.n_min, actor.reconstruction.config.yaw_hypotheses) == (25, 1)
    assert actor.estimator.config.support_z_m == 0.0  # the job's default kept beside the settings named
    for estimator in (actor.estimator, actor.instance_estimator):  # both levels
        assert estimator.config.tiqf.pairs_per_update == 40 and estimator.config.initialization.yaw_steps_n == 8
    assert (actor.estimator.config.estimate_scale, actor.instance_estimator.config.estimate_scale) == (True, False)


def test_each_sections_nested_setting_reaches_its_system(tmp_path):
    from actor_drake.pipeline.diagram import build_from_scenario
    from actor_drake.pipeline.scenario import ActorScenario, write_actor_scenario

    path = tmp_path / "s.yaml"
    path.write_text(CHANGED)
    scenario = load_actor_scenario(path)
    _reaches_the_systems(build_from_scenario(scenario))
    written = write_actor_scenario(tmp_path / "written.yaml", scenario)
    assert load_actor_scenario(written).explore == scenario.explore
    text = written.read_text()
    for line in ("n_nbt: 30", "touch_force_n: 0.5", "grid_above_box_m: 0.03", "pairs_per_update: 40",
                 "max_speed_m_per_s: 0.25"):  # every setting, defaults included
        assert line in text
    assert write_actor_scenario(tmp_path / "again.yaml", ActorScenario(scenario.world, scenario.explore)
                                ).read_text() == text


@pytest.mark.parametrize("explore, needle", [
    ("{planner: {n_nbt: 1}}", "explore.planner.n_nbt: must be an integer of at least 2"),
    ("{planner: {nbt: 3}}", "explore.planner.nbt: unknown setting"),
    ("{episode: {motion: {touch_force: 0.5}}}", "explore.episode.motion.touch_force: unknown setting"),
    ("{episode: {executor: {period_s: 0}}}", "explore.episode.executor.period_s"),
    ("{episode: {free_space: {enabled: 1}}}", "explore.episode.free_space.enabled: expected true or false"),
    ("{reconstruction: {n_min: -1}}", "explore.reconstruction.n_min"),
    ("{estimator: {tiqf: {pairs_per_update: [1]}}}", "explore.estimator.tiqf.pairs_per_update: expected an integer"),
    ("{planner: {seed: 3}}", "explore.planner.seed: set by explore.seed"),
    ("{episode: {contact: quasi_static}}", "explore.episode.contact: set by explore.contact"),
    ("{contact: kinematic}", "explore.contact: unknown contact mode"),
    ("{planner: {grid_height_m: 0.3}}", "explore.grid_above_box_m"),
])
def test_a_bad_setting_is_one_line_naming_its_path(capsys, tmp_path, explore, needle):
    path = tmp_path / "s.yaml"
    path.write_text(f"explore: {explore}\n")
    assert main(["explore", "--scenario", str(path), "--out", str(tmp_path / "out")]) == 2
    err = [line for line in capsys.readouterr().err.strip().splitlines() if "Meshcat listening" not in line]
    assert len(err) == 1 and needle in err[0], err


def test_a_preset_grid_height_is_a_flag_or_a_null_fit(tmp_path):
    from actor_drake.pipeline.config import explore_config

    assert (explore_config(grid_height_m=0.3).grid_above_box_m, explore_config(grid_height_m=0.3).planner.grid_height_m) \
        == (None, 0.3)
    path = tmp_path / "s.yaml"
    path.write_text("explore: {grid_above_box_m: null, planner: {grid_height_m: 0.3}}\n")
    assert load_actor_scenario(path).explore == explore_config(object="can", grid_height_m=0.3)


@pytest.mark.slow
def test_explore_runs_a_scenarios_nested_settings_and_its_written_scenario_repeats_the_run(monkeypatch, tmp_path):
    import actor_drake.pipeline.diagram as diagram

    built = []
    build = diagram.build_for_explore
    monkeypatch.setattr(diagram, "build_for_explore", lambda *a, **k: built.append(build(*a, **k)) or built[-1])
    path, first, again = tmp_path / "s.yaml", tmp_path / "first", tmp_path / "again"
    path.write_text(CHANGED)
    assert main(["explore", "--scenario", str(path), "--out", str(first)]) == 0
    _reaches_the_systems(built[-1])
    assert main(["explore", "--scenario", str(first / "scenario.yaml"), "--out", str(again)]) == 0
    _reaches_the_systems(built[-1])
    assert (first / "scenario.yaml").read_text() == (again / "scenario.yaml").read_text()
    runs = [json.loads((out / "actions.json").read_text())["actions"] for out in (first, again)]
    assert [a["action"] for a in runs[0]] == [a["action"] for a in runs[1]]
    assert np.array_equal([a["contact_points_W"] for a in runs[0]], [a["contact_points_W"] for a in runs[1]])


def test_the_scenario_doc_lists_the_tree_as_it_is():
    import importlib.util
    from pathlib import Path

    root = Path(__file__).parents[1]
    spec = importlib.util.spec_from_file_location("make_scenario_doc", root / "scripts" / "make_scenario_doc.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    assert script.document() == (root / "docs" / "scenario.md").read_text(), \
        "docs/scenario.md is stale: python scripts/make_scenario_doc.py --out docs/scenario.md"
