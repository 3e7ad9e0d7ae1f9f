"""ACTOR scenario files: one typed tree, the world (a :class:`~actor_drake.world.scenario.Scenario`,
with Drake's ``MultibodyPlantConfig`` and ``SimulatorConfig`` in it) and the settings of the
explore job (an :class:`~actor_drake.pipeline.config.ExploreConfig`, with its planner, episode,
reconstruction and estimator sections), read and written as YAML (``diagrams/actor_*.yaml``)::

    world:                    # what differs from the default world (see world.scenario)
      object: {name: bottle_1, position_m: [0.02, -0.01, 0.0], rpy_deg: [0, 0, 30]}
    explore:                  # see pipeline.config
      actions: 20
      planner: {strategy: nbt}

A file without ``world``/``explore`` keys is read as a plain world scenario with the
default explore settings. The world is read by ``pydrake.common.yaml.yaml_load_typed``, the
explore tree, whose sections are the systems' frozen configs, by :mod:`.typed_yaml` (which
builds each with its constructor, so its checks run). Unknown keys and values of the wrong
type are errors naming them by their path (``explore.planner.n_nbt: ...``).

Every explore run writes its resolved scenario (every setting, defaults included) as
``scenario.yaml`` in its output folder (:func:`write_actor_scenario`);
``actor-drake explore --scenario OUT/scenario.yaml`` runs it again, the same.
"""

# No "from __future__ import annotations": pydrake.common.yaml reads the field types.

from dataclasses import dataclass, field, replace
from pathlib import Path

from actor_drake.errors import ConfigError, UnknownCategoryError
from actor_drake.pipeline.config import ExploreConfig, explore_from_mapping, explore_mapping
from actor_drake.world.scenario import EXPLORATION_SECTIONS, Scenario

#: The file an explore run writes its resolved scenario to, in its output folder.
SCENARIO_FILE = "scenario.yaml"


@dataclass
class ActorScenario:
    """An explore run: the world and the job's settings."""

    world: Scenario = field(default_factory=Scenario)
    explore: ExploreConfig = field(default_factory=ExploreConfig)


def load_actor_scenario(path) -> ActorScenario:
    """Read and validate an ACTOR scenario file (see the module docstring)."""
    from pydrake.common.yaml import yaml_load, yaml_load_typed

    from actor_drake.files import read_text
    from actor_drake.world.scenario import load_scenario, scenario_mapping, validate

    path = Path(path)
    if not path.exists():
        raise ConfigError(f"scenario file not found: {path}")
    text = read_text(path, "scenario")
    data = scenario_mapping(text, str(path))
    if not any(key in data for key in EXPLORATION_SECTIONS):
        world = load_scenario(path)
        return ActorScenario(world, _explore_for_world(ExploreConfig(), world))
    unknown = sorted(set(data) - set(EXPLORATION_SECTIONS))
    if unknown:
        raise ConfigError(f"scenario {path}: unknown section {unknown[0]!r}; an ACTOR scenario has "
                          f"{' and '.join(EXPLORATION_SECTIONS)}")
    try:  # the world with Drake's reader (its plant and simulator configs are Drake's own)
        world = yaml_load_typed(schema=Scenario, data=text, child_name="world") if data.get("world") else Scenario()
    except (RuntimeError, ValueError, TypeError) as error:
        message = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise ConfigError(f"scenario {path}: {message}") from None
    if world.object.mesh and not Path(world.object.mesh).is_absolute():  # relative to the file
        world.object.mesh = str(path.parent / world.object.mesh)
    try:
        validate(world)
        # Drake's YAML rules for the plain values (its nan), the frozen systems' configs built whole.
        explore_data = yaml_load(data=text).get("explore")
        explore = explore_from_mapping(explore_data)
        world_names_object = isinstance(data.get("world"), dict) and "object" in data["world"]
        if isinstance(explore_data, dict) and "object" in explore_data:
            # The object named once: explore.object places it in a world that does not.
            if world_names_object:
                named = _explore_for_world(explore, world).object
                if named != explore.object:
                    raise ConfigError(f"explore.object {explore.object!r} and world.object ({named!r}) name "
                                      "different objects; name the object in one of them")
            else:
                from actor_drake.pipeline.explore import place_object

                relative = path.parent / explore.object
                if Path(explore.object).suffix and not Path(explore.object).is_absolute() and relative.exists():
                    explore = replace(explore, object=str(relative))  # a mesh, relative to the file
                place_object(world, explore)
    except (ConfigError, UnknownCategoryError) as error:
        message = error.args[0] if error.args else str(error)
        raise ConfigError(f"scenario {path}: {str(message).removeprefix('scenario: ')}") from None
    return ActorScenario(world, _explore_for_world(explore, world))


def write_actor_scenario(path, scenario: ActorScenario, derived: dict | None = None) -> Path:
    """Write ``scenario`` with every setting (defaults included) as YAML that
    :func:`load_actor_scenario` reads back to the same tree; ``derived`` (what the action
    stack set in its copy of the world, ``ActionStack.derived``) is listed in comments."""
    import yaml
    from pydrake.common.yaml import yaml_dump_typed

    from actor_drake.files import write_text

    header = ("# The resolved scenario of an actor-drake explore run: every setting, defaults included.\n"
              "# Run it again with: actor-drake explore --scenario <this file> --out DIR\n")
    if derived:  # not settings: the world above is the one given, these follow from it and the episode's
        header += ("# The action stack ran this world with (actions.episode.stack_scenario):\n"
                   + "".join(f"#   world.{name}: {value}\n" for name, value in derived.items()))
    # The world's object is the one run: the explore settings name it.
    explore = yaml.safe_dump({"explore": explore_mapping(_explore_for_world(scenario.explore, scenario.world))},
                             sort_keys=False, default_flow_style=False)
    return write_text(path, header + yaml_dump_typed(scenario.world, child_name="world") + explore)


def _explore_for_world(config: ExploreConfig, world: Scenario) -> ExploreConfig:
    """The explore settings name the world's object (what results and files report)."""
    from actor_drake.objects import CATEGORIES, TEST_OBJECTS

    name = world.object.mesh or world.object.name
    if not world.object.mesh and name in CATEGORIES and name not in TEST_OBJECTS:
        name = f"{name}:{world.object.seed}"
    category = config.category or world.object.category or None
    return replace(config, object=name, category=category)


__all__ = ["SCENARIO_FILE", "ActorScenario", "load_actor_scenario", "write_actor_scenario"]
