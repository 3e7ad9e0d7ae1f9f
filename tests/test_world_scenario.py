"""Scenario files: defaults, the example scenarios, and errors that name the problem."""

from pathlib import Path

import numpy as np

import pytest

from actor_drake.errors import ConfigError
from actor_drake.world.scenario import Scenario, SensorSettings, load_scenario, loads_scenario, validate

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"


def test_defaults_are_valid_and_follow_the_paper():
    scenario = validate(Scenario())
    assert scenario.sensor.tau_f == 1.1
    assert scenario.plant_config.discrete_contact_approximation == "lagged"
    assert scenario.plant_config.contact_surface_representation == "polygon"
    assert scenario.robot == "rig"


# World scenarios; diagrams/actor_*.yaml are ACTOR scenarios (tests/test_explore_cli.py).
@pytest.mark.parametrize("path", sorted(p for p in DIAGRAMS.glob("*.yaml") if not p.name.startswith("actor_")),
                         ids=lambda p: p.name)
def test_example_scenarios_load(path):
    scenario = load_scenario(path)
    assert scenario.keyframes and scenario.end_time_s() > 0
    if scenario.object.mesh:
        assert Path(scenario.object.mesh).is_file()  # resolved against the scenario's folder


def test_yaml_names_only_what_differs():
    scenario = loads_scenario("sensor: {update_rate_hz: 50}\nobject: {name: cup_1, position_m: [0.1, 0, 0]}")
    assert scenario.sensor.update_rate_hz == 50.0 and scenario.sensor.baseline_force_n == SensorSettings().baseline_force_n
    assert scenario.object.name == "cup_1" and scenario.object.position_m == [0.1, 0.0, 0.0]


@pytest.mark.parametrize("text, word", [
    ("sensor: {rate: 5}", "rate"),
    ("robot: panda", "robot"),
    ("sensor: {tau_f: 0.9}", "tau_f"),
    ("gripper: {max_grip_force_n: 500}", "max_grip_force_n"),
    ("plant_config: {discrete_contact_approximation: magic}", "discrete_contact_approximation"),
    ("plant_config: {time_step: -0.001}", "plant_config.time_step"),
    ("plant_config: {time_stp: 0.001}", "time_stp"),
    ("object: {position_m: [0, 0]}", "position_m"),
    ("keyframes: [{time_s: 1.0}, {time_s: 0.5}]", "keyframe"),
    ("keyframes: [{time_s: 0, opening_m: 0.3}]", "opening_m"),
    ("sensor: {update_rate_hz: fast}", "scenario"),
])
def test_bad_values_raise_config_errors_naming_them(text, word):
    with pytest.raises(ConfigError, match=word):
        loads_scenario(text)


def test_missing_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_scenario(tmp_path / "nope.yaml")


def test_a_test_object_name_wins_over_its_category():
    from actor_drake.objects import make_object, make_test_object
    from actor_drake.world.scenario import ObjectSettings
    from actor_drake.world.scene_object import load_object_mesh

    for settings, expected in ((ObjectSettings(name="can"), make_test_object("can")),
                               (ObjectSettings(name="can:3"), make_object("can", 3)),
                               (ObjectSettings(name="bottle", seed=2), make_object("bottle", 2))):
        mesh, category = load_object_mesh(settings)
        assert np.array_equal(mesh.vertices, expected.vertices) and category in ("can", "bottle")
