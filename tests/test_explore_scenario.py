"""The typed scenario tree of an explore run: read, validated and written by
pydrake.common.yaml; every run writes its resolved scenario, which repeats it exactly."""

import copy
import json

import numpy as np
import pytest

pytest.importorskip("pydrake")

from actor_drake.cli import main  # noqa: E402
from actor_drake.errors import ConfigError  # noqa: E402
from actor_drake.pipeline.config import ExploreConfig, explore_config, validate_explore, with_settings  # noqa: E402
from actor_drake.pipeline.scenario import ActorScenario, load_actor_scenario, write_actor_scenario  # noqa: E402
from actor_drake.pointcloud import read_ply  # noqa: E402


def test_flat_names_set_the_nested_settings_and_leave_the_original_alone():
    config = explore_config(object="can", strategy="uniform", pose_method="icp", full_physics=True,
                            reconstruct_from_action=6)
    assert (config.planner.strategy, config.estimator.method, config.episode.free_space.enabled,
            config.reconstruct_from_action) == ("uniform", "icp", False, 6)
    changed = with_settings(config, strategy="random", seed=None)
    assert changed.planner.strategy == "random" and config.planner.strategy == "uniform"
    assert changed.seed == config.seed and changed.estimator is config.estimator
    with pytest.raises(ConfigError, match="budget"):
        explore_config(budget=3)
    for values, path in (({"actions": 0}, "explore.actions"), ({"strategy": "greedy"}, "explore.planner.strategy"),
                         ({"grid_height_m": float("nan")}, "explore.planner.grid_height_m"),
                         ({"pose_method": "svd"}, "explore.estimator.method"),
                         ({"reconstruction": "mesh"}, "explore.reconstruction.method"),
                         ({"yaw_hypotheses": 0}, "explore.reconstruction.yaw_hypotheses"),
                         ({"canonical_aspect": 1}, "explore.reconstruction.canonical_aspect"),
                         ({"reconstruction": "gpis", "yaw_hypotheses": 4}, "actor method only")):
        with pytest.raises(ConfigError, match=path):  # named when set, or when checked
            validate_explore(explore_config(**values))


def test_the_networks_test_time_options_reach_the_reconstruction_system():
    from actor_drake.pipeline.diagram import build_for_explore
    from actor_drake.world.scenario import Scenario

    shipped = build_for_explore(explore_config(object="can"), Scenario()).reconstruction.config
    assert (shipped.canonical_aspect, shipped.yaw_hypotheses) in ((None, None), (None, 1))  # reconstruct's default
    chosen = build_for_explore(explore_config(object="can", category="can", canonical_aspect=True,
                                              yaw_hypotheses=4), Scenario()).reconstruction.config
    assert (chosen.canonical_aspect, chosen.yaw_hypotheses, chosen.category) == (True, 4, "can")


def test_a_written_scenario_reads_back_to_the_same_tree(tmp_path):
    from actor_drake.world.scenario import Scenario

    world = Scenario(robot="ur5")
    world.object.name, world.object.rpy_deg = "cup_2", [0.0, 0.0, 40.0]
    world.plant_config.penetration_allowance = 4e-4
    world.simulator_config.target_realtime_rate = 0.5
    explore = explore_config(object="cup_2", strategy="random", random_with_replacement=True, actions=7, seed=3,
                             grid_height_m=0.25, reconstruction="gpis", pose_method="sparse-icp", html=False)
    scenario = ActorScenario(world, explore)
    before = copy.deepcopy(scenario)
    path = write_actor_scenario(tmp_path / "scenario.yaml", scenario)
    loaded = load_actor_scenario(path)
    assert loaded.explore == explore
    assert loaded.world.object == world.object and loaded.world.robot == "ur5"
    assert loaded.world.plant_config.penetration_allowance == 4e-4
    assert loaded.world.simulator_config.target_realtime_rate == 0.5
    assert scenario.explore == before.explore and scenario.world.object == before.world.object
    # The world's object names the explore settings' object (the default world's is the can).
    default = load_actor_scenario(write_actor_scenario(tmp_path / "default.yaml", ActorScenario()))
    assert default.explore == explore_config(object="can") != ExploreConfig()


def test_the_object_is_named_once_by_the_world_or_by_the_explore_settings(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("explore:\n  object: bottle_2\n  actions: 3\n")
    loaded = load_actor_scenario(path)
    assert loaded.explore.object == "bottle_2" and loaded.world.object.name == "bottle_2"
    path.write_text("explore:\n  object: bottle:square:3\n")
    assert load_actor_scenario(path).world.object.name == "bottle:square:3"
    path.write_text("world:\n  object: {name: cup_2}\nexplore:\n  object: bottle_2\n")
    with pytest.raises(ConfigError, match="explore.object 'bottle_2' and world.object \\('cup_2'\\)"):
        load_actor_scenario(path)
    path.write_text("world:\n  object: {name: cup_2}\nexplore:\n  object: cup_2\n")
    assert load_actor_scenario(path).explore.object == "cup_2"
    path.write_text("explore:\n  object: no_such_thing\n")
    with pytest.raises(ConfigError):
        load_actor_scenario(path)


@pytest.mark.slow
def test_a_run_repeats_exactly_from_the_scenario_it_wrote(capsys, tmp_path):
    first, again = tmp_path / "first", tmp_path / "again"
    assert main(["explore", "--object", "cup_1", "--strategy", "random", "--actions", "3", "--seed", "5",
                 "--no-html", "--out", str(first)]) == 0
    written = load_actor_scenario(first / "scenario.yaml")
    assert (written.explore.planner.strategy, written.explore.actions, written.explore.seed) == ("random", 3, 5)
    assert written.world.object.name == "cup_1"
    # The file says what ran: reconstruct's default canonicalisation, not "the default".
    assert written.explore.reconstruction.canonical_aspect is True
    assert main(["explore", "--scenario", str(first / "scenario.yaml"), "--out", str(again)]) == 0
    runs = [json.loads((out / "actions.json").read_text())["actions"] for out in (first, again)]
    assert [a["action"] for a in runs[0]] == [a["action"] for a in runs[1]]
    assert [a["contact_points_W"] for a in runs[0]] == [a["contact_points_W"] for a in runs[1]]
    assert np.array_equal(read_ply(first / "tactile_points.ply"), read_ply(again / "tactile_points.ply"))
    assert (first / "scenario.yaml").read_text() == (again / "scenario.yaml").read_text()
    # A flag overrides the scenario's setting.
    assert main(["explore", "--scenario", str(first / "scenario.yaml"), "--strategy", "uniform", "--actions", "1",
                 "--out", str(tmp_path / "uniform")]) == 0
    assert load_actor_scenario(tmp_path / "uniform" / "scenario.yaml").explore.planner.strategy == "uniform"


def test_resolved_defaults_name_the_canonicalisation_only_where_the_network_runs_and_none_was_chosen():
    from actor_drake.pipeline.config import resolved_defaults
    from actor_drake.reconstruction.inference import CANONICAL_ASPECT

    assert resolved_defaults(explore_config(object="can")).reconstruction.canonical_aspect is CANONICAL_ASPECT
    assert resolved_defaults(explore_config(object="can", canonical_aspect=False)).reconstruction.canonical_aspect is False
    gpis = explore_config(object="can", reconstruction="gpis")
    assert resolved_defaults(gpis) == gpis  # GPIS has no such option


@pytest.mark.slow
def test_a_quasi_static_run_names_its_contact_mode_and_repeats_from_its_scenario(capsys, tmp_path):
    first, again = tmp_path / "first", tmp_path / "again"
    assert main(["explore", "--object", "can", "--strategy", "random", "--actions", "3", "--seed", "2",
                 "--contact", "quasi-static", "--no-html", "--out", str(first)]) == 0
    assert "contact: quasi_static" in (first / "scenario.yaml").read_text()
    # What the action stack set in its copy of the world is listed, not hidden (explore's
    # world names the UR5 already, not its start).
    written = (first / "scenario.yaml").read_text()
    assert "#   world.ur5.initial_q_rad: [" in written and "#   world.robot:" not in written
    assert load_actor_scenario(first / "scenario.yaml").explore.contact == "quasi_static"
    assert main(["explore", "--scenario", str(first / "scenario.yaml"), "--out", str(again)]) == 0
    runs = [json.loads((out / "actions.json").read_text())["actions"] for out in (first, again)]
    assert [a["contact_points_W"] for a in runs[0]] == [a["contact_points_W"] for a in runs[1]]
    assert all(a["sim_duration_s"] > 0 for a in runs[0] if a["outcome"] != "rejected")
    metrics = json.loads((first / "metrics.json").read_text())
    assert metrics["sim_time_s"] > 0 and metrics["stage_wall_s"]["simulation"] > 0
    with pytest.raises(ConfigError, match="explore.contact"):
        validate_explore(explore_config(contact="kinematic"))
