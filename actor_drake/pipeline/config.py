"""The settings of one explore run as one typed tree, the ``explore`` section of an ACTOR
scenario (:mod:`actor_drake.pipeline.scenario`)::

    explore:
      object: bottle_1
      actions: 20
      seed: 0
      planner: {strategy: nbt, n_nbt: 100}                    # planning.planner.PlannerConfig
      episode:                                                # actions.episode.EpisodeConfig
        contact: dynamic
        motion: {touch_force_n: 0.6}                          #   actions.motion.MotionConfig
        executor: {period_s: 0.002}                           #   actions.sequencer.ExecutorConfig
        free_space: {enabled: true}                           #   actions.free_space.FreeSpaceConfig
        quasi_static: {scan_step_m: 0.002}                    #   actions.quasi_static.QuasiStaticConfig
      reconstruction: {method: actor, n_min: 20}              # reconstruction.system.ReconstructionSystemConfig
      estimator: {method: tiqf, tiqf: {pairs_per_update: 50}} # estimation.system.EstimatorConfig

Each section IS the config of the system it sets (the defaults are the paper's), so every
setting of the diagram can be named in a scenario, and a run's written ``scenario.yaml``
lists them all. Two fields of the systems' configs are the job's own and are left out of
the tree (:data:`JOB_FILLED`): the planner is seeded by ``explore.seed`` and the network is
told ``explore.category``.

:func:`validate_explore` checks the whole tree in one place, naming a bad value by its path
(``explore.planner: n_nbt must be an integer of at least 2...``). :func:`with_settings`
changes settings named flat, as the command line's flags name them (:data:`FLAT_NAMES`:
``strategy`` is ``planner.strategy``), returning a new tree.
"""

# No "from __future__ import annotations": the tree's reader (pipeline.typed_yaml) reads the field types.

import math
from dataclasses import dataclass, field, replace

from actor_drake.actions.episode import EpisodeConfig
from actor_drake.errors import ConfigError
from actor_drake.estimation.system import EstimatorConfig
from actor_drake.names import CONTACT_MODES, RECONSTRUCTION_METHODS
from actor_drake.planning.planner import GRID_MARGIN_ABOVE_M, PlannerConfig
from actor_drake.reconstruction.system import ReconstructionSystemConfig

#: The table top (world z up): the object stands on it, which the pose search uses.
TABLE_TOP_Z_M = 0.0


def _explore_reconstruction() -> ReconstructionSystemConfig:
    # One turn of the cloud (no yaw search), named rather than left to reconstruct's default.
    return ReconstructionSystemConfig(yaw_hypotheses=1)


def _explore_estimator() -> EstimatorConfig:
    # Category level (the model is the reconstruction), the object standing on the table.
    return EstimatorConfig(estimate_scale=True, support_z_m=TABLE_TOP_Z_M)


@dataclass
class ExploreConfig:
    """One episode of the main job (the defaults are the paper's)."""

    #: A test object name (``bottle_1``...), ``category:seed``, or a mesh file (metres, z up).
    object: str = "bottle_1"
    #: The object's category (known for test objects; needed by the network for user meshes).
    category: str | None = None
    #: Action budget: executed actions (rejected ones do not count).
    actions: int = 20
    #: The episode's seed: the planner's random draws and the instance model's surface samples.
    seed: int = 0
    #: Record a Meshcat replay (replay.html).
    html: bool = True
    #: Reconstruct after every action from this one on (the paper: the 4th).
    reconstruct_from_action: int = 4
    #: How touches and pinches execute contact (:data:`~actor_drake.names.CONTACT_MODES`):
    #: ``dynamic`` on the plant's 1 ms hydroelastic step (the reference), ``quasi_static``
    #: with the robot placed kinematically and each stop found by a search on the contact
    #: reading at a configuration (actions.quasi_static: the object does not move). It sets
    #: ``episode.contact``; the quasi-static search's settings are ``episode.quasi_static``.
    contact: str = "dynamic"
    #: The planner's grid ends this far above the object's bounding box, which the planner
    #: knows a priori (its action space is told the box's height too); None: the grid is
    #: ``planner.grid_height_m`` tall, the paper's preset height.
    grid_above_box_m: float | None = GRID_MARGIN_ABOVE_M
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    #: How the actions run: motion, executor, free space, contact mode and its search.
    episode: EpisodeConfig = field(default_factory=EpisodeConfig)
    reconstruction: ReconstructionSystemConfig = field(default_factory=_explore_reconstruction)
    #: The category-level estimator (the instance-level one runs its method at unit scale;
    #: pipeline.diagram.build_actor_diagram).
    estimator: EstimatorConfig = field(default_factory=_explore_estimator)


#: Fields of the systems' configs that the job sets itself (from the explore field named),
#: so the tree leaves them out: a scenario that names one is an error.
JOB_FILLED = {("planner", "seed"): "seed", ("reconstruction", "category"): "category",
              ("episode", "contact"): "contact"}


def _check(condition: bool, message: str) -> None:
    if not condition:
        raise ConfigError(message)


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def validate_explore(config: ExploreConfig, where: str = "explore") -> ExploreConfig:
    """Raise :class:`ConfigError` naming the first invalid setting by its path (``where``
    is the tree's own name in messages); returns ``config``.

    The tree is read back from its plain values (pipeline.typed_yaml), so each value's type
    and every section's own checks (their ``__post_init__``) are checked here too."""
    from actor_drake.pipeline.typed_yaml import from_mapping

    from_mapping(ExploreConfig, explore_mapping(config), where)
    _check(_is_int(config.actions) and config.actions >= 1,
           f"{where}.actions (the action budget) must be a positive integer, got {config.actions!r}")
    _check(_is_int(config.seed) and config.seed >= 0,
           f"{where}.seed must be a non-negative integer, got {config.seed!r}")
    _check(config.contact in CONTACT_MODES,
           f"{where}.contact: unknown contact mode {config.contact!r}; choose one of {', '.join(CONTACT_MODES)}")
    _check(_is_int(config.reconstruct_from_action) and config.reconstruct_from_action >= 1,
           f"{where}.reconstruct_from_action must be a positive integer, got {config.reconstruct_from_action!r}")
    above = config.grid_above_box_m
    _check(above is None or (math.isfinite(above) and above >= 0),
           f"{where}.grid_above_box_m must be a non-negative number of metres or null, got {above!r}")
    _check(above is None or config.planner.grid_height_m == PlannerConfig().grid_height_m,
           f"{where}.planner.grid_height_m: the grid is fitted to the object's box ({where}.grid_above_box_m); "
           f"set that to null to preset a height")
    for (section, name), source in JOB_FILLED.items():
        default = getattr(ExploreConfig(), section)
        _check(getattr(getattr(config, section), name) == getattr(default, name),
               f"{where}.{section}.{name}: set by {where}.{source}; leave it out")
    r = config.reconstruction
    _check(r.method in RECONSTRUCTION_METHODS,
           f"{where}.reconstruction.method: unknown reconstruction method {r.method!r}; "
           f"choose one of {', '.join(RECONSTRUCTION_METHODS)}")
    _check(_is_int(r.n_min) and r.n_min >= 0,
           f"{where}.reconstruction.n_min must be a non-negative integer, got {r.n_min!r}")
    _check(r.canonical_aspect is None or isinstance(r.canonical_aspect, bool),
           f"{where}.reconstruction.canonical_aspect must be true or false, got {r.canonical_aspect!r}")
    _check(r.yaw_hypotheses is None or (_is_int(r.yaw_hypotheses) and r.yaw_hypotheses >= 1),
           f"{where}.reconstruction.yaw_hypotheses must be a positive integer, got {r.yaw_hypotheses!r}")
    _check(r.method == "actor" or (not r.canonical_aspect and r.yaw_hypotheses in (None, 1)),
           f"{where}.reconstruction.canonical_aspect and yaw_hypotheses apply to the actor method only, "
           f"not {r.method!r}")
    return config


def explore_mapping(config: ExploreConfig) -> dict:
    """Every setting of the tree as plain YAML values, less :data:`JOB_FILLED` (what a
    written scenario's ``explore`` section holds)."""
    from actor_drake.pipeline.typed_yaml import to_mapping

    values = to_mapping(config)
    for section, name in JOB_FILLED:
        del values[section][name]
    return values


def explore_from_mapping(data, where: str = "explore") -> ExploreConfig:
    """The validated tree of a scenario's ``explore`` section (a mapping naming only what
    differs from the defaults)."""
    from actor_drake.pipeline.typed_yaml import from_mapping

    for (section, name), source in JOB_FILLED.items():
        if isinstance(data, dict) and isinstance(data.get(section), dict) and name in data[section]:
            raise ConfigError(f"{where}.{section}.{name}: set by {where}.{source}; leave it out")
    return validate_explore(from_mapping(ExploreConfig, data, where), where)


#: Flat names of the settings (the command line's flags: ``--strategy`` sets
#: ``planner.strategy``) and where they are in the tree.
FLAT_NAMES = {
    "object": ("object",),
    "category": ("category",),
    "actions": ("actions",),
    "seed": ("seed",),
    "html": ("html",),
    "contact": ("contact",),
    "strategy": ("planner", "strategy"),
    "random_with_replacement": ("planner", "random_with_replacement"),
    "grid_height_m": ("planner", "grid_height_m"),
    "full_physics": ("episode", "free_space", "enabled"),
    "reconstruction": ("reconstruction", "method"),
    "n_min_points": ("reconstruction", "n_min"),
    "reconstruct_from_action": ("reconstruct_from_action",),
    "weights": ("reconstruction", "weights"),
    "canonical_aspect": ("reconstruction", "canonical_aspect"),
    "yaw_hypotheses": ("reconstruction", "yaw_hypotheses"),
    "pose_method": ("estimator", "method"),
}
#: Flat names whose value the tree holds converted: full physics is the free-space shortcut off.
_FLAT_VALUES = {"full_physics": lambda full_physics: not full_physics}
#: Flat names that set another path too: a grid height given is the height the grid has.
_FLAT_ALSO = {"grid_height_m": {("grid_above_box_m",): None}}


def with_settings(config: ExploreConfig, **values) -> ExploreConfig:
    """A copy of ``config`` with the settings given by their :data:`FLAT_NAMES` changed;
    a value of None leaves a setting as it is (a flag not given)."""
    unknown = sorted(set(values) - set(FLAT_NAMES))
    if unknown:
        raise ConfigError(f"unknown explore setting(s) {unknown}; known: {sorted(FLAT_NAMES)}")
    for name, value in values.items():
        if value is not None:
            config = set_path(config, FLAT_NAMES[name], _FLAT_VALUES.get(name, lambda v: v)(value))
            for path, also in _FLAT_ALSO.get(name, {}).items():
                config = set_path(config, path, also)
    return config


def set_path(config: ExploreConfig, path: tuple, value, where: str = "explore") -> ExploreConfig:
    """A copy of ``config`` with the setting at ``path`` (``("planner", "n_nbt")``) set to
    ``value``; a section's check that fails names the section."""
    from actor_drake.pipeline.typed_yaml import check_message

    head, *rest = path
    if not rest:
        return replace(config, **{head: value})
    section = getattr(config, head)
    try:
        return replace(config, **{head: set_path(section, tuple(rest), value, f"{where}.{head}")})
    except (ConfigError, TypeError, ValueError) as error:
        raise ConfigError(check_message(type(section), str(error), f"{where}.{head}")) from None


def resolved_defaults(config: ExploreConfig) -> ExploreConfig:
    """``config`` with the settings whose None means "the library's default" set to that
    default (what the run does, so a written scenario says it): the network's
    canonicalisation."""
    r = config.reconstruction
    if r.method != "actor" or r.canonical_aspect is not None:
        return config
    from actor_drake.reconstruction.inference import CANONICAL_ASPECT

    return with_settings(config, canonical_aspect=CANONICAL_ASPECT)


def explore_config(**values) -> ExploreConfig:
    """The default :class:`ExploreConfig` with settings given by their flat names
    (``explore_config(object="can", strategy="uniform", actions=5)``)."""
    return with_settings(ExploreConfig(), **values)


__all__ = ["FLAT_NAMES", "GRID_MARGIN_ABOVE_M", "JOB_FILLED", "TABLE_TOP_Z_M", "ExploreConfig", "explore_config",
           "explore_from_mapping", "explore_mapping", "resolved_defaults", "set_path", "validate_explore",
           "with_settings"]
