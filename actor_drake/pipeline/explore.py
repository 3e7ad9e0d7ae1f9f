"""The main job: explore an object by touch in simulation, reconstruct it, estimate its pose.

``run_explore`` builds the ACTOR diagram (:mod:`actor_drake.pipeline.diagram`), steps it
in a Simulator until the action budget is spent, and returns an
:class:`~actor_drake.pipeline.results.ExploreResult`; ``write_outputs`` writes the files
of the CLI contract.
"""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path
from typing import Callable

import numpy as np

from actor_drake.actions.types import Outcome
from actor_drake.errors import ActorError, ConfigError, EstimationError, PointCloudError
from actor_drake.metrics import adi, chamfer, hausdorff, nearest_distances, reconstruction_metrics
from actor_drake.pipeline.results import ActionRecord, ExploreConfig, ExploreResult
from actor_drake.files import write_text
from actor_drake.pointcloud import N_IN, sample_surface, write_ply

#: A rejected action (unreachable, colliding) costs no robot time; this many rejections
#: per budgeted action end the episode instead of looping.
MAX_ATTEMPTS_PER_ACTION = 3
#: Simulated time without a finished action after which the episode is stopped.
STALL_TIMEOUT_S = 60.0
#: Granularity of the Simulator's advances between checks.
POLL_S = 0.02


def scenario_for(config: ExploreConfig):
    """The scenario of an explore run: the default world with the configured object."""
    from actor_drake import objects
    from actor_drake.world.scenario import Scenario

    scenario = Scenario()
    scenario.robot = "ur5"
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
    return scenario


def _validate(config: ExploreConfig) -> None:
    from actor_drake.planning.planner import STRATEGIES

    if config.strategy not in STRATEGIES:
        raise ConfigError(f"unknown strategy {config.strategy!r}; choose one of {', '.join(STRATEGIES)}")
    if not (isinstance(config.actions, (int, np.integer)) and config.actions >= 1):
        raise ConfigError(f"the action budget must be a positive integer, got {config.actions!r}")
    if config.reconstruction not in ("actor", "gpis"):
        raise ConfigError(f"unknown reconstruction method {config.reconstruction!r}; choose actor or gpis")
    if config.grid_height_m is not None and not (np.isfinite(config.grid_height_m) and config.grid_height_m > 0):
        raise ConfigError(f"grid height must be a positive number of metres, got {config.grid_height_m!r}")


def _rotation_error_deg(R_a, R_b) -> float:
    cos = (np.trace(np.asarray(R_a).T @ np.asarray(R_b)) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


def estimate_poses(tactile_W, model_O, X_WO, reconstruction_W, truth_W, method: str,
                   category_estimate=None, X_WR=None, free_space=None, support_z_m=None) -> dict:
    """Instance-level (the true model, unit scale) and category-level (the reconstruction,
    with scale) pose estimates with their errors against the truth. The instance level
    starts from the global initialisation (no initial guess), scored against
    ``free_space`` (an :class:`~actor_drake.estimation.FreeSpace`) and resting its starts
    on the table at ``support_z_m`` when given.

    The category-level model carries no pose of its own (it is the reconstruction in its
    frame R), so its error is measured as the mean distance from the true surface to the
    nearest point of the placed model: the ADI of the paper when the model is the true
    surface itself."""
    from actor_drake.estimation import GlobalInitConfig
    from actor_drake.estimation.methods import estimate_pose

    R_true, t_true = X_WO[:3, :3], X_WO[:3, 3]
    pose = {"method": method,
            "true": {"rotation": R_true.tolist(), "translation": t_true.tolist(), "scale": [1.0, 1.0, 1.0]}}
    try:
        instance = estimate_pose(tactile_W, model_O, method, estimate_scale=False, initialization=GlobalInitConfig(),
                                 free_space=free_space, support_z_m=support_z_m)
        pose["instance"] = {**instance.to_dict(),
                            "adi": adi(model_O, R_true, t_true, instance.rotation, instance.translation),
                            "rotation_error_deg": _rotation_error_deg(R_true, instance.rotation),
                            "translation_error_m": float(np.linalg.norm(instance.translation - t_true))}
    except (EstimationError, PointCloudError) as error:
        pose["instance"] = {"error": str(error)}
    if category_estimate is not None and reconstruction_W is not None:
        model_R = reconstruction_W - X_WR[:3, 3]
        placed = category_estimate.transform(model_R)
        pose["category"] = {**category_estimate.to_dict(), "model_frame_X_WR": np.asarray(X_WR).tolist(),
                            "adi": float(nearest_distances(truth_W, placed).mean())}
    else:
        pose["category"] = {"error": "no reconstruction (too few tactile points)"}
    return pose


def run_explore(config: ExploreConfig, out_dir: str | Path | None = None,
                progress: Callable[[ActionRecord], None] | None = None,
                scenario=None, planner_base=None) -> ExploreResult:
    """Run one episode (see the module docstring); writes the outputs if ``out_dir``.

    ``scenario`` is the world (:class:`~actor_drake.world.scenario.Scenario`, e.g. from
    :func:`~actor_drake.pipeline.scenario.load_actor_scenario`); by default the default
    world with ``config.object`` on the table at the origin. ``planner_base`` (a
    :class:`~actor_drake.planning.planner.PlannerConfig`) sets what ``config`` does not
    name (NBT's candidates, grid, criterion); by default PlannerConfig's defaults."""
    from pydrake.systems.analysis import Simulator

    from actor_drake.pipeline.diagram import build_for_explore

    _validate(config)
    wall_start = time.perf_counter()
    if out_dir is not None:
        out_dir = prepare_out_dir(out_dir)
    scenario = scenario if scenario is not None else scenario_for(config)
    if config.reconstruction == "actor":
        from actor_drake.reconstruction.inference import load_model

        load_model(config.weights)  # fail now, not after the simulation, on missing weights
    meshcat = None
    if config.html and out_dir is not None:
        from pydrake.geometry import Meshcat

        meshcat = Meshcat()
    actor = build_for_explore(config, scenario, meshcat, planner_base)
    world = actor.world
    bounds = actor.stack.obstacle
    if meshcat is not None:
        from actor_drake.world.visualization import frame_camera

        frame_camera(meshcat, bounds.lower, bounds.upper)
    category = config.category or world.scene_object.category

    simulator = Simulator(actor.diagram)
    context = simulator.get_mutable_context()
    actor.stack.initialize(context)
    simulator.Initialize()
    if meshcat is not None:
        meshcat.StartRecording(frames_per_second=30.0, set_visualizations_while_recording=False)

    plant_context = world.plant.GetMyContextFromRoot(context)
    X_WO = world.X_WO(plant_context).GetAsMatrix4()
    model_O = sample_surface(world.scene_object.mesh, N_IN, seed=config.seed)
    truth_W = model_O @ X_WO[:3, :3].T + X_WO[:3, 3]

    cloud_context = actor.cloud.GetMyContextFromRoot(context)
    records: list[ActionRecord] = []
    executed = 0
    consumed = 0
    last_progress_time = 0.0
    last_result_wall = time.perf_counter()
    stage = {"simulation": 0.0, "reconstruction_metrics": 0.0}
    while executed < config.actions and consumed < MAX_ATTEMPTS_PER_ACTION * config.actions:
        t0 = time.perf_counter()
        actor.stack.advance(simulator, POLL_S)
        stage["simulation"] += time.perf_counter() - t0
        cloud = actor.cloud.cloud(cloud_context)
        if len(cloud.results) == consumed:
            if context.get_time() - last_progress_time > STALL_TIMEOUT_S:
                kept = f"; kept the {executed} finished actions in {out_dir}" if out_dir is not None else ""
                raise ActorError(f"no action finished in {STALL_TIMEOUT_S:.0f} s of simulated time "
                                 f"(after {executed} actions); the executor is stuck{kept}")
            continue
        last_progress_time = context.get_time()
        wall_now = time.perf_counter()
        for result in cloud.results[consumed:]:
            consumed += 1
            result = replace(result, wall_duration_s=wall_now - last_result_wall)
            last_result_wall = wall_now
            if result.outcome != Outcome.REJECTED:
                executed += 1
            num_points = sum(len(r.contact_points_W) for r in cloud.results[:consumed])
            record = ActionRecord(index=consumed - 1, result=result, num_points=num_points,
                                  end_time_s=context.get_time(),
                                  object_displacement_m=_moved_m(world.X_WO(plant_context).GetAsMatrix4(),
                                                                 model_O, truth_W))
            records.append(record)
        # Reconstruction metrics after this action (the paper infers from the 4th on).
        if executed >= config.reconstruct_from_action and len(cloud.points_W) > config.n_min_points:
            t0 = time.perf_counter()
            recon = _current_reconstruction(actor, simulator, cloud.points_W)
            if len(recon):
                records[-1].metrics = {"chamfer": chamfer(recon, truth_W), "hausdorff": hausdorff(recon, truth_W)}
            stage["reconstruction_metrics"] += time.perf_counter() - t0
        if out_dir is not None:
            write_progress(out_dir, config, category, records, cloud.points_W, cloud.normals_W)
        if progress is not None:
            progress(records[-1])

    cloud = actor.cloud.cloud(cloud_context)
    tactile_W, normals_W = cloud.points_W, cloud.normals_W
    reconstruction_W = _current_reconstruction(actor, simulator, tactile_W) if len(tactile_W) > config.n_min_points else None
    if reconstruction_W is not None and len(reconstruction_W) == 0:
        reconstruction_W = None

    result = ExploreResult(config=config, category=category, X_WO=X_WO, truth_points_W=truth_W,
                           model_points_O=model_O, tactile_points_W=tactile_W, tactile_normals_W=normals_W,
                           records=records, reconstruction_W=reconstruction_W,
                           sim_time_s=context.get_time(), object_bounds_W=(bounds.lower, bounds.upper))
    t0 = time.perf_counter()
    category_estimate, X_WR = None, None
    if reconstruction_W is not None:
        try:
            estimator_context = actor.estimator.GetMyContextFromRoot(context)
            category_estimate = actor.estimator.GetOutputPort("pose_estimate").Eval(estimator_context)
            X_WR = actor.reconstruction_frame.GetOutputPort("X_WR").Eval(
                actor.reconstruction_frame.GetMyContextFromRoot(context))
        except (EstimationError, PointCloudError):
            category_estimate = None
    from actor_drake.estimation import FreeSpace
    from actor_drake.pipeline.diagram import TABLE_TOP_Z_M

    grid = actor.planner.GetOutputPort("occupancy").Eval(actor.planner.GetMyContextFromRoot(context))
    result.pose = estimate_poses(tactile_W, model_O, X_WO, reconstruction_W, truth_W, config.pose_method,
                                 category_estimate, X_WR, free_space=FreeSpace.from_occupancy(grid),
                                 support_z_m=TABLE_TOP_Z_M) \
        if len(tactile_W) >= 3 else {
        "method": config.pose_method, "error": f"only {len(tactile_W)} tactile points"}
    result.stage_wall_s["pose_estimation"] = time.perf_counter() - t0

    metrics: dict = {}
    if reconstruction_W is not None:
        t0 = time.perf_counter()
        metrics.update(reconstruction_metrics(reconstruction_W, truth_W))
        try:
            from actor_drake.reconstruction.inference import surface_from_points

            result.surface = surface_from_points(reconstruction_W)
        except ActorError as error:
            metrics["surface_error"] = str(error)
        result.stage_wall_s["final_reconstruction"] = time.perf_counter() - t0
    for level in ("instance", "category"):
        if "adi" in result.pose.get(level, {}):
            metrics[f"adi_{level}"] = result.pose[level]["adi"]
    if "adi_category" in metrics:
        metrics["adi"] = metrics["adi_category"]
    elif "adi_instance" in metrics:
        metrics["adi"] = metrics["adi_instance"]
    result.stage_wall_s.update(stage)
    result.wall_time_s = time.perf_counter() - wall_start
    metrics.update({"num_actions": executed, "num_attempts": consumed, "num_tactile_points": int(len(tactile_W)),
                    "wall_time_s": result.wall_time_s, "sim_time_s": result.sim_time_s,
                    "real_time_factor": result.sim_time_s / max(stage["simulation"], 1e-9),
                    "stage_wall_s": dict(result.stage_wall_s)})
    result.metrics = metrics

    if out_dir is not None:
        write_outputs(result, out_dir, meshcat=meshcat)
    return result


def _current_reconstruction(actor, simulator, points_W: np.ndarray) -> np.ndarray:
    """The ReconstructionSystem's output for the cloud ``points_W``. The system updates on
    the step after the cloud changes, so if its output was made from an older cloud the
    Simulator is advanced two plant steps; empty if the cloud is still too small."""
    context = simulator.get_mutable_context()
    system = actor.reconstruction
    recon = system.GetOutputPort("reconstruction").Eval(system.GetMyContextFromRoot(context))
    source = system.GetOutputPort("source_points").Eval(system.GetMyContextFromRoot(context))
    if len(recon) == 0 or not np.array_equal(source, points_W):
        simulator.AdvanceTo(context.get_time() + 2 * actor.world.plant.time_step())
        recon = system.GetOutputPort("reconstruction").Eval(system.GetMyContextFromRoot(context))
    return np.asarray(recon)


def _moved_m(X_WO_now: np.ndarray, model_O: np.ndarray, start_W: np.ndarray) -> float:
    """The largest distance of a surface sample ``model_O`` from where it was (``start_W``)."""
    now_W = model_O @ X_WO_now[:3, :3].T + X_WO_now[:3, 3]
    return float(np.linalg.norm(now_W - start_W, axis=1).max())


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
        actions.append(entry)
    return {"object": config.object, "category": category, "strategy": config.strategy,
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
                                                     "strategy": result.config.strategy, **result.metrics}, indent=1))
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
    lines = [f"{result.config.object} ({result.category}), {result.config.strategy}: "
             f"{m['num_actions']} actions, {m['num_tactile_points']} tactile points, "
             f"simulated {m['sim_time_s']:.1f} s in {m['wall_time_s']:.1f} s wall"]
    if "chamfer" in m:
        lines.append(f"reconstruction: CD {m['chamfer'] * 1e3:.2f} mm, HD {m['hausdorff'] * 1e3:.2f} mm, "
                     f"EMD {m['emd'] * 1e3:.2f} mm")
    else:
        lines.append("reconstruction: none (too few tactile points)")
    for level in ("instance", "category"):
        if f"adi_{level}" in m:
            lines.append(f"pose ({level}-level, {result.config.pose_method}): ADI {m[f'adi_{level}'] * 1e3:.2f} mm")
    if out_dir is not None:
        lines.append(f"wrote {Path(out_dir)}/")
    return "\n".join(lines)
