"""The paper's three experiments in simulation, on the nine test objects.

Protocol of ``actor-drake evaluate`` (every choice the paper leaves open is stated here):

Episodes
    For every object, seed ``0 .. seeds - 1`` and strategy (``nbt``, ``uniform``,
    ``random``), one exploration episode: the explore template ``EvaluationConfig.explore``
    (any explore setting; ``explore.actions`` executed actions) with that object, seed and
    strategy (:func:`actor_drake.pipeline.explore.run_explore` without a replay). An
    evaluation scenario file (``evaluate --scenario``, :func:`load_evaluation_scenario`)
    sets any of it. Episodes run in
    worker processes (``spawn``) or as tasks on Ray, and each finished one is kept under
    ``<out>/episodes/`` for a re-run to reuse (:mod:`actor_drake.pipeline.evaluation_runs`);
    each NBT episode is analysed for experiments 1 and 3 by the worker that simulated it,
    so its cloud is reused, never simulated twice. Beside each episode's rows its trace is
    kept (:mod:`actor_drake.pipeline.episode_trace`): a re-run whose settings differ from
    the stored ones only in what the analysis reads (the reconstruction's and the pose
    methods' settings, the weights, their code) recomputes the rows from the trace instead of
    simulating again, as long as the simulation's code and settings are those it was made with.

1. Reconstruction (ACTOR vs GPIS, the convex hull of the input, and the input)
    The final tactile cloud of each NBT episode, cut to a random size in
    [``cloud_min_points``, ``cloud_max_points``] when larger (a cloud with fewer points
    than the minimum is used whole and marked ``short``), is reconstructed by the network
    (:func:`actor_drake.reconstruction.inference.reconstruct`), by GPIS
    (:func:`actor_drake.reconstruction.gpis.gpis_reconstruct`, with the tactile normals)
    and by the baselines of :mod:`actor_drake.reconstruction.baselines` (2048 points on the
    input's convex hull; the input as it is); Chamfer, Hausdorff and EMD, and the F-score at
    5 and 10 mm (:data:`FSCORE_NAMES`), are taken against the episode's true surface
    samples. The relative improvement of a distance is
    ``1 - ACTOR / GPIS`` (and ``1 - ACTOR / hull``) of the per-object means, averaged over
    objects (the paper's "x % lower than GPIS"). Only clouds that every method
    reconstructed enter the comparison; failures are counted.

2. Active exploration
    The episode's reconstruction Chamfer and F-scores after each executed action (the explore job
    infers from the ``reconstruct_from_action``-th action on, once the cloud has more
    than ``n_min`` points). Rejected (unreachable) proposals do not count as actions.

3. Pose (TIQF vs ICP vs Sparse ICP)
    For each NBT episode, point count ``k`` and trial: a random ``k``-point subset of the
    tactile cloud is the scene, and the initial pose is the true one perturbed about the
    object's centroid by a rotation of up to ``max_initial_rotation_rad`` about a random
    axis and a shift of up to ``max_initial_translation_m`` in a random direction. The
    same scene and start serve every method and both levels:

    - instance-level: the model is the true surface in O (``model_points_O``), unit
      scale; the error is the paper's ADI (:func:`actor_drake.metrics.adi`);
    - category-level: the model is the episode's reconstruction expressed in O
      (``X_WO^-1``), with per-axis scale estimated; the model is not the true surface,
      so the error is the mean distance from the true surface in W to the nearest point
      of the model placed by the estimate. That equals ADI when the model is the true
      surface, and is bounded below by the reconstruction's own error, which each row
      carries as ``error_at_true_pose_m`` (the same distance with the model at the true
      pose).

Every random draw comes from a generator seeded by ``(config.seed, object, episode seed,
purpose)``, so the numbers do not depend on the order in which episodes finish.
"""

from __future__ import annotations

import os
import time
import zlib
from dataclasses import dataclass, field, fields, replace
from typing import Callable

import numpy as np

from actor_drake.actions.types import Outcome
from actor_drake.errors import ActorError, ConfigError
from actor_drake.metrics import instance_pose_errors, placement_error, pose_errors, rotation_angle_deg
from actor_drake.names import POSE_METHODS, RECONSTRUCTION_BASELINES, STRATEGIES
from actor_drake.names import RECONSTRUCTION_METHODS as PIPELINE_RECONSTRUCTIONS
from actor_drake.objects import TEST_OBJECTS
from actor_drake.pipeline.config import FLAT_NAMES, ExploreConfig, explore_mapping, validate_explore, with_settings
from actor_drake.pipeline.evaluation_rows import FSCORE_NAMES, METRIC_NAMES, EpisodeOutcome, Reanalysis, episode_row
from actor_drake.pipeline.evaluation_runs import EpisodeStore, Progress, run_tasks
from actor_drake.pipeline.results import ExploreResult

#: Experiment 1 compares the pipeline's reconstructions and the baselines.
RECONSTRUCTION_METHODS = (*PIPELINE_RECONSTRUCTIONS, *RECONSTRUCTION_BASELINES)

#: Quick mode (CI): two objects, one seed, ten actions, two pose trials at 20 and 40
#: points; every experiment still runs and every file is written. ``actions`` is the explore
#: template's (:data:`~actor_drake.pipeline.config.FLAT_NAMES`).
QUICK_OVERRIDES = {"objects": ("can", "bottle_1"), "seeds": 1, "actions": 10, "pose_trials": 2,
                   "pose_point_counts": (20, 40)}

#: The template's settings that each episode sets from the evaluation's own fields (a
#: scenario that names one is an error): the object and its category, the seed, the strategy;
#: an episode records no replay.
EPISODE_FILLED = {("object",): "evaluation.objects", ("category",): "evaluation.objects",
                  ("seed",): "evaluation.seeds", ("planner", "strategy"): "evaluation.strategies",
                  ("html",): "evaluate (its episodes record no replay)"}

#: Settings of the explore template under the flat names that evaluate's flags (and the
#: evaluation's fields before the template) give them; summaries record them so.
TEMPLATE_FLAGS = ("actions", "reconstruct_from_action", "weights", "canonical_aspect", "yaw_hypotheses", "contact")

#: ``(points (N, 3), normals (N, 3) or None, category) -> dense cloud (M, 3)``, metres.
Reconstructor = Callable[[np.ndarray, "np.ndarray | None", str], np.ndarray]


def evaluation_explore() -> ExploreConfig:
    """The default explore template of the evaluation's episodes: explore's defaults, no
    replay, and quasi-static contact. Quasi-static because, replayed action by action on the
    nine test objects, it agrees with the dynamic mode within the contact-mode benchmark's
    tolerances (outcomes, points, the final Chamfer) at a tenth of the cost; ``dynamic``
    keeps what it neglects (the object's motion: displacement, tipping)."""
    return replace(ExploreConfig(), html=False, contact="quasi_static")


def _setting(config, path: tuple):
    for name in path:
        config = getattr(config, name)
    return config


@dataclass(frozen=True)
class EvaluationConfig:
    """What ``evaluate`` runs (the ``evaluation`` section of an evaluation scenario); the
    defaults are the paper's full protocol. Each episode is ``explore`` with its object,
    category, seed and strategy set (:meth:`episode_configs`)."""

    #: Test object names (keys of :data:`actor_drake.objects.TEST_OBJECTS`).
    objects: tuple[str, ...] = tuple(TEST_OBJECTS)
    #: Episodes per object and strategy (seeds ``0 .. seeds - 1``); the NBT ones give the
    #: paper's ten clouds per object.
    seeds: int = 10
    strategies: tuple[str, ...] = STRATEGIES
    #: Worker processes; None: the usable CPUs. Never more than the episodes.
    workers: int | None = None
    #: Size range of the reconstruction clouds (experiment 1).
    cloud_min_points: int = 100
    cloud_max_points: int = 120
    #: Scene sizes of the pose experiment.
    pose_point_counts: tuple[int, ...] = (20, 40, 60, 80, 100, 120)
    #: Random scene subsets and initial poses per NBT episode and point count.
    pose_trials: int = 5
    pose_methods: tuple[str, ...] = POSE_METHODS
    #: Initial-pose error bounds (the range the TIQF defaults were tuned on).
    max_initial_rotation_rad: float = float(np.deg2rad(30.0))
    max_initial_translation_m: float = 0.02
    #: Seed of the analysis draws (cloud cuts, scene subsets, initial poses).
    seed: int = 0
    #: Recorded in the summary: whether this is the reduced CI protocol.
    quick: bool = False
    #: The explore template of every episode (an explore section: planner, episode,
    #: reconstruction, estimator; see pipeline.config), less what each episode sets
    #: (:data:`EPISODE_FILLED`). Its reconstruction section's network options (weights,
    #: canonical aspect, yaw hypotheses) also serve experiment 1. The default: explore's, no
    #: replay, quasi-static contact (:func:`evaluation_explore`).
    explore: ExploreConfig = field(default_factory=evaluation_explore)

    def __post_init__(self):
        unknown = [name for name in self.objects if name not in TEST_OBJECTS]
        if unknown or not self.objects:
            raise ConfigError(f"unknown test object(s) {', '.join(unknown) or '(none given)'}; "
                              f"choose from {', '.join(TEST_OBJECTS)}")
        if len(set(self.objects)) != len(self.objects):
            raise ConfigError(f"objects listed twice: {', '.join(self.objects)}")
        from actor_drake.planning.strategy_plugins import check_strategy_spec

        for strategy in self.strategies:  # a user's class is imported and checked before any episode
            check_strategy_spec(strategy)
        if "nbt" not in self.strategies:
            raise ConfigError(f"strategies must include nbt (the comparisons are against it), "
                              f"got {', '.join(self.strategies)}")
        if len(set(self.strategies)) != len(self.strategies):
            raise ConfigError(f"strategies listed twice: {', '.join(self.strategies)}")
        bad_methods = [m for m in self.pose_methods if m not in POSE_METHODS]
        if bad_methods or not self.pose_methods:
            raise ConfigError(f"pose methods must be among {', '.join(POSE_METHODS)}, got {', '.join(self.pose_methods)}")
        for name in ("seeds", "pose_trials"):
            if not (isinstance(getattr(self, name), (int, np.integer)) and getattr(self, name) >= 1):
                raise ConfigError(f"{name} must be a positive integer, got {getattr(self, name)!r}")
        if self.workers is not None and not (isinstance(self.workers, (int, np.integer)) and self.workers >= 1):
            raise ConfigError(f"workers must be a positive integer, got {self.workers!r}")
        if not 3 <= self.cloud_min_points <= self.cloud_max_points:
            raise ConfigError(f"cloud size range must satisfy 3 <= min <= max, got "
                              f"[{self.cloud_min_points}, {self.cloud_max_points}]")
        if not self.pose_point_counts or min(self.pose_point_counts) < 3:
            raise ConfigError(f"pose point counts must be at least 3, got {self.pose_point_counts}")
        if self.max_initial_rotation_rad < 0 or self.max_initial_translation_m < 0:
            raise ConfigError("initial-pose error bounds must be non-negative")
        self._check_template()

    def _check_template(self) -> None:
        where = "evaluation.explore"
        if not isinstance(self.explore, ExploreConfig):
            raise ConfigError(f"{where}: expected an explore section, got {self.explore!r}")
        validate_explore(self.explore, where)
        default = evaluation_explore()
        for path, source in EPISODE_FILLED.items():
            if _setting(self.explore, path) != _setting(default, path):
                raise ConfigError(f"{where}.{'.'.join(path)}: set by {source}; leave it out")
        actions, first = self.explore.actions, self.explore.reconstruct_from_action
        if actions < first:
            raise ConfigError(f"{where}.actions must be an integer of at least {first} ({where}.reconstruct_from_action, "
                              f"the first action after which the explore job reconstructs), got {actions!r}")

    @classmethod
    def quick_mode(cls, **overrides) -> "EvaluationConfig":
        """The CI protocol (:data:`QUICK_OVERRIDES`), with ``overrides`` (as
        :func:`evaluation_config` takes them) on top."""
        return evaluation_config(**{**QUICK_OVERRIDES, "quick": True, **overrides})

    def episode_configs(self) -> list[ExploreConfig]:
        """Every episode, seed by seed and object by object (a sweep stopped early holds
        whole comparisons of the strategies), NBT first in each (it carries the extra
        analysis, so it starts early): the template with its object, seed and strategy."""
        order = sorted(self.strategies, key=lambda s: s != "nbt")
        return [with_settings(self.explore, object=name, category=TEST_OBJECTS[name], strategy=strategy, seed=seed)
                for seed in range(self.seeds) for name in self.objects for strategy in order]

    def num_workers(self) -> int:
        available = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
        episodes = len(self.objects) * self.seeds * len(self.strategies)
        return max(1, min(self.workers or available, episodes))

    def template_settings(self) -> dict:
        """The template's settings under :data:`TEMPLATE_FLAGS`' flat names."""
        return {name: _setting(self.explore, FLAT_NAMES[name]) for name in TEMPLATE_FLAGS}

    def summary_settings(self) -> dict:
        """Every setting as plain values: the evaluation's own fields, the template's under
        its flat names (:meth:`template_settings`, as summaries before the template named
        them) and the whole template under ``explore`` (its scenario form)."""
        from actor_drake.pipeline.typed_yaml import to_mapping

        values = to_mapping(self)
        values["explore"] = evaluation_explore_mapping(self.explore)
        return {**{k: v for k, v in values.items() if k != "explore"}, **self.template_settings(),
                "explore": values["explore"]}


def evaluation_config(base: EvaluationConfig | None = None, **values) -> EvaluationConfig:
    """``base`` (default: the full protocol) with its fields, and the explore template's
    settings by their flat names (:data:`~actor_drake.pipeline.config.FLAT_NAMES`:
    ``actions``, ``contact``, ``weights``...), set to ``values``; a value of None leaves a
    setting as it is (a flag not given)."""
    base = EvaluationConfig() if base is None else base
    own = {f.name for f in fields(EvaluationConfig)} - {"explore"}
    template = with_settings(base.explore, **{k: v for k, v in values.items() if k not in own})
    return replace(base, explore=template, **{k: v for k, v in values.items() if k in own and v is not None})


def evaluation_explore_mapping(config: ExploreConfig) -> dict:
    """The template as a scenario's ``evaluation.explore`` section: every setting less
    what each episode sets (:data:`EPISODE_FILLED`)."""
    values = explore_mapping(config)
    for path in EPISODE_FILLED:
        section = values
        for name in path[:-1]:
            section = section[name]
        section.pop(path[-1], None)
    return values


def evaluation_mapping(config: EvaluationConfig) -> dict:
    """Every setting of ``config`` as the ``evaluation`` section of a scenario file (what
    :func:`evaluation_from_mapping` reads back to the same config)."""
    from actor_drake.pipeline.typed_yaml import to_mapping

    return {**to_mapping(config), "explore": evaluation_explore_mapping(config.explore)}


def evaluation_from_mapping(data, base: EvaluationConfig | None = None,
                            where: str = "evaluation") -> EvaluationConfig:
    """The validated config of a scenario's ``evaluation`` section (a mapping naming only what
    differs from ``base``, default :class:`EvaluationConfig`'s defaults); a bad key or value
    is a :class:`ConfigError` naming its path (``evaluation.explore.planner.n_nbt: ...``)."""
    from actor_drake.pipeline.config import JOB_FILLED
    from actor_drake.pipeline.typed_yaml import from_mapping

    template = data.get("explore") if isinstance(data, dict) else None
    if isinstance(template, dict):
        for path, source in {**EPISODE_FILLED, **{k: f"{where}.explore.{v}" for k, v in JOB_FILLED.items()}}.items():
            section = template
            for name in path[:-1]:
                section = section.get(name) if isinstance(section, dict) else None
            if isinstance(section, dict) and path[-1] in section:
                raise ConfigError(f"{where}.explore.{'.'.join(path)}: set by {source}; leave it out")
    return from_mapping(EvaluationConfig, data, where, base)


#: The top-level section of an evaluation scenario file.
EVALUATION_SECTION = "evaluation"
#: The file evaluate writes its resolved scenario to, in its output folder.
EVALUATION_SCENARIO_FILE = "evaluation.yaml"


def load_evaluation_scenario(path, base: EvaluationConfig | None = None) -> EvaluationConfig:
    """The evaluation of a scenario file (``evaluation:`` with the settings that differ from
    ``base``: the evaluation's own fields, and any explore setting under ``explore``)."""
    from pathlib import Path

    from pydrake.common.yaml import yaml_load

    from actor_drake.files import read_text

    path = Path(path)
    if not path.exists():
        raise ConfigError(f"scenario file not found: {path}")
    text = read_text(path, "scenario")
    try:
        data = yaml_load(data=text) if text.strip() else {}
    except (RuntimeError, ValueError, TypeError) as error:
        message = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise ConfigError(f"scenario {path}: {message}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"scenario {path}: expected a mapping with an {EVALUATION_SECTION} section")
    unknown = sorted(set(data) - {EVALUATION_SECTION})
    if unknown:
        raise ConfigError(f"scenario {path}: unknown section {unknown[0]!r}; an evaluation scenario has "
                          f"{EVALUATION_SECTION}")
    try:
        return evaluation_from_mapping(data.get(EVALUATION_SECTION), base)
    except ConfigError as error:
        raise ConfigError(f"scenario {path}: {error}") from None


def write_evaluation_scenario(path, config: EvaluationConfig):
    """Write every setting of ``config`` (defaults included) as a scenario file that
    :func:`load_evaluation_scenario` reads back to the same config."""
    import yaml

    from actor_drake.files import write_text

    header = ("# The resolved scenario of an actor-drake evaluate run: every setting, defaults included.\n"
              "# Run it again with: actor-drake evaluate --scenario <this file> --out DIR\n")
    body = yaml.safe_dump({EVALUATION_SECTION: evaluation_mapping(config)}, sort_keys=False, default_flow_style=False)
    return write_text(path, header + body)


def analysis_rng(config: EvaluationConfig, episode: ExploreConfig, purpose: str) -> np.random.Generator:
    """The generator of one episode's analysis draws (independent of completion order)."""
    key = [config.seed, zlib.crc32(episode.object.encode()), episode.seed, zlib.crc32(purpose.encode())]
    return np.random.default_rng(np.random.SeedSequence(key))


# --- experiment 1: reconstruction -------------------------------------------------------------

def reconstruction_cloud(points, normals, rng: np.random.Generator, *, min_points: int = 100,
                         max_points: int = 120) -> tuple[np.ndarray, np.ndarray, bool]:
    """The cloud cut to a random size in [min_points, max_points] when larger, with its
    normals, and whether it is short (fewer than ``min_points``, then used whole)."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    normals = np.asarray(normals, dtype=float).reshape(-1, 3)
    target = int(rng.integers(min_points, max_points + 1))
    if len(points) > target:
        keep = np.sort(rng.choice(len(points), target, replace=False))
        points, normals = points[keep], normals[keep]
    return points, normals, len(points) < min_points


def default_reconstructors(weights: str | None = None, *, canonical_aspect: bool | None = None,
                           yaw_hypotheses: int | None = 1) -> dict[str, Reconstructor]:
    """ACTOR (the network, with ``reconstruct``'s test-time options) and the baselines (GPIS,
    the input's convex hull, the input), by the names of :data:`RECONSTRUCTION_METHODS`."""

    def actor(points, normals, category):
        from actor_drake.reconstruction.inference import reconstruct

        return reconstruct(points, category, weights=weights, floor_z_m=0.0,  # the table top in W
                           canonical_aspect=canonical_aspect, yaw_hypotheses=yaw_hypotheses)

    def gpis(points, normals, category):
        from actor_drake.reconstruction.gpis import gpis_reconstruct

        return gpis_reconstruct(points, normals)

    def hull(points, normals, category):
        from actor_drake.reconstruction.baselines import hull_reconstruct

        return hull_reconstruct(points)

    def raw_input(points, normals, category):
        from actor_drake.reconstruction.baselines import input_reconstruct

        return input_reconstruct(points)

    return {"actor": actor, "gpis": gpis, "hull": hull, "input": raw_input}


def _usable_normals(normals: np.ndarray) -> np.ndarray | None:
    """The contact normals if every one is a unit vector (else GPIS estimates its own)."""
    lengths = np.linalg.norm(normals, axis=1)
    return normals if len(normals) and np.allclose(lengths, 1.0, atol=1e-3) else None


def reconstruction_rows(result: ExploreResult, reconstructors: dict[str, Reconstructor],
                        rng: np.random.Generator, *, min_points: int = 100, max_points: int = 120) -> list[dict]:
    """Experiment 1 on one episode: one row per method with CD, HD and EMD (metres) and the
    F-scores (fractions)."""
    from actor_drake.metrics import reconstruction_metrics

    points, normals, short = reconstruction_cloud(result.tactile_points_W, result.tactile_normals_W, rng,
                                                  min_points=min_points, max_points=max_points)
    base = {"object": result.config.object, "category": result.category, "seed": result.config.seed,
            "num_points": len(points), "short": short}
    rows = []
    for method, reconstruct in reconstructors.items():
        row = {**base, "method": method, **{f"{m}_m": None for m in METRIC_NAMES},
               **dict.fromkeys(FSCORE_NAMES), "seconds": None, "error": ""}
        start = time.perf_counter()
        try:
            dense = reconstruct(points, _usable_normals(normals), result.category)
            metrics = reconstruction_metrics(dense, result.truth_points_W)
        except ActorError as error:
            row["error"] = f"{type(error).__name__}: {error}"
        else:
            row.update({f"{m}_m": metrics[m] for m in METRIC_NAMES})
            row.update({name: metrics[name] for name in FSCORE_NAMES})
        row["seconds"] = time.perf_counter() - start
        rows.append(row)
    return rows


# --- experiment 2: active exploration ---------------------------------------------------------

def exploration_rows(result: ExploreResult) -> list[dict]:
    """Experiment 2 on one episode: the reconstruction metrics after each executed action
    that has them (the last record at each action count; rejected proposals are not actions).
    F-scores a record lacks (measured before they existed) are None."""
    executed = 0
    by_count: dict[int, dict] = {}
    for record in result.records:
        if record.result.outcome != Outcome.REJECTED:
            executed += 1
        if record.metrics:
            by_count[executed] = {"num_points": record.num_points,
                                  **{f"{m}_m": record.metrics.get(m) for m in METRIC_NAMES},
                                  **{name: record.metrics.get(name) for name in FSCORE_NAMES}}
    return [{"object": result.config.object, "category": result.category, "strategy": result.config.planner.strategy,
             "seed": result.config.seed, "actions": count, **values}
            for count, values in sorted(by_count.items())]


#: The object's top: the true surface within this distance of its highest point.
TOP_BAND_M = 0.003


def top_gap_m(truth_W: np.ndarray, tactile_W: np.ndarray) -> float | None:
    """How far the true top (the surface samples within ``TOP_BAND_M`` of the highest) is
    from the nearest tactile point (None without points)."""
    tactile = np.asarray(tactile_W, dtype=np.float64).reshape(-1, 3)
    if len(tactile) == 0:
        return None
    truth = np.asarray(truth_W, dtype=np.float64)
    top = truth[truth[:, 2] >= truth[:, 2].max() - TOP_BAND_M]
    from scipy.spatial import cKDTree

    return float(cKDTree(tactile).query(top)[0].min())


def blocked_share(result: ExploreResult) -> float | None:
    """The share of executed actions stopped by something no taxel senses."""
    executed = [r.result for r in result.records if r.result.outcome != Outcome.REJECTED]
    return float(np.mean([r.blocked for r in executed])) if executed else None


def gain_rows(result: ExploreResult) -> list[dict]:
    """Every action's predicted and realised gain as the planner logged it (rejected
    proposals and records without a log, from before it existed, left out)."""
    rows = []
    for record in result.records:
        gain = getattr(record, "gain", None)  # records pickled before the log lack it
        if gain is None or gain.rejected:
            continue
        rows.append({"object": result.config.object, "strategy": result.config.planner.strategy,
                     "seed": result.config.seed, "index": record.index, "kind": gain.kind, "blocked": gain.blocked,
                     "points": int(len(record.result.contact_points_W)), **gain.to_dict()})
    return rows


# --- experiment 3: pose -----------------------------------------------------------------------

def random_rotation(rng: np.random.Generator, max_angle_rad: float) -> np.ndarray:
    """A rotation by an angle uniform in [0, max_angle_rad] about a uniformly random axis."""
    from scipy.spatial.transform import Rotation

    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    return Rotation.from_rotvec(axis * rng.uniform(0.0, max_angle_rad)).as_matrix()


def perturbed_pose(rotation, translation, centre_O, rng: np.random.Generator, *, max_angle_rad: float,
                   max_offset_m: float) -> tuple[np.ndarray, np.ndarray]:
    """An initial pose ``(R, t)``: the true one turned about the model point ``centre_O``
    (in its true place) by :func:`random_rotation` and shifted by up to ``max_offset_m``."""
    R, t = np.asarray(rotation, dtype=float), np.asarray(translation, dtype=float)
    turn = random_rotation(rng, max_angle_rad)
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    centre_W = R @ centre_O + t
    R0 = turn @ R
    t0 = centre_W - R0 @ centre_O + direction * rng.uniform(0.0, max_offset_m)
    return R0, t0


def pose_rows(result: ExploreResult, rng: np.random.Generator, *, point_counts=(20, 40, 60, 80, 100, 120),
              trials: int = 5, methods=POSE_METHODS, max_angle_rad: float = float(np.deg2rad(30.0)),
              max_offset_m: float = 0.02) -> list[dict]:
    """Experiment 3 on one episode: one row per point count, trial, level and method.
    Point counts above the cloud's size are skipped (the episode row records the size)."""
    from actor_drake.estimation import estimate_pose

    R_true, t_true = result.X_WO.rotation().matrix(), result.X_WO.translation()
    model_O = np.asarray(result.model_points_O, dtype=float)
    models = {"instance": (model_O, False)}
    floor = {"instance": 0.0}
    if result.reconstruction_W is not None:
        reconstruction_W = np.asarray(result.reconstruction_W, dtype=float)
        models["category"] = ((reconstruction_W - t_true) @ R_true, True)  # X_WO^-1 applied
        floor["category"] = placement_error(result.truth_points_W, reconstruction_W)
    scene_all = np.asarray(result.tactile_points_W, dtype=float)
    centre_O = model_O.mean(axis=0)
    base = {"object": result.config.object, "category": result.category, "seed": result.config.seed}
    rows = []
    for n in point_counts:
        if n > len(scene_all):
            continue
        for trial in range(trials):
            scene = scene_all[rng.choice(len(scene_all), n, replace=False)]
            R0, t0 = perturbed_pose(R_true, t_true, centre_O, rng, max_angle_rad=max_angle_rad,
                                    max_offset_m=max_offset_m)
            initial = {"initial_rotation_error_deg": rotation_angle_deg(R_true, R0),
                       "initial_translation_error_m": float(np.linalg.norm(t0 - t_true))}
            for level, (model, with_scale) in models.items():
                for method in methods:
                    row = {**base, "level": level, "method": method, "num_points": n, "trial": trial, **initial,
                           "adi_m": None, "error_at_true_pose_m": floor[level], "rotation_error_deg": None,
                           "translation_error_m": None, "scale_x": None, "scale_y": None, "scale_z": None,
                           "iterations": None, "seconds": None, "error": ""}
                    start = time.perf_counter()
                    try:
                        estimate = estimate_pose(scene, model, method, estimate_scale=with_scale,
                                                 initial_rotation=R0, initial_translation=t0)
                    except ActorError as error:  # degenerate scenes raise, never a NaN pose
                        row["error"] = f"{type(error).__name__}: {error}"
                    else:
                        if with_scale:
                            errors = {"adi": placement_error(result.truth_points_W, estimate.transform(model)),
                                      **pose_errors(R_true, t_true, estimate)}
                        else:
                            errors = instance_pose_errors(model, R_true, t_true, estimate)
                        row.update(adi_m=errors["adi"], rotation_error_deg=errors["rotation_error_deg"],
                                   translation_error_m=errors["translation_error_m"],
                                   scale_x=float(estimate.scale[0]), scale_y=float(estimate.scale[1]),
                                   scale_z=float(estimate.scale[2]), iterations=int(estimate.iterations))
                    row["seconds"] = time.perf_counter() - start
                    rows.append(row)
    return rows


# --- one episode, end to end ------------------------------------------------------------------

def analyse_episode(result: ExploreResult, config: EvaluationConfig,
                    reconstructors: dict[str, Reconstructor]) -> EpisodeOutcome:
    """The rows of every experiment that one finished episode feeds."""
    start = time.perf_counter()
    episode = result.config
    exploration = exploration_rows(result)
    reconstruction, pose = [], []
    if episode.planner.strategy == "nbt":
        reconstruction = reconstruction_rows(result, reconstructors, analysis_rng(config, episode, "reconstruction"),
                                             min_points=config.cloud_min_points, max_points=config.cloud_max_points)
        pose = pose_rows(result, analysis_rng(config, episode, "pose"), point_counts=config.pose_point_counts,
                         trials=config.pose_trials, methods=config.pose_methods,
                         max_angle_rad=config.max_initial_rotation_rad,
                         max_offset_m=config.max_initial_translation_m)
    executed = sum(r.result.outcome != Outcome.REJECTED for r in result.records)
    final = exploration[-1] if exploration else {}
    row = episode_row(episode, actions=executed, num_points=len(result.tactile_points_W),
                      final_chamfer_m=final.get("chamfer_m"), final_hausdorff_m=final.get("hausdorff_m"),
                      final_emd_m=final.get("emd_m"), **{f"final_{name}": final.get(name) for name in FSCORE_NAMES},
                      max_object_displacement_m=max((r.object_displacement_m for r in result.records), default=0.0),
                      blocked_share=blocked_share(result), top_gap_m=top_gap_m(result.truth_points_W, result.tactile_points_W),
                      # The explore job's own instance pose (global search, no initial guess).
                      add_instance_m=(result.pose or {}).get("instance", {}).get("add"),
                      sim_time_s=result.sim_time_s,
                      episode_wall_s=result.wall_time_s, analysis_wall_s=time.perf_counter() - start)
    return EpisodeOutcome(row, exploration, reconstruction, pose, gain_rows(result))


def run_episode(episode: ExploreConfig, config: EvaluationConfig) -> EpisodeOutcome:
    """Simulate one episode and analyse it (the task of a worker process)."""
    from actor_drake.pipeline.episode_trace import trace_of
    from actor_drake.pipeline.explore import run_explore

    result = run_explore(replace(episode, html=False), out_dir=None)
    outcome = analyse_episode(result, config, _reconstructors(config))
    outcome.trace = trace_of(result)
    return outcome


def reanalyse_episode(job: Reanalysis, config: EvaluationConfig) -> EpisodeOutcome:
    """Analyse a simulated episode again from its trace (the task of a worker process)."""
    from actor_drake.pipeline.episode_trace import replayed_result

    outcome = analyse_episode(replayed_result(job.trace, job.episode), config, _reconstructors(config))
    outcome.trace = job.trace
    return outcome


def _reconstructors(config: EvaluationConfig) -> dict[str, Reconstructor]:
    r = config.explore.reconstruction  # the episodes' network options
    return default_reconstructors(r.weights, canonical_aspect=r.canonical_aspect, yaw_hypotheses=r.yaw_hypotheses)


@dataclass
class Evaluation:
    """Everything an evaluation produced, episodes in the order of the config."""

    config: EvaluationConfig
    outcomes: list[EpisodeOutcome]
    wall_time_s: float
    workers: int

    def _rows(self, kind: str) -> list[dict]:
        return [row for outcome in self.outcomes for row in getattr(outcome, kind)]

    @property
    def episode_rows(self) -> list[dict]:
        return [outcome.episode for outcome in self.outcomes]

    @property
    def exploration_rows(self) -> list[dict]:
        return self._rows("exploration")

    @property
    def reconstruction_rows(self) -> list[dict]:
        return self._rows("reconstruction")

    @property
    def pose_rows(self) -> list[dict]:
        return self._rows("pose")

    @property
    def gain_rows(self) -> list[dict]:
        return self._rows("gains")

    @property
    def failures(self) -> list[dict]:
        return [outcome.episode for outcome in self.outcomes if outcome.failed]


def format_outcome(outcome: EpisodeOutcome) -> str:
    """One progress line per finished episode."""
    row = outcome.episode
    head = f"{row['object']:10s} {row['strategy']:7s} seed {row['seed']:2d}"
    if outcome.failed:
        return f"{head}: FAILED after {row['episode_wall_s']:.0f} s: {row['error']}"
    chamfer = "-" if row["final_chamfer_m"] is None else f"{row['final_chamfer_m'] * 1e3:.1f} mm"
    return (f"{head}: {row['actions']} actions, {row['num_points']} points, final CD {chamfer}, "
            f"episode {row['episode_wall_s']:.0f} s, analysis {row['analysis_wall_s']:.0f} s")


def run_evaluation(config: EvaluationConfig, progress: Callable[[str], None] | None = print,
                   episode_task: Callable[[ExploreConfig, EvaluationConfig], EpisodeOutcome] = run_episode,
                   *, out_dir=None, backend: str = "pool", ray_address: str | None = None,
                   bar: bool = False) -> Evaluation:
    """Run every episode of ``config`` and collect the rows.

    ``backend`` is ``pool`` (worker processes; with one worker, this process) or ``ray``
    (a local Ray with ``config.num_workers()`` CPUs, or the cluster at ``ray_address``); see
    :mod:`actor_drake.pipeline.evaluation_runs`. With ``out_dir``, each finished episode is
    written under ``out_dir/episodes/`` as it completes and a re-run reuses those whose
    settings match. ``episode_task`` is what a worker runs per episode (a module-level
    function, so that it pickles). ``progress`` gets one line per episode; ``bar`` adds a
    progress bar on stderr."""
    episodes = config.episode_configs()
    workers = config.num_workers()
    start = time.perf_counter()
    store = EpisodeStore(out_dir, config) if out_dir is not None else None
    done: dict[int, EpisodeOutcome] = {}
    reanalyses = []
    if store is not None:
        for index, episode in enumerate(episodes):
            outcome = store.load(episode)
            if outcome is not None:
                done[index] = outcome
            elif (trace := store.load_trace(episode)) is not None:
                reanalyses.append((index, Reanalysis(episode, trace)))
    again = {index for index, _ in reanalyses}
    jobs = [(index, episode) for index, episode in enumerate(episodes) if index not in done and index not in again]
    where = (f"Ray at {ray_address}" if ray_address else f"a local Ray with {workers} CPU(s)") if backend == "ray" \
        else f"{min(workers, max(1, len(jobs) + len(reanalyses)))} worker(s)"
    tracker = Progress(len(episodes), len(done), progress, bar)
    tracker.line(f"evaluate: {len(episodes)} episodes ({len(config.objects)} objects x {config.seeds} seeds x "
                 f"{len(config.strategies)} strategies, {config.explore.actions} actions) on {where}"
                 + (f"; {len(done)} reused from {store.directory}" if done else "")
                 + (f"; {len(reanalyses)} analysed again from their simulations there" if reanalyses else ""))

    def finished(index: int, outcome: EpisodeOutcome) -> None:
        done[index] = outcome
        if store is not None:
            store.save(episodes[index], outcome)
        tracker.finished(format_outcome(outcome), outcome.failed)

    try:
        for tasks, task in ((reanalyses, reanalyse_episode), (jobs, episode_task)):
            if tasks:
                run_tasks(tasks, config, task, backend=backend, workers=min(workers, len(tasks)),
                          ray_address=ray_address, on_done=finished)
    finally:
        tracker.close()
    outcomes = [done[index] for index in range(len(episodes))]
    return Evaluation(config, outcomes, time.perf_counter() - start, workers)
