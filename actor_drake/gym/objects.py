"""Which object an episode of the touch environment explores: the configured one, or a
procedural training object drawn from the reset's generator (never a test object)."""

from __future__ import annotations

import numpy as np

from actor_drake.gym.config import TouchEnvConfig


def training_object_draw(rng: np.random.Generator, category: str | None) -> tuple[str, int]:
    """``(category, seed)`` of a training object: ``category`` (else one drawn uniformly)
    and a seed, both from ``rng``."""
    from actor_drake.objects import CATEGORIES

    if category is None:
        category = CATEGORIES[int(rng.integers(len(CATEGORIES)))]
    return category, int(rng.integers(2**31 - 1))


def named_category(name: str) -> str | None:
    """The category an object name implies (a test object's, ``category:seed``'s), else None."""
    from actor_drake.objects import CATEGORIES, TEST_OBJECTS

    if name in TEST_OBJECTS:
        return TEST_OBJECTS[name]
    category, colon, _ = name.partition(":")
    return category if colon and category in CATEGORIES else None


def episode_scenario(config: TouchEnvConfig, rng: np.random.Generator):
    """``(scenario, category, label)`` for one episode: the default world (the UR5 at home,
    the object on the table at the origin) with the configured object, or a training
    object drawn from ``rng`` (``actor_drake.objects.families.make_training_object``)."""
    from actor_drake.pipeline.explore import scenario_for
    from actor_drake.pipeline.config import explore_config

    if config.object is not None:
        scenario = scenario_for(explore_config(object=config.object, category=config.category))
        return scenario, config.category or named_category(config.object), config.object
    from actor_drake.objects.families import make_training_object, training_family
    from actor_drake.world.scenario import Scenario
    from actor_drake.world.scene_object import cached_obj

    category, seed = training_object_draw(rng, config.category)
    scenario = Scenario()
    scenario.robot = "ur5"
    scenario.object.mesh = str(cached_obj(make_training_object(category, seed)))
    scenario.object.category = category
    return scenario, category, f"{category}:{training_family(category, seed)}:{seed}"
