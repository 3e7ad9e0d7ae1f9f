"""The settings of one explore run as one typed tree, the ``explore`` section of an ACTOR
scenario (:mod:`actor_drake.pipeline.scenario`), read and written by ``pydrake.common.yaml``::

    explore:
      object: bottle_1
      actions: 20
      seed: 0
      contact: dynamic
      planner: {strategy: nbt}
      executor: {full_physics: false}
      reconstruction: {method: actor, n_min_points: 20, from_action: 4}
      estimator: {method: tiqf}

Each section holds the settings of one part of the ACTOR diagram (the defaults are the
paper's); :func:`validate_explore` checks the whole tree once, naming a bad value by its
path. :func:`with_settings` changes settings named flat, as the command line's flags
name them (``strategy`` is ``planner.strategy``), returning a new tree.
"""

# No "from __future__ import annotations": pydrake.common.yaml reads the field types.

import math
from dataclasses import dataclass, field, replace

from actor_drake.errors import ConfigError
from actor_drake.names import CONTACT_MODES, POSE_METHODS, RECONSTRUCTION_METHODS


@dataclass
class PlannerSettings:
    """The NbtPlanner's choices (the rest of its settings: planning.planner.PlannerConfig)."""

    #: Action selection: ``nbt`` (information gain), ``uniform``, ``random``, ``learned``
    #: (:data:`~actor_drake.names.BUILTIN_STRATEGIES`), or a user's class named
    #: ``path/to/file.py:ClassName`` or ``module.name:ClassName`` (planning.strategy_plugins).
    strategy: str = "nbt"
    #: The random baseline draws its patches with replacement (default: each patch once
    #: before any repeats; see planning.planner.PlannerConfig).
    random_with_replacement: bool = False
    #: Height of the planner's occupancy grid above the table (the paper's preset height,
    #: metres). None: 3 cm above the object's bounding box, which the planner knows a priori
    #: (pipeline.diagram.GRID_MARGIN_ABOVE_M); the planner's own default is 0.4 m.
    grid_height_m: float | None = None


@dataclass
class ExecutorSettings:
    """How the actions are simulated."""

    #: Simulate every step on the full contact physics, free motion included (the slow
    #: reference, about twice the wall time); by default free space is driven kinematically
    #: and the object held while the robot is away (actions.free_space), with the same result.
    full_physics: bool = False


@dataclass
class ReconstructionSettings:
    """The ReconstructionSystem's settings."""

    #: :data:`~actor_drake.names.RECONSTRUCTION_METHODS`: ``actor`` (the network) or ``gpis``.
    method: str = "actor"
    #: Minimum tactile points before the network runs (the paper's N_min).
    n_min_points: int = 20
    #: Reconstruct after every action from this one on (the paper: the 4th).
    from_action: int = 4
    #: Network weights (None: the shipped ones).
    weights: str | None = None
    #: Stretch a cloud that surrounds its section into its category's trained proportions
    #: before the network and back after (:mod:`reconstruction.canonical`); None: as
    #: ``reconstruct`` does by default (:data:`~actor_drake.reconstruction.inference.CANONICAL_ASPECT`, on).
    canonical_aspect: bool | None = None
    #: Turns of the cloud about z the network sees; the answer closest to the input is kept.
    yaw_hypotheses: int = 1


@dataclass
class EstimatorSettings:
    """The pose estimators' settings (both levels)."""

    #: :data:`~actor_drake.names.POSE_METHODS`: ``tiqf``, ``icp`` or ``sparse-icp``.
    method: str = "tiqf"


@dataclass
class ExploreConfig:
    """One episode of the main job (the defaults are the paper's)."""

    #: A test object name (``bottle_1``...), ``category:seed``, or a mesh file (metres, z up).
    object: str = "bottle_1"
    #: The object's category (known for test objects; needed by the network for user meshes).
    category: str | None = None
    #: Action budget: executed actions (rejected ones do not count).
    actions: int = 20
    seed: int = 0
    #: Record a Meshcat replay (replay.html).
    html: bool = True
    #: How touches and pinches execute contact (:data:`~actor_drake.names.CONTACT_MODES`):
    #: ``dynamic`` on the plant's 1 ms hydroelastic step (the reference), ``quasi_static``
    #: with the robot placed kinematically and each stop found by a search on the contact
    #: reading at a configuration (actions.quasi_static: the object does not move).
    contact: str = "dynamic"
    planner: PlannerSettings = field(default_factory=PlannerSettings)
    executor: ExecutorSettings = field(default_factory=ExecutorSettings)
    reconstruction: ReconstructionSettings = field(default_factory=ReconstructionSettings)
    estimator: EstimatorSettings = field(default_factory=EstimatorSettings)


def _check(condition: bool, message: str) -> None:
    if not condition:
        raise ConfigError(message)


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _check_strategy(spec, where: str) -> None:
    from actor_drake.planning.strategy_plugins import check_strategy_spec

    try:
        check_strategy_spec(spec)  # a user's class is imported and checked now, not mid-episode
    except ConfigError as error:
        raise ConfigError(f"{where}: {error}") from None


def validate_explore(config: ExploreConfig, where: str = "explore") -> ExploreConfig:
    """Raise :class:`ConfigError` naming the first invalid setting by its path (``where``
    is the tree's own name in messages); returns ``config``."""
    _check(_is_int(config.actions) and config.actions >= 1,
           f"{where}.actions (the action budget) must be a positive integer, got {config.actions!r}")
    _check(_is_int(config.seed) and config.seed >= 0,
           f"{where}.seed must be a non-negative integer, got {config.seed!r}")
    _check(config.contact in CONTACT_MODES,
           f"{where}.contact: unknown contact mode {config.contact!r}; choose one of {', '.join(CONTACT_MODES)}")
    p = config.planner
    _check_strategy(p.strategy, f"{where}.planner.strategy")
    _check(p.grid_height_m is None or (math.isfinite(p.grid_height_m) and p.grid_height_m > 0),
           f"{where}.planner.grid_height_m must be a positive number of metres, got {p.grid_height_m!r}")
    r = config.reconstruction
    _check(r.method in RECONSTRUCTION_METHODS,
           f"{where}.reconstruction.method: unknown reconstruction method {r.method!r}; "
           f"choose one of {', '.join(RECONSTRUCTION_METHODS)}")
    _check(_is_int(r.n_min_points) and r.n_min_points >= 0,
           f"{where}.reconstruction.n_min_points must be a non-negative integer, got {r.n_min_points!r}")
    _check(_is_int(r.from_action) and r.from_action >= 1,
           f"{where}.reconstruction.from_action must be a positive integer, got {r.from_action!r}")
    _check(r.canonical_aspect is None or isinstance(r.canonical_aspect, bool),
           f"{where}.reconstruction.canonical_aspect must be true or false, got {r.canonical_aspect!r}")
    _check(_is_int(r.yaw_hypotheses) and r.yaw_hypotheses >= 1,
           f"{where}.reconstruction.yaw_hypotheses must be a positive integer, got {r.yaw_hypotheses!r}")
    _check(r.method == "actor" or (not r.canonical_aspect and r.yaw_hypotheses == 1),
           f"{where}.reconstruction.canonical_aspect and yaw_hypotheses apply to the actor method only, "
           f"not {r.method!r}")
    _check(config.estimator.method in POSE_METHODS,
           f"{where}.estimator.method: unknown pose method {config.estimator.method!r}; "
           f"choose one of {', '.join(POSE_METHODS)}")
    return config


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
    "full_physics": ("executor", "full_physics"),
    "reconstruction": ("reconstruction", "method"),
    "n_min_points": ("reconstruction", "n_min_points"),
    "reconstruct_from_action": ("reconstruction", "from_action"),
    "weights": ("reconstruction", "weights"),
    "canonical_aspect": ("reconstruction", "canonical_aspect"),
    "yaw_hypotheses": ("reconstruction", "yaw_hypotheses"),
    "pose_method": ("estimator", "method"),
}


def with_settings(config: ExploreConfig, **values) -> ExploreConfig:
    """A copy of ``config`` with the settings given by their :data:`FLAT_NAMES` changed;
    a value of None leaves a setting as it is (a flag not given)."""
    unknown = sorted(set(values) - set(FLAT_NAMES))
    if unknown:
        raise ConfigError(f"unknown explore setting(s) {unknown}; known: {sorted(FLAT_NAMES)}")
    for name, value in values.items():
        if value is not None:
            *sections, leaf = FLAT_NAMES[name]
            config = _replace_path(config, sections, leaf, value)
    return config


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


def _replace_path(node, sections, leaf, value):
    if not sections:
        return replace(node, **{leaf: value})
    head, *rest = sections
    return replace(node, **{head: _replace_path(getattr(node, head), rest, leaf, value)})


__all__ = ["FLAT_NAMES", "ExecutorSettings", "EstimatorSettings", "ExploreConfig", "PlannerSettings",
           "ReconstructionSettings", "explore_config", "resolved_defaults", "validate_explore", "with_settings"]
