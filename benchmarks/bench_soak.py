"""Soak: many short seeded explore episodes on random test objects and strategies, looking
for what a long sweep would trip over. Reports NaNs found, exceptions, objects moved more
than 5 mm, rejected actions and their reasons, stalls, and whether the same seed gives the
same result (the first ``--repeats`` episodes are run a second time and compared).

    .venv/bin/python -m benchmarks soak                        # 100 episodes of 3 actions
    .venv/bin/python -m benchmarks soak --episodes 6 --actions 2 --repeats 1

Each finished episode is one JSON line in ``--out`` (default runs/soak/episodes.jsonl),
flushed and fsynced as it ends, so an interrupted soak keeps what it finished; running the
same command again resumes it (episodes already in the file with the same settings are not
run again; ``--fresh`` starts over). Episode ``i`` draws its object and strategy from a
generator seeded by ``(--seed, i)`` and explores with seed ``i``.

A stall is an episode that raised the explore job's "executor is stuck" error, ran past
``--timeout-s`` of wall time, or ended with fewer executed actions than asked (every
attempt rejected). Displacement is the largest motion of the object's bounding-box corners
from their start, sampled after every action and at the end.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import signal
import time
from collections import Counter
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

MOVED_LIMIT_M = 0.005


@dataclass(frozen=True)
class SoakSettings:
    episodes: int = 100
    actions: int = 3
    seed: int = 0
    repeats: int = 3
    timeout_s: float = 600.0


class EpisodeTimeout(Exception):
    """An episode ran past its wall-time limit."""


def plan(settings: SoakSettings) -> list[dict]:
    """Object, strategy and seed of every episode (independent of which ones already ran)."""
    from actor_drake.objects import TEST_OBJECTS
    from actor_drake.names import STRATEGIES

    names = sorted(TEST_OBJECTS)
    episodes = []
    for index in range(settings.episodes):
        rng = np.random.default_rng([settings.seed, index])
        episodes.append({"index": index, "object": names[int(rng.integers(len(names)))],
                         "strategy": STRATEGIES[int(rng.integers(len(STRATEGIES)))], "seed": index})
    return episodes


@contextmanager
def _wall_limit(seconds: float):
    """Raise EpisodeTimeout in this (main) thread after ``seconds`` of wall time."""
    def expire(signum, frame):
        raise EpisodeTimeout(f"no result after {seconds:.0f} s of wall time")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)


class _ObjectWatch:
    """Captures the explore diagram's world and context (through ``build_for_explore`` and
    the action stack's ``initialize``) to measure how far the object moves."""

    def __init__(self):
        self.world = self.context = self.corners_O = self.corners_W = None
        self.max_displacement_m = 0.0
        #: Displacement after each action (mm), to find the action that moved the object.
        self.after_action_mm: list[float] = []

    @contextmanager
    def installed(self):
        import actor_drake.pipeline.diagram as diagram

        build = diagram.build_for_explore

        def watched_build(*args, **kwargs):
            actor = build(*args, **kwargs)
            initialize = actor.stack.initialize

            def watched_initialize(root_context):
                initialize(root_context)
                self.world, self.context = actor.world, root_context
                low, high = actor.world.scene_object.mesh.bounds
                self.corners_O = np.array([[x, y, z] for x in (low[0], high[0]) for y in (low[1], high[1])
                                           for z in (low[2], high[2])])
                self.corners_W = self._corners_now()

            actor.stack.initialize = watched_initialize
            return actor

        diagram.build_for_explore = watched_build
        try:
            yield self
        finally:
            diagram.build_for_explore = build

    def _corners_now(self) -> np.ndarray:
        X_WO = self.world.X_WO(self.world.plant.GetMyContextFromRoot(self.context))
        return self.corners_O @ X_WO.rotation().matrix().T + X_WO.translation()

    def sample(self) -> float | None:
        if self.corners_W is None:
            return None
        moved = float(np.linalg.norm(self._corners_now() - self.corners_W, axis=1).max())
        self.max_displacement_m = max(self.max_displacement_m, moved)
        return moved


def _non_finite(result) -> list[str]:
    """Names of the result's arrays and numbers that hold NaN or infinity."""
    found = []
    arrays = {"tactile_points": result.tactile_points_W, "tactile_normals": result.tactile_normals_W,
              "reconstruction": result.reconstruction_W}
    for name, value in arrays.items():
        if value is not None and not np.all(np.isfinite(np.asarray(value, dtype=float))):
            found.append(name)

    def walk(prefix, value):
        if isinstance(value, dict):
            for key, item in value.items():
                walk(f"{prefix}.{key}", item)
        elif isinstance(value, (list, tuple)):
            for item in value:
                walk(prefix, item)
        elif isinstance(value, (float, np.floating)) and not np.isfinite(value):
            found.append(prefix)

    walk("pose", result.pose or {})
    walk("metrics", result.metrics)
    for record in result.records:
        walk(f"action {record.index} metrics", record.metrics or {})
    return sorted(set(found))


def _digest(result) -> str:
    """What must not change between two runs of the same seed."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(result.tactile_points_W, dtype=float).tobytes())
    for record in result.records:
        h.update(f"{record.result.outcome.value}|{record.result.reason}|{record.num_points}".encode())
    if result.reconstruction_W is not None:
        h.update(np.ascontiguousarray(result.reconstruction_W, dtype=float).tobytes())
    return h.hexdigest()[:16]


def reason_key(reason: str) -> str:
    """A rejection reason with its numbers blanked, so that like reasons count together."""
    return re.sub(r"-?\d+(\.\d+)?", "#", reason).strip()[:90] or "(no reason given)"


def run_one(item: dict, settings: SoakSettings) -> dict:
    """One episode as a JSON-ready record."""
    from actor_drake.actions.types import Outcome
    from actor_drake.pipeline.explore import run_explore
    from actor_drake.pipeline.config import explore_config

    record = {**item, "settings": asdict(settings), "executed": 0, "attempts": 0, "rejected": [],
              "max_displacement_mm": None, "non_finite": [], "exception": "", "stall": "", "digest": "",
              "final_chamfer_mm": None}
    config = explore_config(object=item["object"], strategy=item["strategy"], actions=settings.actions,
                            seed=item["seed"], html=False)
    watch = _ObjectWatch()
    start = time.perf_counter()
    result = None
    try:
        with watch.installed(), _wall_limit(settings.timeout_s):
            result = run_explore(config, out_dir=None,
                                 progress=lambda _: watch.after_action_mm.append(round(1e3 * watch.sample(), 3)))
            watch.sample()
    except EpisodeTimeout as error:
        record["stall"] = str(error)
    except Exception as error:  # every failure is a finding, not the end of the soak
        text = f"{type(error).__name__}: {error}".splitlines()[0]
        record["exception"] = text
        if "stuck" in text:
            record["stall"] = text
    record["wall_s"] = round(time.perf_counter() - start, 2)
    if watch.corners_W is not None:
        record["max_displacement_mm"] = round(1e3 * watch.max_displacement_m, 3)
        record["displacement_after_action_mm"] = watch.after_action_mm
    if result is not None:
        record["executed"] = sum(r.result.outcome != Outcome.REJECTED for r in result.records)
        record["attempts"] = len(result.records)
        record["rejected"] = [r.result.reason for r in result.records if r.result.outcome == Outcome.REJECTED]
        record["non_finite"] = _non_finite(result)
        record["digest"] = _digest(result)
        chamfer = result.metrics.get("chamfer")
        record["final_chamfer_mm"] = None if chamfer is None else round(1e3 * chamfer, 3)
        if record["executed"] < settings.actions and not record["stall"]:
            record["stall"] = f"{record['executed']} of {settings.actions} actions executed ({record['attempts']} attempts)"
    return record


def _append(path: Path, record: dict) -> None:
    with open(path, "a") as stream:
        stream.write(json.dumps(record) + "\n")
        stream.flush()
        os.fsync(stream.fileno())


def _read(path: Path, settings: SoakSettings) -> list[dict]:
    """Complete records of these settings already in ``path`` (a torn last line is skipped)."""
    if not path.exists():
        return []
    records = []
    for line in path.read_text().splitlines():
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            continue
        if record.get("settings") == asdict(settings):
            records.append(record)
    return records


def summarise(records: list[dict], settings: SoakSettings) -> list[str]:
    episodes = [r for r in records if "repeat_of" not in r]
    repeats = [r for r in records if "repeat_of" in r]
    first = {r["index"]: r for r in episodes}
    same = [r for r in repeats if r["index"] in first and r["digest"] and r["digest"] == first[r["index"]]["digest"]]
    moved = [r for r in episodes if (r["max_displacement_mm"] or 0.0) > 1e3 * MOVED_LIMIT_M]
    rejected = Counter(reason_key(reason) for r in episodes for reason in r["rejected"])
    largest = max((r["max_displacement_mm"] or 0.0 for r in episodes), default=0.0)
    rows = [("episodes finished", f"{len(episodes)} of {settings.episodes}"),
            ("exceptions", str(sum(bool(r["exception"]) for r in episodes))),
            ("stalls", str(sum(bool(r["stall"]) for r in episodes))),
            ("episodes with NaN/inf", str(sum(bool(r["non_finite"]) for r in episodes))),
            (f"objects moved > {1e3 * MOVED_LIMIT_M:.0f} mm", f"{len(moved)} (largest {largest:.2f} mm)"),
            ("actions executed / attempted", f"{sum(r['executed'] for r in episodes)} / "
                                             f"{sum(r['attempts'] for r in episodes)}"),
            ("rejected actions", str(sum(rejected.values()))),
            ("same seed, same result", f"{len(same)} of {len(repeats)} repeated"),
            ("wall time per episode", f"{np.mean([r['wall_s'] for r in episodes]):.1f} s mean, "
                                      f"{max((r['wall_s'] for r in episodes), default=0):.1f} s max")
            if episodes else ("wall time per episode", "-")]
    width = max(len(name) for name, _ in rows)
    lines = [f"soak: {settings.episodes} episodes x {settings.actions} actions, seed {settings.seed}, "
             f"random test objects and strategies"]
    lines += [f"  {name:<{width}}  {value}" for name, value in rows]
    if rejected:
        lines.append("rejected-action reasons (count):")
        lines += [f"  {count:4d}  {reason}" for reason, count in rejected.most_common()]
    for kind in ("exception", "stall"):
        listed = [r for r in episodes if r[kind]]
        if listed:
            lines.append(f"{kind}s:")
            lines += [f"  #{r['index']} {r['object']} {r['strategy']} seed {r['seed']}: {r[kind]}" for r in listed]
    for r in moved:
        lines.append(f"  moved: #{r['index']} {r['object']} {r['strategy']} seed {r['seed']}: "
                     f"{r['max_displacement_mm']:.2f} mm")
    for r in episodes:
        if r["non_finite"]:
            lines.append(f"  NaN/inf: #{r['index']} {r['object']} {r['strategy']}: {', '.join(r['non_finite'])}")
    for r in repeats:
        if r not in same:
            lines.append(f"  NOT repeatable: #{r['index']} {r['object']} {r['strategy']} seed {r['seed']} "
                         f"({first.get(r['index'], {}).get('digest')} then {r['digest']})")
    return lines


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(prog="python -m benchmarks soak", description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=SoakSettings.episodes, metavar="N")
    parser.add_argument("--actions", type=int, default=SoakSettings.actions, metavar="K",
                        help="executed actions per episode")
    parser.add_argument("--seed", type=int, default=SoakSettings.seed, help="seed of the episode draws")
    parser.add_argument("--repeats", type=int, default=SoakSettings.repeats, metavar="R",
                        help="episodes run a second time to compare (default 3)")
    parser.add_argument("--timeout-s", type=float, default=SoakSettings.timeout_s,
                        help="wall-time limit of one episode (default 600)")
    parser.add_argument("--out", default="runs/soak/episodes.jsonl", help="JSONL file of finished episodes")
    parser.add_argument("--fresh", action="store_true", help="discard the episodes already in --out")
    args = parser.parse_args([] if argv is None and __name__ != "__main__" else argv)
    if args.episodes < 1 or args.actions < 1 or not 0 <= args.repeats <= args.episodes or args.seed < 0 \
            or not args.timeout_s > 0:
        parser.error("need --episodes >= 1, --actions >= 1, 0 <= --repeats <= --episodes, --seed >= 0, "
                     "--timeout-s > 0")
    settings = SoakSettings(args.episodes, args.actions, args.seed, args.repeats, args.timeout_s)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if args.fresh and out.exists():
        out.unlink()
    records = _read(out, settings)
    done = {(r["index"], "repeat_of" in r) for r in records}
    if records:
        print(f"resuming {out}: {len(records)} episodes already done", flush=True)
    # Import and load everything an episode needs now, so that a wall-time limit never
    # lands inside a first import (which would leave the module half-initialised).
    import actor_drake.pipeline.explore  # noqa: F401
    from actor_drake.reconstruction.inference import load_model

    load_model()
    todo = [(item, False) for item in plan(settings)] + [(item, True) for item in plan(settings)[:settings.repeats]]
    start = time.perf_counter()
    try:
        for item, repeat in todo:
            if (item["index"], repeat) in done:
                continue
            record = run_one(item, settings)
            if repeat:
                record["repeat_of"] = item["index"]
            _append(out, record)
            records.append(record)
            flags = [name for name in ("exception", "stall") if record[name]] + \
                (["NaN"] if record["non_finite"] else []) + \
                (["moved"] if (record["max_displacement_mm"] or 0) > 1e3 * MOVED_LIMIT_M else [])
            print(f"[{len(records)}/{len(todo)}] {'repeat ' if repeat else ''}#{item['index']} {item['object']} "
                  f"{item['strategy']} seed {item['seed']}: {record['executed']}/{record['attempts']} executed, "
                  f"moved {record['max_displacement_mm']} mm, {record['wall_s']:.0f} s"
                  f"{'  ' + ', '.join(flags) if flags else ''}", flush=True)
    except KeyboardInterrupt:
        print(f"interrupted: {len(records)} episodes kept in {out}; run the same command to resume", flush=True)
    print("\n".join(summarise(records, settings)))
    print(f"({time.perf_counter() - start:.0f} s of wall time this run; episodes in {out})")
    return records


if __name__ == "__main__":
    main()
