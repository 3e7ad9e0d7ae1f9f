"""The main job's cost: wall time of an NBT explore episode and of each stage, on the default
path (free space driven kinematically and the object held while the robot is away,
:mod:`actor_drake.actions.free_space`) and, as the baseline measured in the same run, on the
full physics (every step simulated: ``explore.episode.free_space.enabled: false``). Target: a 20-action
episode in 30 s or less, against 5 to 7 minutes per object on the paper's real robot. Both
paths must make the same decisions and find the same points (within 1 mm): the table says
whether they did, action by action. (A taxel at its threshold can read contact on one path
and not on the other, since the object, held still on the default path while the robot is
away, is micrometres from where the full physics lets it creep.)

    .venv/bin/python -m benchmarks pipeline                     # bottle_1, 20 actions
    .venv/bin/python -m benchmarks.bench_pipeline --objects can cup_1 --actions 10 [--no-baseline]

Stages: startup (loading the network, building the diagram), planning (the NbtPlanner's
grid update and next-best-touch decision), simulation (the rest of the Simulator's advance:
physics, sensor, executor, IK, the free-space checks), inference (the ReconstructionSystem's
network, run when the episode reads the reconstruction after an action), metrics (the rest of
the per-action Chamfer and Hausdorff, which a user run also records), and the final
reconstruction, surface and pose. CPU is the
process's own CPU time over the episode: on a shared machine it moves less than the wall
time does.
"""

from __future__ import annotations

import argparse
import time
from contextlib import contextmanager

import numpy as np

PAPER_MINUTES_PER_OBJECT = (5.0, 7.0)
TARGET_S = 30.0
POINT_TOLERANCE_M = 1e-3


@contextmanager
def _timed(owner, name: str, totals: dict, key: str):
    """Accumulate the wall time of calls of ``owner.name`` (a class's method or a module's
    function) into ``totals[key]``."""
    original = getattr(owner, name)

    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            totals[key] += time.perf_counter() - start

    setattr(owner, name, wrapper)
    try:
        yield
    finally:
        setattr(owner, name, original)


def run_episode(name: str, actions: int, seed: int, weights: str | None = None, full_physics: bool = False,
                contact: str = "dynamic") -> dict:
    from actor_drake.pipeline.explore import run_explore
    from actor_drake.pipeline.config import explore_config
    from actor_drake.planning.system import NbtPlanner
    from actor_drake.reconstruction import system as reconstruction_system

    totals = {"planning": 0.0, "inference": 0.0}
    cpu = time.process_time()
    with _timed(NbtPlanner, "_consume_result", totals, "planning"), \
            _timed(NbtPlanner, "_plan_first_action", totals, "planning"), \
            _timed(reconstruction_system, "reconstruct_cloud", totals, "inference"):
        result = run_explore(explore_config(object=name, strategy="nbt", actions=actions, seed=seed,
                                            html=False, weights=weights, full_physics=full_physics,
                                            contact=contact))
    cpu = time.process_time() - cpu
    stages = dict(result.stage_wall_s)
    simulation = stages.get("simulation", 0.0) - totals["planning"]
    final = stages.get("final_reconstruction", 0.0) + stages.get("pose_estimation", 0.0)
    # The reconstruction is computed when read: after an action (metrics) or at the end.
    metrics = max(0.0, stages.get("reconstruction_metrics", 0.0) - totals["inference"])
    path = "quasi-static" if contact == "quasi_static" else "full physics" if full_physics else "default"
    return {"object": name, "path": path, "result": result,
            "planning": totals["planning"], "inference": totals["inference"], "simulation": simulation,
            "metrics": metrics, "final": final, "total": result.wall_time_s, "cpu": cpu,
            "startup": result.wall_time_s - stages.get("simulation", 0.0) - metrics - totals["inference"] - final}


def compare_episodes(a, b) -> dict:
    """How two episodes of the same seed agree, action by action: ``decisions`` (the same
    action kinds and starts, the same outcomes, in every action), ``same_points`` (actions
    whose points agree in number and within ``POINT_TOLERANCE_M``), ``actions`` (compared),
    ``differences`` (``(index, kind, points in a, points in b, worst distance m)`` of the
    others) and ``worst_m`` over the actions that agree."""
    decisions = len(a.records) == len(b.records)
    same, differences, worst = 0, [], 0.0
    for i, (x, y) in enumerate(zip(a.records, b.records)):
        rx, ry = x.result, y.result
        if (rx.action.kind != ry.action.kind or not np.allclose(rx.action.start_W, ry.action.start_W, atol=1e-6)
                or rx.outcome != ry.outcome):
            decisions = False
        px, py = np.asarray(rx.contact_points_W), np.asarray(ry.contact_points_W)
        distance = 0.0
        if len(px) and len(py):
            d = np.linalg.norm(px[:, None, :] - py[None, :, :], axis=2)
            distance = max(float(d.min(axis=1).max()), float(d.min(axis=0).max()))
        elif len(px) != len(py):
            distance = float("inf")
        if len(px) == len(py) and distance <= POINT_TOLERANCE_M:
            same += 1
            worst = max(worst, distance)
        else:
            differences.append((i, rx.action.kind, len(px), len(py), distance))
    return {"decisions": decisions, "same_points": same, "actions": min(len(a.records), len(b.records)),
            "differences": differences, "worst_m": worst}


STAGES = ("total", "cpu", "startup", "simulation", "planning", "inference", "metrics", "final")


def median_row(episodes: list[dict]) -> dict:
    """One path's row from its repeated episodes: each stage's median, the episodes' own
    simulation and total times (``*_runs``, in the order run) and the first episode's result
    (the same seed: the same decisions)."""
    row = dict(episodes[0])
    for key in STAGES:
        row[key] = float(np.median([e[key] for e in episodes]))
    row["simulation_runs"] = [e["simulation"] for e in episodes]
    row["total_runs"] = [e["total"] for e in episodes]
    return row


def speedups(slow: dict, fast: dict, key: str) -> list[float]:
    """The paired runs' ratios of ``key`` (slow over fast), in the order run."""
    return [a / max(b, 1e-9) for a, b in zip(slow[f"{key}_runs"], fast[f"{key}_runs"])]


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", nargs="+", default=["bottle_1"])
    parser.add_argument("--actions", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--weights", default=None, help="network weights (default: the shipped ones)")
    parser.add_argument("--no-baseline", action="store_true", help="skip the full-physics episode")
    parser.add_argument("--no-quasi-static", action="store_true", help="skip the quasi-static episode")
    parser.add_argument("--profile", action="store_true",
                        help="print the functions that take most of the quasi-static episode (cProfile)")
    parser.add_argument("--repeats", type=int, default=1,
                        help="episodes per path (paired, in turn); the table gives each stage's median")
    parser.add_argument("--json", default=None, metavar="PATH", help="also write the table as JSON")
    args = parser.parse_args([] if argv is None and __name__ != "__main__" else argv)

    if args.repeats < 1:
        parser.error(f"--repeats must be at least 1, got {args.repeats}")
    if args.profile and args.repeats > 1:
        parser.error("--profile times one episode per path: leave out --repeats")
    rows = []
    for name in args.objects:
        runs: dict[str, list[dict]] = {}
        # Paired: each repeat runs every path in turn, so a slow spell of the machine
        # falls on all of them.
        for _ in range(args.repeats):
            runs.setdefault("default", []).append(run_episode(name, args.actions, args.seed, args.weights))
            if not args.no_baseline:
                runs.setdefault("full physics", []).append(
                    run_episode(name, args.actions, args.seed, args.weights, full_physics=True))
            if not args.no_quasi_static:
                if args.profile:
                    import cProfile
                    import io
                    import pstats

                    profiler = cProfile.Profile()
                    runs.setdefault("quasi-static", []).append(profiler.runcall(
                        run_episode, name, args.actions, args.seed, args.weights, contact="quasi_static"))
                    text = io.StringIO()
                    pstats.Stats(profiler, stream=text).sort_stats("tottime").print_stats(15)
                    profile = text.getvalue()
                else:
                    runs.setdefault("quasi-static", []).append(
                        run_episode(name, args.actions, args.seed, args.weights, contact="quasi_static"))
        rows += [median_row(episodes) for episodes in runs.values()]

    print(f"NBT episodes of {args.actions} actions (wall seconds on this machine; CPU: the process's own)")
    header = ("object", "path", "total", "CPU", "startup", "simulation", "planning", "inference", "metrics",
              "final", "robot time", "RTF")
    print(f"{header[0]:>10}{header[1]:>14}" + "".join(f"{h:>11}" for h in header[2:]))
    for row in rows:
        result = row["result"]
        rtf = result.sim_time_s / max(row["simulation"], 1e-9)
        print(f"{row['object']:>10}{row['path']:>14}"
              + "".join(f"{row[k]:>11.1f}" for k in ("total", "cpu", "startup", "simulation", "planning",
                                                     "inference", "metrics", "final"))
              + f"{result.sim_time_s:>11.1f}{rtf:>11.2f}")
    print("RTF: robot (simulated) seconds per wall second of the simulation stage")
    for qs in (r for r in rows if r["path"] == "quasi-static"):
        default = next((r for r in rows if r["path"] == "default" and r["object"] == qs["object"]), None)
        if default is not None:
            runs = ""
            if len(qs["simulation_runs"]) > 1:
                simulation, total = speedups(default, qs, "simulation"), speedups(default, qs, "total")
                runs = (f"medians of {len(qs['simulation_runs'])} runs; paired runs {min(simulation):.1f} to "
                        f"{max(simulation):.1f} x and {min(total):.1f} to {max(total):.1f} x; ")
            print(f"{qs['object']}: quasi-static {default['simulation'] / max(qs['simulation'], 1e-9):.1f} x faster "
                  f"in the simulation stage, {default['total'] / qs['total']:.1f} x in the whole episode "
                  f"({runs}its own decisions; targets 20 x and 10 x)")
    if args.json:
        import json

        keys = ("object", "path", *STAGES, "simulation_runs", "total_runs")
        document = {"command": "python -m benchmarks pipeline " + " ".join(argv or []), "repeats": args.repeats,
                    "rows": [{**{k: row[k] for k in keys}, "robot_time_s": row["result"].sim_time_s} for row in rows]}
        if args.profile and not args.no_quasi_static:
            document["quasi_static_profile"] = profile.strip().splitlines()
        with open(args.json, "w") as f:
            json.dump(document, f, indent=1)
    if args.profile and not args.no_quasi_static:
        print("quasi-static episode, by own time (cProfile):")
        print(profile)
    for fast in (r for r in rows if r["path"] == "default"):
        verdict = "MET" if fast["total"] <= TARGET_S else "MISSED"
        line = f"{fast['object']}: {fast['total']:.1f} s wall ({fast['cpu']:.1f} s CPU), target <= {TARGET_S:.0f} s: {verdict}"
        full = next((r for r in rows if r["path"] == "full physics" and r["object"] == fast["object"]), None)
        if full is not None:
            agreement = compare_episodes(full["result"], fast["result"])
            line += (f"; full physics {full['total']:.1f} s ({full['cpu']:.1f} s CPU): {full['total'] / fast['total']:.1f} x "
                     f"the wall time; the same decisions and outcomes: {'yes' if agreement['decisions'] else 'NO'}; "
                     f"the same points (within {1e3 * POINT_TOLERANCE_M:.0f} mm): {agreement['same_points']} of "
                     f"{agreement['actions']} actions (worst {1e3 * agreement['worst_m']:.2f} mm)")
            for index, kind, n_full, n_fast, distance in agreement["differences"]:
                line += (f"\n  action {index} ({kind}): {n_full} points on the full physics, {n_fast} on the default "
                         f"path, farthest {1e3 * distance:.1f} mm apart")
        print(line)
    low, high = PAPER_MINUTES_PER_OBJECT
    fast_rows = [r for r in rows if r["path"] == "default"]
    mean_total = sum(r["total"] for r in fast_rows) / len(fast_rows)
    print(f"mean {mean_total:.1f} s per object here; the paper's real robot: {low:.0f} to {high:.0f} min "
          f"({60 * low / mean_total:.1f} to {60 * high / mean_total:.1f} x faster here)")
    return rows


if __name__ == "__main__":
    main()
