"""The main job: explore an object by touch in simulation, reconstruct it, estimate its pose.

``run_explore`` builds the ACTOR diagram (:mod:`actor_drake.pipeline.diagram`), steps it
in a Simulator until the action budget is spent, and returns an
:class:`~actor_drake.pipeline.results.ExploreResult`; ``write_outputs`` writes the files
of the CLI contract.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np

from actor_drake.actions.types import Outcome
from actor_drake.errors import ActorError, ConfigError, EpisodeError, EstimationError, PointCloudError
from actor_drake.metrics import (instance_pose_errors, placement_error, pose_metrics, reconstruction_metrics,
                                 surface_metrics)
from actor_drake.pipeline.config import ExploreConfig, resolved_defaults, validate_explore
from actor_drake.pipeline.results import ActionRecord, ExploreResult
from actor_drake.files import write_text
from actor_drake.pointcloud import write_ply

if TYPE_CHECKING:
    from pydrake.geometry import Meshcat
    from pydrake.math import RigidTransform
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import Context

    from actor_drake.pipeline.diagram import ActorDiagram
    from actor_drake.world.scenario import Scenario

#: A rejected action (unreachable, colliding) costs no robot time; this many rejections
#: per budgeted action end the episode instead of looping.
MAX_ATTEMPTS_PER_ACTION = 3


def scenario_for(config: ExploreConfig):
    """The scenario of an explore run: the default world with the configured object."""
    from actor_drake import objects
    from actor_drake.world.scenario import Scenario

    scenario = Scenario()
    scenario.robot = "ur5"
    place_object(scenario, config)
    return scenario


def place_object(scenario, config: ExploreConfig) -> None:
    """Put ``config.object`` (a test object, ``category:seed``, ``CATEGORY:FAMILY:SEED`` or a
    mesh file) into the world ``scenario``, validating its name and ``config.category``."""
    from actor_drake import objects

    name = config.object
    if Path(name).suffix and Path(name).exists():
        scenario.object.mesh = str(Path(name).resolve())
        scenario.object.category = config.category or ""
    elif Path(name).suffix.lower() in (".obj", ".stl", ".ply", ".glb", ".gltf", ".off"):
        raise ConfigError(f"object mesh not found: {name}")
    else:
        objects.load_object(name)  # validates the name; raises UnknownCategoryError
        scenario.object.name = name
    if config.category is not None and config.category not in objects.CATEGORIES:
        from actor_drake.errors import UnknownCategoryError

        raise UnknownCategoryError(f"unknown category {config.category!r}; known: {', '.join(objects.CATEGORIES)}")


@dataclass(frozen=True)
class ActionBudget:
    """When an episode has spent its budget: ``actions`` executed actions, or, since a
    rejected action (unreachable, colliding) costs no robot time, ``max_attempts_per_action``
    times as many attempts."""

    actions: int
    max_attempts_per_action: int = MAX_ATTEMPTS_PER_ACTION

    def spent(self, results) -> bool:
        executed = sum(result.outcome != Outcome.REJECTED for result in results)
        return executed >= self.actions or len(results) >= self.max_attempts_per_action * self.actions


def budget_monitor(diagram, budget: ActionBudget) -> Callable:
    """A Simulator monitor for the ACTOR diagram that ends the run once ``budget`` is spent
    and the planner has taken in the last result (so that the occupancy grid, which the pose
    estimates score against, holds every action)."""
    from pydrake.systems.framework import EventStatus

    results_port = diagram.GetOutputPort("action_results")
    decisions_port = diagram.GetOutputPort("num_decisions")

    def monitor(root_context):
        results = results_port.Eval(root_context)
        if budget.spent(results) and decisions_port.Eval(root_context)[0] > len(results):
            return EventStatus.ReachedTermination(diagram, "the action budget is spent")
        return EventStatus.DidNothing()

    return monitor


def pose_document(method: str, *, X_WO, model_points_O, truth_points_W, instance=None, category=None,
                  X_WR=None, reconstruction_R=None) -> dict:
    """pose.json: the true pose and the instance-level (the known model, unit scale) and
    category-level (the reconstruction in its frame R, with scale) estimates with their
    errors (:mod:`actor_drake.metrics.pose`) against ``X_WO`` (a RigidTransform).
    ``instance`` and ``category`` are PoseEstimates, or the error (an exception) that stopped
    one, or None (no reconstruction).

    The category-level model carries no pose of its own, so its error is the mean distance
    from the true surface to the nearest point of the placed model: the ADI of the paper
    when the model is the true surface itself."""
    R_WO, p_WO = X_WO.rotation().matrix(), X_WO.translation()
    pose = {"method": method, "true": {"rotation": R_WO.tolist(), "translation": p_WO.tolist(),
                                       "scale": [1.0, 1.0, 1.0]}}
    if isinstance(instance, Exception):
        pose["instance"] = {"error": str(instance)}
    else:
        pose["instance"] = {**instance.to_dict(), **instance_pose_errors(model_points_O, R_WO, p_WO, instance)}
    if isinstance(category, Exception):
        pose["category"] = {"error": str(category)}
    elif category is None:
        pose["category"] = {"error": "no reconstruction (too few tactile points)"}
    else:
        pose["category"] = {**category.to_dict(), "model_frame_X_WR": np.asarray(X_WR).tolist(),
                            "adi": placement_error(truth_points_W, category.transform(reconstruction_R))}
    return pose


def _estimate(port, context):
    """A pose estimate output's value, or the error that stopped it (a degenerate cloud)."""
    try:
        return port.Eval(context)
    except (EstimationError, PointCloudError) as error:
        return error


def run_explore(config: ExploreConfig, out_dir: str | Path | None = None, *,
                progress: Callable[[ActionRecord], None] | None = None,
                scenario: Scenario | None = None) -> ExploreResult:
    """Run one episode (see the module docstring); writes the outputs if ``out_dir``.

    ``scenario`` is the world (:class:`~actor_drake.world.scenario.Scenario`, e.g. from
    :func:`~actor_drake.pipeline.scenario.load_actor_scenario`); by default the default
    world with ``config.object`` on the table at the origin. With ``out_dir``, the
    resolved scenario (the world and every setting of ``config``) is written first, as ``scenario.yaml``, which ``explore --scenario`` repeats. Every result
    is read from the diagram's exported output ports; the Simulator's monitor ends the run
    when the action budget is spent."""
    validate_explore(config)
    wall_start = time.perf_counter()
    episode = _start_episode(config, out_dir, scenario=scenario)
    polls = _PollRecorder(episode, progress)
    simulation_s = _simulate(episode, polls)
    result = _final_result(episode, polls, simulation_s=simulation_s, wall_start=wall_start)
    if episode.out_dir is not None:
        write_outputs(result, episode.out_dir, meshcat=episode.meshcat)
    return result


# --- the episode, built and initialised -------------------------------------------------------

@dataclass
class _Episode:
    """An explore episode ready to run: its diagram and Simulator, where it writes, and the
    truth every metric uses (the object's pose at the start and the known model's surface
    samples, in O and placed there in W)."""

    config: ExploreConfig
    actor: ActorDiagram
    simulator: Simulator
    context: Context
    out_dir: Path | None
    meshcat: Meshcat | None
    category: str | None
    #: The object's axis-aligned bounding box in W at the start, ``(lower, upper)``.
    object_bounds_W: tuple[np.ndarray, np.ndarray]
    X_WO: RigidTransform
    model_O: np.ndarray
    truth_W: np.ndarray

    def output(self, name: str):
        """The value of the diagram's exported output ``name`` now."""
        return self.actor.diagram.GetOutputPort(name).Eval(self.context)

    def object_pose(self) -> RigidTransform:
        """X_WO now."""
        return _object_pose(self.actor, self.context)


def _object_pose(actor: ActorDiagram, context: Context) -> RigidTransform:
    """X_WO now, from the plant's body poses (a welded object stays where the scenario put it)."""
    world = actor.world
    if world.object_body_index is None:
        return world.X_WO(None)
    return actor.diagram.GetOutputPort("body_poses").Eval(context)[int(world.object_body_index)]


def _start_episode(config: ExploreConfig, out_dir: str | Path | None, *, scenario: Scenario | None) -> _Episode:
    """Check what can fail before the simulation (the reach, the output folder, the network's
    weights), build the diagram, write the run's settings and initialise the Simulator."""
    from actor_drake.pipeline.diagram import build_for_explore

    scenario = scenario if scenario is not None else scenario_for(config)
    out_dir = _check_before_building(config, scenario, out_dir)
    meshcat = None
    if config.html and out_dir is not None:
        from pydrake.geometry import Meshcat

        meshcat = Meshcat()
    actor = build_for_explore(config, scenario, meshcat)
    if out_dir is not None:  # the run's settings, before any of its results
        from actor_drake.pipeline.scenario import SCENARIO_FILE, ActorScenario, write_actor_scenario

        write_actor_scenario(out_dir / SCENARIO_FILE, ActorScenario(scenario, resolved_defaults(config)),
                             derived=actor.stack.derived)
    bounds = actor.stack.obstacle
    if meshcat is not None:
        from actor_drake.world.visualization import frame_camera

        frame_camera(meshcat, bounds.lower, bounds.upper)
    simulator = _initialised_simulator(actor, config.actions, meshcat)
    context = simulator.get_mutable_context()
    # The truth: the object's pose in the plant at the start, and the known model's samples.
    X_WO = _object_pose(actor, context)
    model_O = np.asarray(actor.diagram.GetOutputPort("model_points_O").Eval(context))
    return _Episode(config=config, actor=actor, simulator=simulator, context=context, out_dir=out_dir,
                    meshcat=meshcat, category=config.category or actor.world.scene_object.category,
                    object_bounds_W=(bounds.lower, bounds.upper), X_WO=X_WO, model_O=model_O,
                    truth_W=model_O @ X_WO.rotation().matrix().T + X_WO.translation())


def _check_before_building(config: ExploreConfig, scenario: Scenario, out_dir: str | Path | None) -> Path | None:
    """Refuse an object out of reach or too tall, a bad output folder (created here) and
    missing network weights now, not after the simulation; the output folder, or None."""
    from actor_drake.pipeline.reach import check_reachable

    check_reachable(scenario)
    if out_dir is not None:
        out_dir = prepare_out_dir(out_dir)
    if config.reconstruction.method == "actor":
        from actor_drake.reconstruction.inference import load_model

        load_model(config.reconstruction.weights)
    return out_dir


def _initialised_simulator(actor: ActorDiagram, actions: int, meshcat: Meshcat | None) -> Simulator:
    """The diagram's Simulator, initialised, with the monitor that ends the run after
    ``actions`` actions (and recording into ``meshcat`` if any)."""
    from actor_drake.world.simulation import make_simulator

    simulator = make_simulator(actor.diagram, actor.world.scenario)
    simulator.set_monitor(budget_monitor(actor.diagram, ActionBudget(actions)))
    actor.stack.initialize(simulator.get_mutable_context())
    simulator.Initialize()
    if meshcat is not None:
        meshcat.StartRecording(frames_per_second=30.0, set_visualizations_while_recording=False)
    return simulator


# --- the run loop -----------------------------------------------------------------------------

class _PollRecorder:
    """The run loop's ``progressed`` callback (:meth:`after_poll`): the results the cloud has
    taken in since the last poll become action records, the reconstruction is measured after
    the last of them (:func:`poll_metrics`), the progress files are rewritten and ``progress``
    is told."""

    def __init__(self, episode: _Episode, progress: Callable[[ActionRecord], None] | None):
        self.episode = episode
        self.progress = progress
        self.records: list[ActionRecord] = []
        self.executed = 0
        self.handling_s = 0.0  # the run loop's wall time spent on new results, not simulating
        self.measuring_s = 0.0  # of it, measuring the reconstruction
        self._last_result_wall = time.perf_counter()
        self._peak_moved_m = 0.0  # the object's largest displacement since the last result

    def after_poll(self) -> bool:
        """Record the results the cloud has taken in since the last call (metrics, files,
        progress); whether there were any."""
        # Sampled at every poll: a pinch can tip an object that falls back once released.
        self._peak_moved_m = max(self._peak_moved_m, self._displacement_m())
        results = self.episode.output("action_results")
        if len(results) == len(self.records):
            return False
        start = time.perf_counter()
        self._record(results, wall_now=start)
        self.attach_gains(self.episode.output("gain_log"))
        points_W = self.episode.output("tactile_points")
        self._measure(len(points_W))
        self._report(points_W)
        self.handling_s += time.perf_counter() - start
        return True

    def _displacement_m(self) -> float:
        return _moved_m(self.episode.object_pose(), self.episode.model_O, self.episode.truth_W)

    def _record(self, results, *, wall_now: float) -> None:
        """One record per new result; the last of them ends the poll."""
        for result in results[len(self.records):]:
            result = replace(result, wall_duration_s=wall_now - self._last_result_wall)
            self._last_result_wall = wall_now
            if result.outcome != Outcome.REJECTED:
                self.executed += 1
            num_points = sum(len(r.contact_points_W) for r in results[:len(self.records) + 1])
            self.records.append(ActionRecord(index=len(self.records), result=result, num_points=num_points,
                                             end_time_s=self.episode.context.get_time(),
                                             object_displacement_m=self._peak_moved_m, end_of_poll=False))
            self._peak_moved_m = self._displacement_m()
        self.records[-1].end_of_poll = True

    def attach_gains(self, gain_log) -> None:
        """The planner's gain record of each action it has taken in (a result is taken in
        at the planner's next update, so the last is attached at a later poll or at the
        end, where the budget monitor waits for it)."""
        for record, gain in zip(self.records, gain_log):
            record.gain = gain

    def _measure(self, num_points: int) -> None:
        start = time.perf_counter()
        self.records[-1].metrics = poll_metrics(self.episode.config, executed=self.executed, num_points=num_points,
                                                reconstruction_W=lambda: self.episode.output("reconstruction"),
                                                truth_W=self.episode.truth_W)
        self.measuring_s += time.perf_counter() - start

    def _report(self, points_W: np.ndarray) -> None:
        episode = self.episode
        if episode.out_dir is not None:
            write_progress(episode.out_dir, episode.config, episode.category, self.records, points_W,
                           episode.output("tactile_normals"))
        if self.progress is not None:
            self.progress(self.records[-1])


def _simulate(episode: _Episode, polls: _PollRecorder) -> float:
    """Run the episode until its budget is spent; the wall time spent simulating (not on the
    results). A run stuck on one action, or one that executed none, is an error."""
    from actor_drake.actions.episode import RunEnd

    start = time.perf_counter()
    end = episode.actor.stack.run(episode.simulator, progressed=polls.after_poll)
    simulation_s = time.perf_counter() - start - polls.handling_s
    polls.attach_gains(episode.output("gain_log"))
    if end == RunEnd.TIMED_OUT:
        out_dir = episode.out_dir
        kept = f"; kept the {polls.executed} finished actions in {out_dir}" if out_dir is not None else ""
        raise ActorError(f"no action finished in {episode.actor.stack.config.action_timeout_s:.0f} s of simulated "
                         f"time (after {polls.executed} actions); the executor is stuck{kept}")
    if polls.executed == 0:  # a run that did nothing is a failure, not an empty result
        raise EpisodeError(nothing_executed(polls.records, episode.out_dir))
    return simulation_s


def nothing_executed(records: list[ActionRecord], out_dir: Path | None = None) -> str:
    """The message of an episode whose every attempt was rejected: how many, and their
    most common reason."""
    from collections import Counter

    reasons = Counter(record.result.reason or "no reason given" for record in records)
    if not reasons:
        return "no action was executed: the planner proposed none"
    reason, count = reasons.most_common(1)[0]
    kept = f"; the attempts are in {out_dir}/actions.json" if out_dir is not None else ""
    return (f"no action was executed: all {len(records)} attempts were rejected "
            f"({count} of them: {reason}){kept}")


# --- the final stage: pose, metrics -----------------------------------------------------------

def _final_result(episode: _Episode, polls: _PollRecorder, *, simulation_s: float, wall_start: float) -> ExploreResult:
    """The episode's result once the run has ended: the final cloud and reconstruction, the
    pose estimates, and the metrics with the stages' wall times."""
    tactile_W = np.asarray(episode.output("tactile_points"))
    normals_W = np.asarray(episode.output("tactile_normals"))
    reconstruction_W = np.asarray(episode.output("reconstruction"))
    result = ExploreResult(config=episode.config, category=episode.category, X_WO=episode.X_WO,
                           truth_points_W=episode.truth_W, model_points_O=episode.model_O,
                           tactile_points_W=tactile_W, tactile_normals_W=normals_W, records=polls.records,
                           reconstruction_W=reconstruction_W if len(reconstruction_W) else None,
                           sim_time_s=episode.context.get_time(), object_bounds_W=episode.object_bounds_W)
    start = time.perf_counter()
    result.pose = _pose(episode, result)
    result.stage_wall_s["pose_estimation"] = time.perf_counter() - start
    metrics = _final_reconstruction_metrics(result)
    metrics.update(pose_metrics(result.pose))
    result.stage_wall_s.update({"simulation": simulation_s, "reconstruction_metrics": polls.measuring_s})
    result.wall_time_s = time.perf_counter() - wall_start
    metrics.update({"num_actions": polls.executed, "num_attempts": len(result.records),
                    "num_tactile_points": int(len(tactile_W)), "wall_time_s": result.wall_time_s,
                    "sim_time_s": result.sim_time_s, "real_time_factor": result.sim_time_s / max(simulation_s, 1e-9),
                    "stage_wall_s": dict(result.stage_wall_s)})
    result.metrics = metrics
    return result


def _pose(episode: _Episode, result: ExploreResult) -> dict:
    """pose.json's document (:func:`pose_document`), from the diagram's estimates of the final cloud."""
    method = episode.config.estimator.method
    if len(result.tactile_points_W) < 3:
        return {"method": method, "error": f"only {len(result.tactile_points_W)} tactile points"}
    port = episode.actor.diagram.GetOutputPort
    category = _estimate(port("pose_estimate"), episode.context) if result.reconstruction_W is not None else None
    return pose_document(method, X_WO=episode.X_WO, model_points_O=episode.model_O, truth_points_W=episode.truth_W,
                         instance=_estimate(port("instance_pose_estimate"), episode.context), category=category,
                         X_WR=episode.output("reconstruction_frame"),
                         reconstruction_R=episode.output("reconstruction_R"))


def _final_reconstruction_metrics(result: ExploreResult) -> dict:
    """The final reconstruction's metrics (EMD included) and its surface (set on ``result``);
    none without a reconstruction."""
    metrics: dict = {}
    if result.reconstruction_W is None:
        return metrics
    start = time.perf_counter()
    metrics.update(reconstruction_metrics(result.reconstruction_W, result.truth_points_W))
    try:
        from actor_drake.reconstruction.inference import surface_from_points

        result.surface = surface_from_points(result.reconstruction_W)
    except ActorError as error:
        metrics["surface_error"] = str(error)
    result.stage_wall_s["final_reconstruction"] = time.perf_counter() - start
    return metrics


# --- what the run loop measures ---------------------------------------------------------------

def measures_reconstruction(config: ExploreConfig, executed: int, num_points: int) -> bool:
    """Whether the run loop measures the reconstruction after a poll that left ``executed``
    actions and ``num_points`` tactile points (the paper infers from the 4th action on)."""
    return executed >= config.reconstruct_from_action and num_points > config.reconstruction.n_min


def checkpoint_metrics(reconstruction_W: np.ndarray, truth_W: np.ndarray) -> dict[str, float] | None:
    """An action record's reconstruction metrics, or None for no reconstruction (too few points):
    Chamfer, Hausdorff and the F-scores, not EMD (after every poll, its exact assignment would
    cost far more than the neighbour queries)."""
    if not len(reconstruction_W):
        return None
    return surface_metrics(reconstruction_W, truth_W)


def poll_metrics(config: ExploreConfig, *, executed: int, num_points: int,
                 reconstruction_W: Callable[[], np.ndarray], truth_W: np.ndarray) -> dict[str, float] | None:
    """What the run loop measures after a poll that left ``executed`` actions and
    ``num_points`` tactile points: the reconstruction's :func:`checkpoint_metrics` against
    ``truth_W`` where :func:`measures_reconstruction`, else None. The one measurement of the
    episode and of its replay (:func:`~actor_drake.pipeline.episode_trace.replayed_result`);
    ``reconstruction_W()`` is called only when measured, since it runs the network."""
    if not measures_reconstruction(config, executed, num_points):
        return None
    return checkpoint_metrics(reconstruction_W(), truth_W)


def _moved_m(X_WO_now: RigidTransform, model_O: np.ndarray, start_W: np.ndarray) -> float:
    """The largest distance of a surface sample ``model_O`` from where it was (``start_W``)."""
    now_W = model_O @ X_WO_now.rotation().matrix().T + X_WO_now.translation()
    return float(np.linalg.norm(now_W - start_W, axis=1).max())


# --- the files --------------------------------------------------------------------------------

def prepare_out_dir(out_dir: str | Path) -> Path:
    """Check and create the output folder (before any work, so a bad path fails at once)."""
    from actor_drake.files import check_output_dir, make_dir

    return make_dir(check_output_dir(out_dir, "--out"), "--out")


def _actions_document(config: ExploreConfig, category, records: list[ActionRecord]) -> dict:
    actions = []
    for record in records:
        entry = record.result.to_dict()
        entry.update({"index": record.index, "cumulative_points": record.num_points,
                      "object_displacement_m": record.object_displacement_m,
                      "reconstruction_metrics": record.metrics})
        entry.update(record.gain.to_dict() if record.gain is not None
                     else {"predicted_gain_bits": None, "realised_gain_bits": None, "gain_factor": None})
        actions.append(entry)
    return {"object": config.object, "category": category, "strategy": config.planner.strategy,
            "seed": config.seed, "actions": actions}


def write_progress(out_dir: Path, config: ExploreConfig, category, records: list[ActionRecord],
                   points_W: np.ndarray, normals_W: np.ndarray) -> None:
    """The files an episode keeps after every action (each written atomically, so an
    interrupted run leaves the actions it finished): actions.json, tactile_points.ply."""
    write_ply(out_dir / "tactile_points.ply", points_W, normals_W)
    write_text(out_dir / "actions.json", json.dumps(_actions_document(config, category, records), indent=1))


def write_outputs(result: ExploreResult, out_dir: str | Path, meshcat=None) -> dict[str, Path]:
    """Write the explore job's files into ``out_dir`` and return their paths."""
    out = prepare_out_dir(out_dir)
    paths = {"tactile_points": out / "tactile_points.ply", "actions": out / "actions.json",
             "pose": out / "pose.json", "metrics": out / "metrics.json"}
    write_progress(out, result.config, result.category, result.records, result.tactile_points_W,
                   result.tactile_normals_W)
    if result.reconstruction_W is not None:
        paths["reconstruction"] = out / "reconstruction.ply"
        write_ply(paths["reconstruction"], result.reconstruction_W)
    if result.surface is not None:
        paths["surface"] = out / "surface.ply"
        write_ply(paths["surface"], result.surface.vertices, faces=result.surface.faces)
    write_text(paths["pose"], json.dumps(result.pose, indent=1))
    write_text(paths["metrics"], json.dumps({"object": result.config.object, "category": result.category,
                                                     "strategy": result.config.planner.strategy, **result.metrics}, indent=1))
    if meshcat is not None:
        from actor_drake.pipeline.replay import draw_action_labels, draw_reconstruction
        from actor_drake.world.visualization import record_html

        if result.object_bounds_W is not None:
            lower, upper = result.object_bounds_W
            draw_action_labels(meshcat, result.records, lower, upper, result.sim_time_s)
        draw_reconstruction(meshcat, result)

        paths["replay"] = record_html(meshcat, out / "replay.html")
    return paths


def format_record(record: ActionRecord, budget: int) -> str:
    """One progress line per action."""
    r = record.result
    line = (f"[{record.index + 1:3d}] {r.action.kind:5s} {r.outcome.value:8s} "
            f"+{len(r.contact_points_W):2d} pts (total {record.num_points:3d})  "
            f"sim {r.sim_duration_s:5.2f} s  wall {r.wall_duration_s:5.2f} s")
    if record.metrics:
        line += f"  CD {record.metrics['chamfer'] * 1e3:6.2f} mm"
    if r.reason:
        line += f"  ({r.reason})"
    return line


def format_summary(result: ExploreResult, out_dir: str | Path | None = None) -> str:
    """The few lines printed at the end of an explore run."""
    m = result.metrics
    lines = [f"{result.config.object} ({result.category}), {result.config.planner.strategy}: "
             f"{m['num_actions']} actions, {m['num_tactile_points']} tactile points, "
             f"simulated {m['sim_time_s']:.1f} s in {m['wall_time_s']:.1f} s wall"]
    if "chamfer" in m:
        lines.append(f"reconstruction: CD {m['chamfer'] * 1e3:.2f} mm, HD {m['hausdorff'] * 1e3:.2f} mm, "
                     f"EMD {m['emd'] * 1e3:.2f} mm, F-score {100 * m['fscore_5mm']:.1f} % at 5 mm, "
                     f"{100 * m['fscore_10mm']:.1f} % at 10 mm")
    else:
        lines.append("reconstruction: none (too few tactile points)")
    for level in ("instance", "category"):
        if f"adi_{level}" in m:
            lines.append(f"pose ({level}-level, {result.config.estimator.method}): ADI {m[f'adi_{level}'] * 1e3:.2f} mm")
    if out_dir is not None:
        lines.append(f"wrote {Path(out_dir)}/")
    return "\n".join(lines)
