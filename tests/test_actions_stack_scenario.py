"""The world the action stack builds (actions.episode.stack_scenario): the UR5 at home, the
gripper open to the touch opening; what it derives is recorded, a conflicting setting refused."""

import pytest

pytest.importorskip("pydrake")

from actor_drake.actions.episode import EpisodeConfig, make_action_stack, stack_scenario  # noqa: E402
from actor_drake.actions.motion import MotionConfig  # noqa: E402
from actor_drake.errors import ConfigError  # noqa: E402
from actor_drake.world.scenario import Scenario  # noqa: E402
from actor_drake.world.ur5 import UR5_HOME_Q  # noqa: E402

HOME = [float(q) for q in UR5_HOME_Q]


def test_the_default_world_gets_the_ur5_at_home_and_the_stack_records_it():
    given = Scenario()
    world, derived = stack_scenario(given, EpisodeConfig())
    assert (world.robot, world.ur5.initial_q_rad, world.gripper.initial_opening_m) == ("ur5", HOME, 0.14)
    assert derived == {"robot": "ur5", "ur5.initial_q_rad": HOME}  # the opening is the default's already
    assert given.robot == "rig" and not given.ur5.initial_q_rad  # the caller's is untouched
    assert stack_scenario(None, EpisodeConfig())[1] == derived


def test_another_touch_opening_is_derived_and_recorded():
    config = EpisodeConfig(motion=MotionConfig(touch_opening_m=0.12))
    world, derived = stack_scenario(Scenario(), config)
    assert world.gripper.initial_opening_m == 0.12 and derived["gripper.initial_opening_m"] == 0.12


def test_a_world_that_already_says_what_the_stack_needs_derives_nothing():
    given = Scenario(robot="ur5")
    given.ur5.initial_q_rad = list(HOME)
    given.gripper.initial_opening_m = 0.12
    world, derived = stack_scenario(given, EpisodeConfig(motion=MotionConfig(touch_opening_m=0.12)))
    assert derived == {} and world.robot == "ur5"


@pytest.mark.parametrize("setting, value, message", [
    (("ur5", "initial_q_rad"), [0.1, -1.5, 1.5, -1.5, -1.5, 0.0], "ur5.initial_q_rad: the action stack starts"),
    (("gripper", "initial_opening_m"), 0.08, "gripper.initial_opening_m: the action stack opens the gripper to "
                                             "episode.motion.touch_opening_m"),
])
def test_a_conflicting_setting_is_a_config_error_naming_it(setting, value, message):
    given = Scenario()
    setattr(getattr(given, setting[0]), setting[1], value)
    with pytest.raises(ConfigError, match=message):
        stack_scenario(given, EpisodeConfig())
    for contact in ("dynamic", "quasi_static"):  # refused before anything is built, in both modes
        with pytest.raises(ConfigError, match=message):
            make_action_stack(given, config=EpisodeConfig(contact=contact))
