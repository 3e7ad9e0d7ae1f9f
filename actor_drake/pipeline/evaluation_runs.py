"""Where the evaluation's episodes run, and what is kept of them.

- Backends (:data:`BACKENDS`): ``pool``, worker processes on this machine (the default, with
  one worker this process itself); ``ray``, tasks on Ray (``pip install actor-drake[ray]``):
  a local Ray on this machine's cores, or, with an address, a running cluster (``ray start
  --head`` on one machine, ``ray start --address HEAD:6379`` on the others, each with
  actor-drake installed). The same seeds give the same numbers on every backend: an
  episode's draws come from its own seeds (see :mod:`actor_drake.pipeline.evaluate`) and
  every worker runs one thread.
- :class:`EpisodeStore`: every finished episode is written to ``<out>/episodes/`` as soon as
  it arrives (atomically, by the process that started the run, so cluster workers need no
  shared disk): its rows (``.json``) and its simulation (``.trace.pickle``, see
  :mod:`actor_drake.pipeline.episode_trace`). A run with the same ``out`` reuses the episodes
  whose settings match, analyses again from its trace an episode whose simulation still
  matches, and runs the others, failed ones included; an interrupted run loses only the
  episodes in flight.
- A failed episode (an exception in its task, or a worker that died) is recorded with its
  error and the others go on.
- :class:`Progress`: one line per finished episode and a bar (episodes done, failures, ETA).
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Callable

from actor_drake.errors import ConfigError
from actor_drake.pipeline.evaluation_rows import EpisodeOutcome, failed_outcome

BACKENDS = ("pool", "ray")

#: What a worker runs one thread of (the workers share the cores).
ONE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


def limit_threads() -> None:
    """Worker initialiser: one BLAS / torch thread per process."""
    os.environ.update(ONE_THREAD_ENV)


# --- the files of finished episodes -------------------------------------------------------------

def _json_default(value):
    import numpy as np

    if isinstance(value, (np.integer, np.floating, np.bool_)):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


class EpisodeStore:
    """Finished episodes of an evaluation, one JSON file each under ``out_dir/episodes``."""

    def __init__(self, out_dir: str | Path, config):
        self.directory = Path(out_dir) / "episodes"
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise ConfigError(f"--out {out_dir}: cannot create {self.directory} "
                              f"({error.strerror or error})") from None
        self._settings = episode_settings(config)
        self._default_settings = episode_settings(type(config)())

    def path(self, episode) -> Path:
        from actor_drake.planning.strategy_plugins import strategy_label

        # A plug-in's spec holds slashes and colons: its label names the file.
        return self.directory / f"{strategy_label(episode.planner.strategy)}-{episode.object}-seed{episode.seed}.json"

    def trace_path(self, episode) -> Path:
        return self.path(episode).with_suffix(".trace.pickle")

    def _key(self, episode) -> dict:
        from actor_drake import __version__

        return _resolved({"episode": asdict(episode), "analysis": self._settings, "version": __version__})

    def load(self, episode):
        """The stored outcome of ``episode`` if it finished under the same settings, else None.
        A setting missing from the stored key counts as at its current default, so adding a
        setting (default: the behaviour before it) keeps the stored episodes; a setting left
        to the library (None) counts as what the library did (see :func:`_resolved`)."""
        path = self.path(episode)
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError):
            return None
        defaults = _resolved({"episode": asdict(type(episode)()), "analysis": self._default_settings})
        if not isinstance(data.get("key"), dict) or (
                _without_defaults(_stored_key(data["key"]), defaults) != _without_defaults(self._key(episode), defaults)):
            return None
        outcome = EpisodeOutcome.from_dict(data["outcome"])
        return None if outcome.failed else outcome

    def load_trace(self, episode):
        """The stored simulation of ``episode`` if its code and settings are this run's
        (:func:`~actor_drake.pipeline.episode_trace.read_trace`), else None."""
        from actor_drake.pipeline.episode_trace import read_trace

        return read_trace(self.trace_path(episode), episode)

    def save(self, episode, outcome) -> Path:
        """Write the outcome's rows and, when it carries one, its trace."""
        if outcome.trace is not None and not outcome.failed:
            from actor_drake.pipeline.episode_trace import write_trace

            write_trace(self.trace_path(episode), episode, outcome.trace)
        path = self.path(episode)
        temporary = path.with_name(f".{path.name}.tmp")
        temporary.write_text(json.dumps({"key": self._key(episode), "outcome": outcome.to_dict()},
                                        default=_json_default))
        temporary.replace(path)
        return path


def _as_json(value):
    return json.loads(json.dumps(value, default=_json_default))


def _resolved(key: dict) -> dict:
    """``key`` as JSON with the network's canonicalisation left to the library (None) set to
    the library's default, in the analysis and the episode's reconstruction settings: the
    same episodes as the setting given explicitly (``--canonical-aspect``). The version in a
    key keeps this exact: a stored None is read with the default of the version that ran it."""
    from actor_drake.reconstruction.inference import CANONICAL_ASPECT

    key = _as_json(key)
    episode = key.get("episode")
    sections = [key.get("analysis"), episode.get("reconstruction") if isinstance(episode, dict) else None]
    for section in sections:
        if isinstance(section, dict) and "canonical_aspect" in section and section["canonical_aspect"] is None:
            section["canonical_aspect"] = CANONICAL_ASPECT
    return key


#: Settings that keys written before the evaluation held an explore template list under
#: ``analysis``; they are the template's now, which the key's ``episode`` holds.
TEMPLATE_ANALYSIS_SETTINGS = ("actions", "reconstruct_from_action", "weights", "canonical_aspect", "yaw_hypotheses",
                              "contact")


#: Planner settings whose default changed since keys were first written, with the value a key
#: written before the setting existed ran with (a missing setting otherwise counts as at its
#: current default): NBT's gain correction, its top probe and its body-blocking prediction did
#: not exist, so those episodes ran the paper's rule, its random start and its sensor model
#: (body_blocking is off by default again; the entry keeps old keys right if it is turned on).
PLANNER_SETTINGS_BEFORE = {"gain_calibration": {"by_region": False, "by_kind": False}, "top_probe": False,
                           "body_blocking": False}


def _stored_key(key: dict) -> dict:
    """A stored key as this version compares it (:func:`_resolved`), its analysis less
    :data:`TEMPLATE_ANALYSIS_SETTINGS` (the same values are in its episode), its planner
    given :data:`PLANNER_SETTINGS_BEFORE` where it predates them."""
    key = _resolved(key)
    if isinstance(key.get("analysis"), dict):
        key["analysis"] = {k: v for k, v in key["analysis"].items() if k not in TEMPLATE_ANALYSIS_SETTINGS}
    planner = key.get("episode", {}).get("planner") if isinstance(key.get("episode"), dict) else None
    if isinstance(planner, dict):
        for name, value in PLANNER_SETTINGS_BEFORE.items():
            planner.setdefault(name, value)
    return key


def _without_defaults(values: dict, defaults: dict) -> dict:
    """``values`` without the entries equal to ``defaults``' (nested dicts compared entry by entry)."""
    kept = {}
    for name, value in values.items():
        default = defaults.get(name, _MISSING)
        if isinstance(value, dict) and isinstance(default, dict):
            value = _without_defaults(value, default)
            if value:
                kept[name] = value
        elif value != default:
            kept[name] = value
    return kept


_MISSING = object()


def episode_settings(config) -> dict:
    """The evaluation's own settings that change an episode's numbers (not which episodes
    run, nor where; the explore template's are in each episode's config)."""
    skip = {"objects", "seeds", "strategies", "workers", "quick", "explore"}
    return {k: v for k, v in _as_json(asdict(config)).items() if k not in skip}


# --- progress ---------------------------------------------------------------------------------

class Progress:
    """Lines through ``printer`` and, if ``bar``, a tqdm bar on stderr with the episodes done
    (of ``total``, ``reused`` of them from an earlier run), the failures and the ETA."""

    def __init__(self, total: int, reused: int, printer: Callable[[str], None] | None, bar: bool):
        self.total, self.done, self.failures = total, reused, 0
        self._reused = reused
        self._printer = printer
        self._start = time.perf_counter()
        self._bar = None
        if bar:
            from tqdm import tqdm

            self._bar = tqdm(total=total, initial=reused, unit="episode", file=sys.stderr, dynamic_ncols=True,
                             desc="evaluate", smoothing=0.0)
            self._bar.set_postfix(failed=0)

    def line(self, text: str) -> None:
        if self._printer is None:
            return
        if self._bar is not None:
            self._bar.write(text, file=sys.stdout)
        else:
            self._printer(text)

    def finished(self, text: str, failed: bool) -> None:
        self.done += 1
        self.failures += int(failed)
        elapsed = time.perf_counter() - self._start
        ran = self.done - self._reused
        left = elapsed / ran * (self.total - self.done) if ran else 0.0
        self.line(f"[{self.done}/{self.total}] {text}  (elapsed {elapsed / 60:.1f} min, ~{left / 60:.1f} min left"
                  f"{f', {self.failures} failed' if self.failures else ''})")
        if self._bar is not None:
            self._bar.set_postfix(failed=self.failures)
            self._bar.update(1)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


# --- backends ---------------------------------------------------------------------------------

def run_tasks(jobs: list[tuple[int, object]], config, task, *, backend: str, workers: int,
              ray_address: str | None, on_done: Callable[[int, object], None]) -> None:
    """Run ``task(episode, config)`` for every ``(index, episode)`` of ``jobs`` and call
    ``on_done(index, outcome)`` as each finishes (in this process, in any order)."""
    if backend not in BACKENDS:
        raise ConfigError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    if backend == "ray":
        _run_on_ray(jobs, config, task, workers, ray_address, on_done)
    elif workers == 1:
        for index, episode in jobs:
            on_done(index, _guarded(task, episode, config))
    else:
        _run_in_pool(jobs, config, task, workers, on_done)


def _guarded(task, episode, config):
    start = time.perf_counter()
    try:
        return task(episode, config)
    except Exception as error:  # noqa: BLE001 (the task's own failure is the episode's result)
        return failed_outcome(episode, error, time.perf_counter() - start)


def _run_in_pool(jobs, config, task, workers, on_done) -> None:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=limit_threads) as pool:
        futures = {pool.submit(task, episode, config): (index, episode) for index, episode in jobs}
        for future in as_completed(futures):
            index, episode = futures[future]
            try:
                outcome = future.result()
            except Exception as error:  # noqa: BLE001 (a worker that died, or an unpicklable result)
                outcome = failed_outcome(episode, error)
            on_done(index, outcome)


def _ray_task(task, episode, config):
    limit_threads()
    return task(episode, config)


def _run_on_ray(jobs, config, task, workers, ray_address, on_done) -> None:
    try:
        import ray
    except ImportError:
        raise ConfigError("the ray backend needs Ray: pip install 'actor-drake[ray]'") from None
    started = not ray.is_initialized()
    if started:
        options = {"include_dashboard": False, "log_to_driver": False,
                   "runtime_env": {"env_vars": dict(ONE_THREAD_ENV)}}
        try:
            if ray_address:
                ray.init(address=ray_address, **options)
            else:
                ray.init(num_cpus=workers, **options)
        except (ConnectionError, RuntimeError, ValueError) as error:
            where = f"the Ray cluster at {ray_address}" if ray_address else "a local Ray"
            raise ConfigError(f"cannot start or join {where}: {str(error).splitlines()[0]}") from None
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(_ray_task)
        pending = {remote.remote(task, episode, config): (index, episode) for index, episode in jobs}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                index, episode = pending.pop(ref)
                try:
                    outcome = ray.get(ref)
                except Exception as error:  # noqa: BLE001 (a task that raised, or a worker that died)
                    cause = getattr(error, "cause", None)
                    outcome = failed_outcome(episode, cause if isinstance(cause, BaseException) else error)
                on_done(index, outcome)
    finally:
        if started:
            ray.shutdown()
