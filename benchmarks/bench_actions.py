"""Tactile actions proposed by the planners, executed on the simulated UR5: how many run, touch
and miss, how many tactile points each kind of action records, how far they move the object,
and what they cost in wall and simulated time; the touch as it was (``before``) next to the
touch that presses until the pad conforms (``after``), measured in the same run.

For every test object (``actor_drake.objects.TEST_OBJECTS``, placed at the origin), strategy
(nbt, uniform, random) and variant, one Episode runs the planner's next action, feeds the
result back, and repeats N times (rejected actions count: the table shows the fraction of
proposals that were rejected or touched the object). The planner's grid ends 3 cm above the
object's box, as in ``actor-drake explore``.

Variants:

- ``before``: the first release: the touch stops at the first taxel contact; pads 4 mm thick
  with a hydroelastic modulus of 5e5 Pa; taxel contact from 0.05 N (baseline 0.5 N); the
  planners aim touches within 0.3 rad of the box centre, with nominal extents, on a grid
  whose margin starts unknown.
- ``after``: the defaults: the press to ``MotionConfig.touch_force_n``, the soft pads of
  ``actor_drake.world.gripper_model.PAD_MATERIALS``, the sensor's default baseline.

Columns: points per touch, per pinch and per executed action; ``first3``: the points of the
first three executed actions (NBT's random start: touches); object displacement per touch:
the largest distance any point of the object (its convex hull's vertices) moved from where it
was when the touch began, sampled every 20 ms through the touch, max and 95th percentile over
the touches of the row; wall and simulated seconds per touch and per pinch. The machine may be
shared: compare wall times only within one run.

    .venv/bin/python -m benchmarks actions [N] [object ...] [--strategies nbt,random] [--variants before,after]
"""

from __future__ import annotations

import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from actor_drake import objects
from actor_drake.actions.episode import Episode, EpisodeConfig
from actor_drake.actions.motion import MotionConfig
from actor_drake.actions.types import Outcome, TouchAction
from actor_drake.names import STRATEGIES
from actor_drake.planning.planner import PlannerConfig, make_planner
from actor_drake.tactile.layout import PADS
from actor_drake.world import gripper_model
from actor_drake.world.scenario import Scenario

GRID_MARGIN_ABOVE_M = 0.03
#: Simulated time the object rests on the table before the first action.
SETTLE_S = 0.3
VARIANTS = ("before", "after")


@dataclass(frozen=True)
class Variant:
    """How the touch and the pads are set up."""

    motion: MotionConfig
    baseline_force_n: float | None  # None: the sensor's default
    model_sdf: str                  # "": the shipped gripper
    planner: dict                   # PlannerConfig settings


def make_variant(name: str, work: Path) -> Variant:
    if name == "after":
        return Variant(MotionConfig(), None, "", {})
    if name != "before":
        raise SystemExit(f"unknown variant {name!r}; choose from {', '.join(VARIANTS)}")
    model_dir = work / "gripper_before"
    pads = tuple(replace(pad, thickness_m=0.004) for pad in PADS)
    materials = {pad.name: gripper_model.PadMaterial(hydroelastic_modulus_pa=5.0e5) for pad in PADS}
    sdf = gripper_model.write_model(model_dir, materials=materials, pads=pads)
    planner = {"free_outside_footprint": False,
               "action_space": {"touch_jitter_rad": 0.3, "cut_to_executable": False, "box_height_m": None}}
    return Variant(MotionConfig(touch_force_n=0.0), 0.5, str(sdf), planner)


def test_object_scenario(name: str, work: Path, variant: Variant | None = None) -> Scenario:
    """The default world with test object ``name`` (its exact mesh) at the origin."""
    mesh, category = objects.load_object(name)
    path = work / f"{name}.obj"
    mesh.export(path)
    scenario = Scenario()
    scenario.object.mesh = str(path)
    scenario.object.category = category
    if variant is not None:
        scenario.gripper.model_sdf = variant.model_sdf
        if variant.baseline_force_n is not None:
            scenario.sensor.baseline_force_n = variant.baseline_force_n
    return scenario


def run_strategy(name: str, strategy: str, n: int, work: Path, variant: Variant | None = None,
                 seed: int = 0) -> dict:
    variant = variant or make_variant("after", work)
    episode = Episode(test_object_scenario(name, work, variant), EpisodeConfig(motion=variant.motion))
    box = episode.obstacle
    settings = {**variant.planner, "action_space": {"box_height_m": float(box.upper[2]),
                                                    **variant.planner.get("action_space", {})}}
    config = replace(PlannerConfig.from_dict(settings), strategy=strategy, seed=seed,
                     grid_height_m=round(float(box.upper[2]) + GRID_MARGIN_ABOVE_M, 3))
    planner = make_planner(config, (box.lower[:2], box.upper[:2]))
    rng = np.random.default_rng(seed)
    # Let the object settle into the (compliant) table first, so that the first touch's
    # displacement is its own.
    episode.simulator.AdvanceTo(SETTLE_S)
    counts = {"rejected": 0, "contact": 0, "miss": 0}
    points = {"touch": [], "pinch": []}
    times = {"touch": [], "pinch": []}
    executed_points, displacement, reasons = [], [], {}
    for _ in range(n):
        action = planner.next_action(rng)
        result = episode.run(action)
        planner.update(result)
        counts[result.outcome.value] += 1
        if result.outcome == Outcome.REJECTED:
            reasons[result.reason[:60]] = reasons.get(result.reason[:60], 0) + 1
            continue
        kind = "touch" if isinstance(action, TouchAction) else "pinch"
        points[kind].append(len(result.contact_points_W))
        executed_points.append(len(result.contact_points_W))
        times[kind].append((result.wall_duration_s, result.sim_duration_s))
        if kind == "touch":
            displacement.append(episode.last_action_peak_displacement_m)
    return {"counts": counts, "points": points, "first3": sum(executed_points[:3]), "times": times,
            "displacement": displacement, "reasons": reasons, "executed_points": executed_points}


def _mean(values) -> float:
    return float(np.mean(values)) if len(values) else float("nan")


def _mean_text(values, width: int = 6) -> str:
    """The mean to one decimal, or a dash where there is nothing to average (no NaN in a table)."""
    return f"{_mean(values):{width}.1f}" if len(values) else f"{'-':>{width}s}"


def _times(pairs) -> str:
    if not pairs:
        return f"{'-':>13s}"
    return f"{_mean([p[0] for p in pairs]):6.2f}/{_mean([p[1] for p in pairs]):<6.2f}"


def _row(label: str, n: int, r: dict) -> str:
    c, pts, disp = r["counts"], r["points"], 1000 * np.asarray(r["displacement"])
    dmax = f"{disp.max():5.2f}" if len(disp) else f"{'-':>5s}"
    dp95 = f"{np.percentile(disp, 95):5.2f}" if len(disp) else f"{'-':>5s}"
    first3 = f"{r['first3']:6d}" if r["first3"] is not None else f"{'-':>6s}"
    return (f"{label} {n:3d} {100 * c['rejected'] / max(n, 1):5.0f} {100 * c['contact'] / max(n, 1):5.0f} "
            f"{_mean_text(pts['touch'])} {_mean_text(pts['pinch'])} {_mean_text(r['executed_points'])} {first3} "
            f"{dmax} {dp95}  {_times(r['times']['touch'])} {_times(r['times']['pinch'])}")


def _pooled(results: list[dict]) -> dict:
    pooled = {"counts": {k: sum(r["counts"][k] for r in results) for k in ("rejected", "contact", "miss")},
              "points": {k: [p for r in results for p in r["points"][k]] for k in ("touch", "pinch")},
              "times": {k: [t for r in results for t in r["times"][k]] for k in ("touch", "pinch")},
              "displacement": [d for r in results for d in r["displacement"]],
              "executed_points": [p for r in results for p in r["executed_points"]], "first3": None}
    return pooled


def main(argv: list[str] | None = None) -> None:
    argv = list(argv or [])
    options = {"--strategies": list(STRATEGIES), "--variants": list(VARIANTS)}
    for flag in options:
        if flag in argv:
            i = argv.index(flag)
            options[flag] = argv[i + 1].split(",")
            argv = argv[:i] + argv[i + 2:]
    n = int(argv[0]) if argv else 10
    names = argv[1:] or list(objects.TEST_OBJECTS)
    work = Path(tempfile.mkdtemp(prefix="bench_actions_"))
    variants = {name: make_variant(name, work) for name in options["--variants"]}
    print(f"{'object':10s} {'strategy':8s} {'variant':7s} {'n':>3s} {'rej%':>5s} {'cont%':>5s} "
          f"{'pts/t':>6s} {'pts/p':>6s} {'pts/a':>6s} {'first3':>6s} {'dmax':>5s} {'dp95':>5s}  "
          f"{'touch wall/sim':>13s} {'pinch wall/sim':>13s}   (points; displacement mm; seconds)")
    by_variant: dict[str, list[dict]] = {v: [] for v in variants}
    all_reasons: dict = {}
    wall_start = time.perf_counter()
    for name in names:
        for strategy in options["--strategies"]:
            for label, variant in variants.items():
                r = run_strategy(name, strategy, n, work, variant)
                by_variant[label].append(r)
                for k, v in r["reasons"].items():
                    all_reasons[k] = all_reasons.get(k, 0) + v
                print(_row(f"{name:10s} {strategy:8s} {label:7s}", n, r), flush=True)
    for label, results in by_variant.items():
        pooled = _pooled(results)
        count = sum(pooled["counts"].values())
        print(_row(f"{'all':10s} {'':8s} {label:7s}", count, pooled).replace(f"{count:3d}", f"{count:3d}", 1))
    print(f"{time.perf_counter() - wall_start:.0f} s wall")
    for reason, k in sorted(all_reasons.items(), key=lambda item: -item[1]):
        print(f"  rejected x{k}: {reason}")


if __name__ == "__main__":
    main(sys.argv[1:])
