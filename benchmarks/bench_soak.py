"""Soak: many short seeded explore episodes on random test objects, strategies and settings
(pose method, reconstruction method with its first action and fewest points, the network's
canonical aspect, random patches with or without replacement, the object's place and yaw on
the table), looking for what a long sweep would trip over.
Reports the episodes by class (clean; refused before the simulation; no action executed;
stalled; another exception; NaN found; object moved more than 5 mm), rejected actions and
their reasons, the data the episodes kept (actions, tactile points, reconstructions, pose
estimates), and whether the same seed gives the same result (the first ``--repeats``
episodes are run a second time and compared).

    .venv/bin/python -m benchmarks soak                        # 100 episodes of 3 actions
    .venv/bin/python -m benchmarks soak --episodes 6 --actions 2 --repeats 1

Each finished episode is one JSON line in ``--out`` (default runs/soak/episodes.jsonl),
flushed and fsynced as it ends, so an interrupted soak keeps what it finished; running the
same command again resumes it (episodes already in the file with the same settings are not
run again; ``--fresh`` starts over). Episode ``i`` draws its object and strategy from a
generator seeded by ``(--seed, i)`` and explores with seed ``i``; its settings are drawn
from the same generator.

A stall is an episode that raised the explore job's "executor is stuck" error, ran past
``--timeout-s`` of wall time (whatever the error the alarm left, if it landed inside a
Drake call), or ended with fewer executed actions than asked. An episode whose every
attempt was rejected ends in the explore job's EpisodeError ("no action"); one refused by
its pre-check (object out of reach, too tall) in a ConfigError ("refused"). Displacement is the largest motion of the object's bounding-box corners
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
    #: Version of the episode draws (2: settings and placement drawn too), so that a file
    #: of an older soak is not resumed as if it held these episodes.
    plan_version: int = 2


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
                         "strategy": STRATEGIES[int(rng.integers(len(STRATEGIES)))], "seed": index,
                         **draw_settings(rng, settings.actions)})
    return episodes


#: Placement of the object: up to this far from the origin (well inside the arm's reach).
PLACEMENT_RADIUS_M = 0.05
#: Fewest tactile points before the reconstruction runs (the paper's 20; the network takes 10).
N_MIN_POINTS = (10, 15, 20)


def draw_settings(rng: np.random.Generator, actions: int) -> dict:
    """An episode's explore settings (by their flat names) and the object's placement."""
    from actor_drake.names import POSE_METHODS, RECONSTRUCTION_METHODS

    reconstruction = RECONSTRUCTION_METHODS[int(rng.integers(len(RECONSTRUCTION_METHODS)))]
    radius, angle = PLACEMENT_RADIUS_M * np.sqrt(rng.random()), 2.0 * np.pi * rng.random()
    return {"pose_method": POSE_METHODS[int(rng.integers(len(POSE_METHODS)))],
            "reconstruction": reconstruction,
            # from the first few actions and points on, so that short episodes reconstruct too
            "reconstruct_from_action": int(rng.integers(1, actions + 1)),
            "n_min_points": int(rng.choice(N_MIN_POINTS)),
            "canonical_aspect": bool(rng.integers(2)) if reconstruction == "actor" else None,
            "random_with_replacement": bool(rng.integers(2)),  # used by the random strategy only
            "position_m": [round(radius * np.cos(angle), 4), round(radius * np.sin(angle), 4), 0.0],
            "yaw_deg": round(float(rng.uniform(0.0, 360.0)), 2)}


@contextmanager
def _wall_limit(seconds: float):
    """Raise EpisodeTimeout in this (main) thread after ``seconds`` of wall time; yields a
    dict whose ``"expired"`` says whether it did (an alarm inside a Drake call can leave
    another error than EpisodeTimeout)."""
    state = {"expired": False}

    def expire(signum, frame):
        state["expired"] = True
        raise EpisodeTimeout(f"no result after {seconds:.0f} s of wall time")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield state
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


def outcome_key(record: dict) -> str:
    """What a repeat must reproduce: the result's digest, or the failure of an episode that
    ended without a result (refused, no action executed, an exception)."""
    failure = "|".join(record.get(kind) or "" for kind in ("refused", "no_action", "exception"))
    return record["digest"] or (f"failed: {failure}" if failure.strip("|") else "")


def reason_key(reason: str) -> str:
    """A rejection reason with its numbers blanked, so that like reasons count together."""
    return re.sub(r"-?\d+(\.\d+)?", "#", reason).strip()[:90] or "(no reason given)"


def run_one(item: dict, settings: SoakSettings) -> dict:
    """One episode as a JSON-ready record."""
    from actor_drake.actions.types import Outcome
    from actor_drake.pipeline.explore import run_explore
    from actor_drake.pipeline.config import explore_config

    from actor_drake.errors import ConfigError, EpisodeError
    from actor_drake.pipeline.explore import scenario_for

    record = {**item, "settings": asdict(settings), "executed": 0, "attempts": 0, "rejected": [],
              "max_displacement_mm": None, "non_finite": [], "exception": "", "stall": "", "refused": "",
              "no_action": "", "digest": "", "final_chamfer_mm": None, "kept": {}}
    config = explore_config(object=item["object"], strategy=item["strategy"], actions=settings.actions,
                            seed=item["seed"], html=False, pose_method=item["pose_method"],
                            reconstruction=item["reconstruction"],
                            reconstruct_from_action=item["reconstruct_from_action"], n_min_points=item["n_min_points"],
                            canonical_aspect=item["canonical_aspect"],
                            random_with_replacement=item["random_with_replacement"])
    watch = _ObjectWatch()
    start = time.perf_counter()
    result = None
    wall = {"expired": False}
    try:
        scenario = scenario_for(config)
        scenario.object.position_m = list(item["position_m"])
        scenario.object.rpy_deg = [0.0, 0.0, item["yaw_deg"]]
        with watch.installed(), _wall_limit(settings.timeout_s) as wall:
            result = run_explore(config, out_dir=None, scenario=scenario,
                                 progress=lambda _: watch.after_action_mm.append(round(1e3 * watch.sample(), 3)))
            watch.sample()
    except EpisodeError as error:  # every attempt rejected: the explore job's own verdict
        record["no_action"] = str(error).splitlines()[0]
    except ConfigError as error:  # the pre-check's (out of reach, too tall): nothing was simulated
        record["refused"] = str(error).splitlines()[0]
    except Exception as error:  # every failure is a finding, not the end of the soak
        text = f"{type(error).__name__}: {error}".splitlines()[0]
        if wall["expired"] or isinstance(error, EpisodeTimeout):
            record["stall"] = f"no result after {settings.timeout_s:.0f} s of wall time ({text})"
        else:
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
        record["kept"] = kept_data(result)
        if record["executed"] < settings.actions and not record["stall"]:
            record["stall"] = f"{record['executed']} of {settings.actions} actions executed ({record['attempts']} attempts)"
    return record


def kept_data(result) -> dict:
    """What an episode produced: executed actions, tactile points, whether it has a
    reconstruction, and its pose estimates (of the two levels) that are numbers, not errors."""
    from actor_drake.actions.types import Outcome

    pose = result.pose or {}
    estimates = sum(isinstance(pose.get(level), dict) and "error" not in pose[level]
                    for level in ("instance", "category"))
    return {"actions": sum(r.result.outcome != Outcome.REJECTED for r in result.records),
            "tactile_points": int(len(result.tactile_points_W)),
            "reconstruction": result.reconstruction_W is not None, "pose_estimates": int(estimates)}


#: Classes of an episode's outcome, in the order they are reported; an episode is counted
#: in every class it falls into, "clean" only in none of the others.
FAILURE_CLASSES = ("refused", "no_action", "stall", "exception", "non_finite", "moved")


def failure_classes(record: dict) -> list[str]:
    """The failure classes of one episode record (empty: clean)."""
    moved = (record["max_displacement_mm"] or 0.0) > 1e3 * MOVED_LIMIT_M
    found = [name for name in FAILURE_CLASSES[:4] if record.get(name)]
    return found + (["non_finite"] if record["non_finite"] else []) + (["moved"] if moved else [])


def summary_line(records: list[dict], settings: SoakSettings) -> str:
    """One line: episodes, failures by class, data kept."""
    episodes = [r for r in records if "repeat_of" not in r]
    classes = Counter(name for r in episodes for name in failure_classes(r))
    clean = sum(not failure_classes(r) for r in episodes)
    kept = Counter()
    for r in episodes:
        kept.update({key: int(value) for key, value in r.get("kept", {}).items()})
    failures = ", ".join(f"{name.replace('_', '-')} {classes[name]}" for name in FAILURE_CLASSES)
    return (f"soak: {len(episodes)} of {settings.episodes} episodes, {clean} clean; failures by class: {failures}; "
            f"data kept: {kept['actions']} actions, {kept['tactile_points']} tactile points, "
            f"{kept['reconstruction']} reconstructions, {kept['pose_estimates']} pose estimates")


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
    same = [r for r in repeats if r["index"] in first and outcome_key(r) == outcome_key(first[r["index"]])]
    moved = [r for r in episodes if (r["max_displacement_mm"] or 0.0) > 1e3 * MOVED_LIMIT_M]
    rejected = Counter(reason_key(reason) for r in episodes for reason in r["rejected"])
    largest = max((r["max_displacement_mm"] or 0.0 for r in episodes), default=0.0)
    rows = [("episodes finished", f"{len(episodes)} of {settings.episodes}"),
            ("refused before simulating", str(sum(bool(r.get("refused")) for r in episodes))),
            ("no action executed", str(sum(bool(r.get("no_action")) for r in episodes))),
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
    lines = [summary_line(records, settings),
             f"({settings.episodes} episodes x {settings.actions} actions, seed {settings.seed}, "
             f"random test objects, strategies, settings and placements)"]
    lines += [f"  {name:<{width}}  {value}" for name, value in rows]
    if rejected:
        lines.append("rejected-action reasons (count):")
        lines += [f"  {count:4d}  {reason}" for reason, count in rejected.most_common()]
    for kind in ("refused", "no_action", "exception", "stall"):
        listed = [r for r in episodes if r.get(kind)]
        if listed:
            lines.append(f"{kind.replace('_', ' ')}:")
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
            flags = failure_classes(record)
            print(f"[{len(records)}/{len(todo)}] {'repeat ' if repeat else ''}#{item['index']} {item['object']} "
                  f"{item['strategy']} seed {item['seed']} ({item['reconstruction']} from action "
                  f"{item['reconstruct_from_action']}, {item['pose_method']}): "
                  f"{record['executed']}/{record['attempts']} executed, "
                  f"moved {record['max_displacement_mm']} mm, {record['wall_s']:.0f} s"
                  f"{'  ' + ', '.join(flags) if flags else ''}", flush=True)
    except KeyboardInterrupt:
        print(f"interrupted: {len(records)} episodes kept in {out}; run the same command to resume", flush=True)
    print("\n".join(summarise(records, settings)))
    print(f"({time.perf_counter() - start:.0f} s of wall time this run; episodes in {out})")
    return records


if __name__ == "__main__":
    main()
