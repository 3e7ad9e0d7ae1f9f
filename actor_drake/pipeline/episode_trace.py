"""What a simulated episode leaves for its analysis, so that the analysis can run again
without the simulation.

The simulation (robot, physics, planner, executor, tactile cloud) never reads the
reconstruction or the pose estimates: they are sinks of the diagram. So an episode's
:class:`~actor_drake.pipeline.results.ExploreResult` without its reconstructions is the same
whatever the network, its weights or the pose methods, and the evaluation's experiments can be
computed again from it: :func:`replayed_result` recomputes what the run loop measured of the
reconstruction after each action, and the final reconstruction, as the diagram would.

A trace is kept with the code it came from: :func:`simulation_key` names the episode's
settings that reach the simulation and a digest of every source file and model the
simulation runs (:func:`simulation_digest`: the package without its reconstruction, pose
estimation, command-line and evaluation modules; ``models/`` without the network's weights;
Drake's and NumPy's versions). Any change there, even a refactor, makes a stored trace stale,
and the episode is simulated again.
"""

from __future__ import annotations

import functools
import hashlib
import pickle
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from actor_drake.pipeline.config import ExploreConfig
from actor_drake.pipeline.results import ExploreResult
from actor_drake.world.ur5 import MODELS_DIR

PACKAGE_DIR = Path(__file__).resolve().parents[1]

#: What the simulation never runs: reconstruction and pose estimation (sinks of the diagram),
#: the command line, and the evaluation's own analysis, tables and replays.
OUTSIDE_SIMULATION = ("reconstruction/", "estimation/", "cli/", "pipeline/evaluate.py", "pipeline/evaluation_",
                      "pipeline/episode_trace.py", "pipeline/replay.py")
#: Explore settings that reach the analysis only (the diagram's sinks and the replay file).
ANALYSIS_SETTINGS = ("reconstruction", "estimator", "html")

#: The trace file's format (a pickle of the key and the result; read only by this version).
TRACE_FORMAT = "actor-drake-episode-trace/1"


@functools.lru_cache(maxsize=1)
def simulation_digest() -> str:
    """A digest of the code and models that an episode's simulation runs (see the module)."""
    from importlib import metadata

    digest = hashlib.sha256()
    sources = sorted(p for p in PACKAGE_DIR.rglob("*.py")
                     if not p.relative_to(PACKAGE_DIR).as_posix().startswith(OUTSIDE_SIMULATION))
    models = sorted(p for p in MODELS_DIR.rglob("*")
                    if p.is_file() and "reconstruction" not in p.relative_to(MODELS_DIR).parts)
    for path in sources + models:
        digest.update(path.relative_to(PACKAGE_DIR.parent).as_posix().encode())
        digest.update(hashlib.sha256(path.read_bytes()).digest())
    digest.update(f"drake {metadata.version('drake')}; numpy {np.__version__}".encode())
    return digest.hexdigest()[:20]


def simulation_key(episode: ExploreConfig) -> dict:
    """What an episode's simulation depends on: its settings less :data:`ANALYSIS_SETTINGS`,
    and :func:`simulation_digest`."""
    settings = {name: value for name, value in asdict(episode).items() if name not in ANALYSIS_SETTINGS}
    return {"format": TRACE_FORMAT, "episode": settings, "simulation": simulation_digest()}


def trace_of(result: ExploreResult) -> ExploreResult:
    """``result`` without what the analysis computes (the records' reconstruction metrics,
    the final reconstruction, its surface, the category-level pose and the metrics): the
    simulation's part, to keep beside the episode's rows. The instance-level pose (the known
    model on the tactile cloud: no reconstruction in it) stays, for a re-analysis under the
    same estimator settings."""
    records = [replace(record, metrics=None) for record in result.records]
    pose = None if result.pose is None else {k: v for k, v in result.pose.items() if k != "category"}
    return replace(result, records=records, reconstruction_W=None, surface=None, pose=pose, metrics={})


def replayed_result(trace: ExploreResult, episode: ExploreConfig) -> ExploreResult:
    """The traced episode with the reconstructions recomputed for ``episode``'s analysis
    settings, as the run loop measures them (after each poll, on the cloud of its actions, by
    the run loop's own :func:`~actor_drake.pipeline.explore.poll_metrics`) and as the
    diagram's final reconstruction is (:func:`~actor_drake.reconstruction.system.reconstruct_cloud`)."""
    from actor_drake.actions.types import Outcome
    from actor_drake.pipeline.diagram import reconstruction_system_config
    from actor_drake.pipeline.explore import poll_metrics
    from actor_drake.reconstruction.system import reconstruct_cloud

    system = reconstruction_system_config(episode)
    points_W = np.asarray(trace.tactile_points_W, dtype=np.float64).reshape(-1, 3)
    executed, records = 0, []
    for record in trace.records:
        executed += record.result.outcome != Outcome.REJECTED
        metrics = None
        if record.end_of_poll:  # the run loop measured after the last result of each poll only
            metrics = poll_metrics(episode, executed=executed, num_points=record.num_points,
                                   reconstruction_W=lambda: reconstruct_cloud(points_W[:record.num_points], system),
                                   truth_W=trace.truth_points_W)
        records.append(replace(record, metrics=metrics))
    final = reconstruct_cloud(points_W, system)
    # The traced instance pose holds for the same estimator settings only.
    pose = trace.pose if trace.pose is not None and trace.config.estimator == episode.estimator else None
    return replace(trace, config=episode, records=records, reconstruction_W=final if len(final) else None, pose=pose)


def write_trace(path: Path, episode: ExploreConfig, trace: ExploreResult) -> None:
    """Write ``trace`` with its :func:`simulation_key` (atomically)."""
    from actor_drake.files import write_bytes

    write_bytes(path, pickle.dumps({"key": simulation_key(episode), "trace": trace}))


def read_trace(path: Path, episode: ExploreConfig) -> ExploreResult | None:
    """The trace at ``path`` if it was simulated under ``episode``'s :func:`simulation_key`,
    else None (no file, an unreadable one, other settings, other simulation code)."""
    try:
        data = pickle.loads(Path(path).read_bytes())
    except Exception:  # noqa: BLE001 (missing, truncated, or pickled by classes that changed)
        return None
    if not isinstance(data, dict) or data.get("key") != simulation_key(episode):
        return None
    return data.get("trace")


__all__ = ["ANALYSIS_SETTINGS", "OUTSIDE_SIMULATION", "read_trace", "replayed_result", "simulation_digest",
           "simulation_key", "trace_of", "write_trace"]
