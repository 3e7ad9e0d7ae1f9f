"""ACTOR scenario files: the world (a :class:`~actor_drake.world.scenario.Scenario`) and the
settings of the explore job, in one YAML file (``diagrams/actor_*.yaml``)::

    world:                    # what differs from the default world (see world.scenario)
      object: {name: bottle_1, position_m: [0.02, -0.01, 0.0], rpy_deg: [0, 0, 30]}
    explore:                  # fields of ExploreConfig (pipeline.results)
      strategy: nbt
      actions: 20

A file without ``world``/``explore`` keys is read as a plain world scenario with the
default explore settings. Unknown keys are errors naming the key.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from pathlib import Path

from actor_drake.errors import ConfigError
from actor_drake.pipeline.results import ExploreConfig
from actor_drake.world.scenario import EXPLORATION_SECTIONS as SECTIONS


@dataclass
class ActorScenario:
    world: object                       # world.scenario.Scenario
    explore: ExploreConfig = field(default_factory=ExploreConfig)
    source: str = "<default>"


def load_actor_scenario(path: str | Path) -> ActorScenario:
    """Read an ACTOR scenario file (see the module docstring)."""
    import yaml

    from actor_drake.files import read_text
    from actor_drake.world.scenario import load_scenario, loads_scenario, yaml_error_text

    path = Path(path)
    if not path.exists():
        raise ConfigError(f"scenario file not found: {path}")
    try:
        data = yaml.safe_load(read_text(path, "scenario")) or {}
    except yaml.YAMLError as error:
        raise ConfigError(f"scenario {path}: not valid YAML ({yaml_error_text(error)})") from None
    if not isinstance(data, dict):
        raise ConfigError(f"scenario {path}: expected a mapping at the top level")
    if not any(key in data for key in SECTIONS):
        world = load_scenario(path)
        return ActorScenario(world, _explore_for_world(ExploreConfig(), world), str(path))
    unknown = sorted(set(data) - set(SECTIONS))
    if unknown:
        raise ConfigError(f"scenario {path}: unknown section(s) {unknown}; expected {list(SECTIONS)}")
    world = loads_scenario(yaml.safe_dump(data.get("world") or {}), source=str(path))
    if world.object.mesh and not Path(world.object.mesh).is_absolute():
        world.object.mesh = str(path.parent / world.object.mesh)
    explore_values = data.get("explore") or {}
    if not isinstance(explore_values, dict):
        raise ConfigError(f"scenario {path}: 'explore' must be a mapping")
    known = {f.name for f in fields(ExploreConfig)}
    bad = sorted(set(explore_values) - known)
    if bad:
        raise ConfigError(f"scenario {path}: unknown explore setting(s) {bad}; known: {sorted(known)}")
    for name, value in explore_values.items():
        _check_type(path, name, value)
    if explore_values.get("seed", 0) < 0:
        raise ConfigError(f"scenario {path}: explore.seed must be a non-negative integer, got {explore_values['seed']}")
    config = ExploreConfig(**explore_values)
    return ActorScenario(world, _explore_for_world(config, world), str(path))


def _explore_for_world(config: ExploreConfig, world) -> ExploreConfig:
    """The explore settings name the world's object (what results and files report)."""
    from actor_drake.objects import CATEGORIES, TEST_OBJECTS

    name = world.object.mesh or world.object.name
    if not world.object.mesh and name in CATEGORIES and name not in TEST_OBJECTS:
        name = f"{name}:{world.object.seed}"
    category = config.category or world.object.category or None
    return replace(config, object=name, category=category)


def _check_type(path, name: str, value) -> None:
    """Refuse a value of the wrong YAML type for its ExploreConfig field (an unquoted
    ``nan`` is a string in YAML, ``yes`` a bool); an int is accepted for a float."""
    import typing

    annotation = typing.get_type_hints(ExploreConfig)[name]
    allowed = typing.get_args(annotation) or (annotation,)
    if value is None and type(None) in allowed:
        return
    types = tuple(t for t in allowed if t is not type(None))
    if float in types:
        types += (int,)
    if (isinstance(value, bool) and bool not in types) or not isinstance(value, types):
        expected = " or ".join(sorted({t.__name__ for t in types})) + (" or null" if type(None) in allowed else "")
        raise ConfigError(f"scenario {path}: explore.{name} must be {expected}, got {value!r}")
