"""Tactile actions proposed by the planners, executed on the simulated UR5: how many run, touch
and miss, how far they move the object, and what they cost in wall and simulated time.

For every test object (``actor_drake.objects.TEST_OBJECTS``, placed at the origin) and every
strategy (nbt, uniform, random) one Episode runs the planner's next action, feeds the result
back, and repeats N times (rejected actions count: the table shows the fraction of proposals
that were rejected, executed with contact, or executed as a miss). The planner's grid ends
3 cm above the object's box, as in ``actor-drake explore``. Displacement is the largest move
of the object's origin after any one executed touch (targets: < 20 % rejected, < 2 mm).
Wall seconds per touch and per pinch are next to simulated seconds (real-time factor); the
machine is shared, so compare runs made together.

    .venv/bin/python benchmarks/bench_actions.py [N] [object ...] [--strategies nbt,random]
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from actor_drake import objects
from actor_drake.actions.episode import Episode
from actor_drake.actions.types import Outcome, TouchAction
from actor_drake.names import STRATEGIES
from actor_drake.planning.planner import PlannerConfig, make_planner
from actor_drake.world.scenario import Scenario

GRID_MARGIN_ABOVE_M = 0.03


def test_object_scenario(name: str, work: Path) -> Scenario:
    """The default world with test object ``name`` (its exact mesh) at the origin."""
    mesh, category = objects.load_object(name)
    path = work / f"{name}.obj"
    mesh.export(path)
    scenario = Scenario()
    scenario.object.mesh = str(path)
    scenario.object.category = category
    return scenario


def run_strategy(name: str, strategy: str, n: int, work: Path, seed: int = 0) -> dict:
    episode = Episode(test_object_scenario(name, work))
    box = episode.obstacle
    config = PlannerConfig(strategy=strategy, seed=seed,
                           grid_height_m=round(float(box.upper[2]) + GRID_MARGIN_ABOVE_M, 3))
    planner = make_planner(config, (box.lower[:2], box.upper[:2]))
    rng = np.random.default_rng(seed)
    counts = {"rejected": 0, "contact": 0, "miss": 0}
    times = {"touch": [], "pinch": []}
    displacement, reasons = [], {}
    for _ in range(n):
        action = planner.next_action(rng)
        before = episode.object_position_W()
        result = episode.run(action)
        planner.update(result)
        counts[result.outcome.value] += 1
        if result.outcome == Outcome.REJECTED:
            reasons[result.reason[:60]] = reasons.get(result.reason[:60], 0) + 1
            continue
        kind = "touch" if isinstance(action, TouchAction) else "pinch"
        times[kind].append((result.wall_duration_s, result.sim_duration_s))
        if kind == "touch":
            displacement.append(float(np.linalg.norm(episode.object_position_W() - before)))
    return {"counts": counts, "times": times, "displacement": displacement, "reasons": reasons}


def _mean(pairs, i):
    return float(np.mean([p[i] for p in pairs])) if pairs else float("nan")


def main(argv: list[str] | None = None) -> None:
    argv = list(argv or [])
    strategies = list(STRATEGIES)
    if "--strategies" in argv:
        i = argv.index("--strategies")
        strategies = argv[i + 1].split(",")
        argv = argv[:i] + argv[i + 2:]
    n = int(argv[0]) if argv else 10
    names = argv[1:] or list(objects.TEST_OBJECTS)
    work = Path(tempfile.mkdtemp(prefix="bench_actions_"))
    header = (f"{'object':10s} {'strategy':8s} {'n':>3s} {'rej %':>6s} {'cont %':>6s} {'miss %':>6s} "
              f"{'disp mm':>7s} {'touch wall/sim s':>16s} {'pinch wall/sim s':>16s}")
    print(header)
    total = {"rejected": 0, "contact": 0, "miss": 0}
    all_reasons: dict = {}
    wall_start = time.perf_counter()
    for name in names:
        for strategy in strategies:
            r = run_strategy(name, strategy, n, work)
            c = r["counts"]
            for k in total:
                total[k] += c[k]
            for k, v in r["reasons"].items():
                all_reasons[k] = all_reasons.get(k, 0) + v
            disp = 1000 * max(r["displacement"]) if r["displacement"] else float("nan")
            t, p = r["times"]["touch"], r["times"]["pinch"]
            print(f"{name:10s} {strategy:8s} {n:3d} {100 * c['rejected'] / n:6.0f} {100 * c['contact'] / n:6.0f} "
                  f"{100 * c['miss'] / n:6.0f} {disp:7.2f} {_mean(t, 0):7.2f}/{_mean(t, 1):<8.2f} "
                  f"{_mean(p, 0):7.2f}/{_mean(p, 1):<8.2f}", flush=True)
    count = sum(total.values())
    print(f"all: {count} actions, {100 * total['rejected'] / count:.0f} % rejected, "
          f"{100 * total['contact'] / count:.0f} % contact, {100 * total['miss'] / count:.0f} % miss, "
          f"{time.perf_counter() - wall_start:.0f} s wall")
    for reason, k in sorted(all_reasons.items(), key=lambda item: -item[1]):
        print(f"  rejected x{k}: {reason}")


if __name__ == "__main__":
    main(sys.argv[1:])
