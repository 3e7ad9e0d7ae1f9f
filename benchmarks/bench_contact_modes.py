"""Contact modes: does the quasi-static mode agree with the dynamic one, and how much faster is it?

For every test object, seed and strategy it runs the explore job in the dynamic mode (the
reference), replays that episode's action sequence in the quasi-static mode (an Episode
of the quasi-static action stack: the same actions from the same poses), and runs the
explore job again in the quasi-static mode (its own decisions: the speed). Per action it
compares the outcome (contact / miss / rejected) and, where both touched, the tactile
points (each point's distance to the other mode's nearest point, both ways; the table gives
their median and 95th percentile over all the actions of a group); per episode, the final reconstruction's Chamfer from each mode's cloud
(the network on each cloud, as the diagram's final reconstruction) and the wall times of
the simulation stage and of the whole explore job.

    .venv/bin/python -m benchmarks contact_modes                 # 9 objects x 3 seeds x nbt, random
    .venv/bin/python -m benchmarks contact_modes --objects can --seeds 1 --strategies nbt

Each finished comparison is one JSON file under ``--out`` (default runs/contact_modes/), its
dynamic episode a pickle under ``dynamic/``; a re-run skips what is there, so an interrupted
run resumes (``--replay`` redoes the quasi-static side only, ``--fresh`` everything).
The summary (printed, and ``summary.json`` beside the episodes) judges the targets: outcome
agreement >= 95 %, point agreement within 1 mm (median) and 3 mm (95th percentile), final
Chamfer within 10 % on average, the simulation stage >= 20 x and the explore job >= 10 x
faster (medians over the NBT episodes).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

TARGETS = {"outcome_agreement": 0.95, "median_point_m": 1e-3, "p95_point_m": 3e-3, "chamfer_difference": 0.10,
           "simulation_speedup": 20.0, "explore_speedup": 10.0}


def episode_file(out: Path, name: str, strategy: str, seed: int, actions: int) -> Path:
    return out / f"{name}-{strategy}-{seed}-{actions}.json"


def dynamic_file(out: Path, name: str, strategy: str, seed: int, actions: int) -> Path:
    """The reference episode, kept apart: the comparison can be redone (``--replay``)
    after a change of the quasi-static mode without simulating the dynamic one again."""
    return out / "dynamic" / f"{name}-{strategy}-{seed}-{actions}.pickle"


def _config(name: str, strategy: str, seed: int, actions: int, contact: str):
    from actor_drake.objects import TEST_OBJECTS
    from actor_drake.pipeline.config import explore_config

    return explore_config(object=name, category=TEST_OBJECTS[name], strategy=strategy, seed=seed,
                          actions=actions, html=False, contact=contact)


def dynamic_episode(out: Path, name: str, strategy: str, seed: int, actions: int) -> dict:
    """The dynamic explore episode's results (run once, then read from its file)."""
    import pickle

    from actor_drake.files import write_bytes
    from actor_drake.pipeline.explore import run_explore

    path = dynamic_file(out, name, strategy, seed, actions)
    if path.exists():
        return pickle.loads(path.read_bytes())
    result = run_explore(_config(name, strategy, seed, actions, "dynamic"))
    episode = {"results": [record.result for record in result.records], "truth_W": result.truth_points_W,
               "chamfer": result.metrics.get("chamfer"), "simulation_wall_s": result.stage_wall_s["simulation"],
               "explore_wall_s": result.wall_time_s, "sim_time_s": result.sim_time_s}
    path.parent.mkdir(parents=True, exist_ok=True)
    write_bytes(path, pickle.dumps(episode))
    return episode


def run_episode(out: Path, name: str, strategy: str, seed: int, actions: int) -> dict:
    """One comparison (see the module docstring), as a JSON-ready dict."""
    from actor_drake.actions.episode import Episode, EpisodeConfig
    from actor_drake.metrics import chamfer
    from actor_drake.metrics.agreement import agreement_distances
    from actor_drake.pipeline.diagram import reconstruction_system_config
    from actor_drake.pipeline.explore import run_explore, scenario_for
    from actor_drake.reconstruction.system import reconstruct_cloud

    dynamic = dynamic_episode(out, name, strategy, seed, actions)
    config = _config(name, strategy, seed, actions, "quasi_static")
    quasi_static = run_explore(config)
    replay = Episode(scenario_for(config), EpisodeConfig(contact="quasi_static"))
    rows, points = [], []
    for index, reference in enumerate(dynamic["results"]):
        other = replay.run(reference.action)
        row = {"index": index, "kind": reference.action.kind,
               "outcome": [reference.outcome.value, other.outcome.value],
               "blocked": [bool(reference.blocked), bool(other.blocked)],
               "points": [len(reference.contact_points_W), len(other.contact_points_W)],
               "sim_duration_s": [reference.sim_duration_s, other.sim_duration_s],
               "reason": [reference.reason, other.reason]}
        if len(reference.contact_points_W) and len(other.contact_points_W):
            distances = agreement_distances(reference.contact_points_W, other.contact_points_W)
            row["point_distances_um"] = np.round(1e6 * distances).astype(int).tolist()
        rows.append(row)
        points.append(other.contact_points_W)
    cloud = np.concatenate(points) if points else np.zeros((0, 3))
    reconstruction = reconstruct_cloud(cloud, reconstruction_system_config(config))
    return {
        "object": name, "strategy": strategy, "seed": seed, "actions": actions, "rows": rows,
        "chamfer": [dynamic["chamfer"], chamfer(reconstruction, dynamic["truth_W"]) if len(reconstruction) else None],
        "simulation_wall_s": [dynamic["simulation_wall_s"], quasi_static.stage_wall_s["simulation"]],
        "explore_wall_s": [dynamic["explore_wall_s"], quasi_static.wall_time_s],
        "sim_time_s": [dynamic["sim_time_s"], quasi_static.sim_time_s],
        "quasi_static_explore_chamfer": quasi_static.metrics.get("chamfer"),
    }


def _job(args) -> Path:
    from actor_drake.files import write_text

    path = episode_file(*args)
    write_text(path, json.dumps(run_episode(*args), indent=1))
    return path


def summarise(episodes: list[dict]) -> dict:
    """Per object and overall: outcome agreement, point agreement, Chamfer difference and
    speed-ups, with each target judged."""
    def block(group: list[dict]) -> dict:
        rows = [row for e in group for row in e["rows"]]
        agree = [row["outcome"][0] == row["outcome"][1] for row in rows]
        # Every point of every action where both modes touched, both ways (agreement_distances).
        distances = 1e-6 * np.array([d for row in rows for d in row.get("point_distances_um", [])])
        chamfers = [e["chamfer"] for e in group if None not in e["chamfer"]]
        difference = [abs(b - a) / a for a, b in chamfers]
        nbt = [e for e in group if e["strategy"] == "nbt"] or group
        return {"episodes": len(group), "actions": len(rows),
                "outcome_agreement": float(np.mean(agree)) if agree else float("nan"),
                "blocked_agreement": float(np.mean([r["blocked"][0] == r["blocked"][1] for r in rows])) if rows else float("nan"),
                "median_point_m": float(np.median(distances)) if len(distances) else float("nan"),
                "p95_point_m": float(np.percentile(distances, 95)) if len(distances) else float("nan"),
                "chamfer_dynamic_m": float(np.mean([a for a, _ in chamfers])) if chamfers else float("nan"),
                "chamfer_quasi_static_m": float(np.mean([b for _, b in chamfers])) if chamfers else float("nan"),
                "chamfer_difference": float(np.mean(difference)) if difference else float("nan"),
                "simulation_speedup": float(np.median([e["simulation_wall_s"][0] / e["simulation_wall_s"][1] for e in nbt])),
                "explore_speedup": float(np.median([e["explore_wall_s"][0] / e["explore_wall_s"][1] for e in nbt])),
                "simulation_wall_s": [float(np.median([e["simulation_wall_s"][i] for e in nbt])) for i in (0, 1)],
                "explore_wall_s": [float(np.median([e["explore_wall_s"][i] for e in nbt])) for i in (0, 1)]}

    objects = sorted({e["object"] for e in episodes})
    overall = block(episodes)
    met = {"outcome_agreement": overall["outcome_agreement"] >= TARGETS["outcome_agreement"],
           "median_point_m": overall["median_point_m"] <= TARGETS["median_point_m"],
           "p95_point_m": overall["p95_point_m"] <= TARGETS["p95_point_m"],
           "chamfer_difference": overall["chamfer_difference"] < TARGETS["chamfer_difference"],
           "simulation_speedup": overall["simulation_speedup"] >= TARGETS["simulation_speedup"],
           "explore_speedup": overall["explore_speedup"] >= TARGETS["explore_speedup"]}
    return {"overall": overall, "objects": {name: block([e for e in episodes if e["object"] == name])
                                            for name in objects}, "targets": TARGETS, "met": met}


def format_summary(summary: dict) -> str:
    head = (f"{'object':12s} {'eps':>4s} {'acts':>5s} {'outcome':>8s} {'blocked':>8s} {'med mm':>7s} {'p95 mm':>7s} "
            f"{'CD dyn':>7s} {'CD qs':>7s} {'dCD %':>6s} {'sim x':>6s} {'expl x':>7s}")
    lines = [head, "-" * len(head)]

    def line(name: str, b: dict) -> str:
        return (f"{name:12s} {b['episodes']:4d} {b['actions']:5d} {100 * b['outcome_agreement']:7.1f}% "
                f"{100 * b['blocked_agreement']:7.1f}% {1e3 * b['median_point_m']:7.3f} {1e3 * b['p95_point_m']:7.3f} "
                f"{1e3 * b['chamfer_dynamic_m']:7.2f} {1e3 * b['chamfer_quasi_static_m']:7.2f} "
                f"{100 * b['chamfer_difference']:6.1f} {b['simulation_speedup']:6.1f} {b['explore_speedup']:7.1f}")

    for name, b in summary["objects"].items():
        lines.append(line(name, b))
    lines.append(line("all", summary["overall"]))
    o = summary["overall"]
    lines.append(f"NBT episode medians: simulation stage {o['simulation_wall_s'][0]:.1f} s dynamic, "
                 f"{o['simulation_wall_s'][1]:.2f} s quasi-static; explore {o['explore_wall_s'][0]:.1f} s, "
                 f"{o['explore_wall_s'][1]:.2f} s")
    lines.append("targets: " + ", ".join(f"{k} {'met' if v else 'MISSED'}" for k, v in summary["met"].items()))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    from actor_drake.names import STRATEGIES
    from actor_drake.objects import TEST_OBJECTS

    parser = argparse.ArgumentParser(prog="python -m benchmarks contact_modes", description=__doc__.split("\n")[0])
    parser.add_argument("--objects", default=",".join(TEST_OBJECTS))
    parser.add_argument("--strategies", default="nbt,random")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--actions", type=int, default=20)
    parser.add_argument("--workers", type=int, default=len(os.sched_getaffinity(0)))
    parser.add_argument("--out", default="runs/contact_modes")
    parser.add_argument("--fresh", action="store_true", help="simulate everything again")
    parser.add_argument("--replay", action="store_true",
                        help="redo the quasi-static side of every comparison (the dynamic episodes kept)")
    args = parser.parse_args(argv or [])
    objects = [n for n in args.objects.split(",") if n]
    strategies = [s for s in args.strategies.split(",") if s]
    unknown = [n for n in objects if n not in TEST_OBJECTS] + [s for s in strategies if s not in STRATEGIES]
    if unknown:
        parser.error(f"unknown object(s) or strategy(ies): {', '.join(unknown)}")
    if args.seeds < 1 or args.actions < 1 or args.workers < 1:
        parser.error("need --seeds, --actions and --workers of at least 1")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(out, name, strategy, seed, args.actions) for seed in range(args.seeds) for name in objects
            for strategy in strategies]
    if args.fresh:
        for job in jobs:
            dynamic_file(*job).unlink(missing_ok=True)
    todo = [job for job in jobs if args.fresh or args.replay or not episode_file(*job).exists()]
    print(f"{len(jobs)} comparisons ({len(jobs) - len(todo)} kept from an earlier run), {args.workers} workers, "
          f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs", flush=True)
    start = time.perf_counter()
    if todo:
        from multiprocessing import get_context

        with get_context("spawn").Pool(min(args.workers, len(todo))) as pool:
            for i, path in enumerate(pool.imap_unordered(_job, todo), 1):
                print(f"[{i}/{len(todo)}] {path.name} ({time.perf_counter() - start:.0f} s)", flush=True)
    episodes = [json.loads(episode_file(*job).read_text()) for job in jobs]
    summary = summarise(episodes)
    summary["command"] = "python -m benchmarks contact_modes " + " ".join(argv or [])
    summary["workers"] = args.workers
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    print(format_summary(summary))
