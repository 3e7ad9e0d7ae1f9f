"""Experiment 2 (Chamfer after each action, NBT against random and uniform) under planner
variants, resumable: what ``actor-drake evaluate`` measures for exploration, without its
reconstruction and pose analyses, with planner settings it does not expose.

Every episode (object x seed x strategy x variant) is one ``run_explore`` without a replay;
its Chamfer after each executed action, points and outcomes are appended as one JSON line to
``OUT/episodes.jsonl`` as soon as it finishes, and a rerun skips the episodes already there,
so a sweep can be stopped and resumed, and widened (more objects, seeds or variants) later.

A variant is a name, optionally the strategies it runs, and PlannerConfig settings
(``name[@nbt+random]:key=value,key=value``; values are Python literals). A variant that runs
NBT alone is compared with the baselines of the first variant named in the results (the
baselines' planners do not read NBT's settings).
``--summary`` prints, per variant, the mean Chamfer (objects averaged per seed, as in
``evaluate``'s exploration table) after 4, 10, 15 and 20 actions, points per action, the share
of actions stopped by something no taxel senses ("blocked") and the mean action count after
which an episode could first reconstruct ("recon from"), per object the mean final
Chamfer (over the episodes that reconstruct) and points, and the first action count at which
NBT's mean reaches random's after 20, over the episodes that ran.

    .venv/bin/python -m benchmarks.ablate_nbt --out runs/ablation --objects can,cup_1 --seeds 2 \\
        --strategies nbt,random --variant default --variant "n400@nbt:n_nbt=400"
    .venv/bin/python -m benchmarks.ablate_nbt --out runs/ablation --summary
"""

from __future__ import annotations

import argparse
import ast
import json
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from actor_drake.objects import TEST_OBJECTS
from actor_drake.pipeline.evaluation_tables import nbt_against_baselines

REPORT_ACTIONS = (4, 10, 15, 20)


def parse_variant(text: str) -> tuple[str, dict, tuple | None]:
    """``name[@strategy+strategy]:key=value,...`` -> name, settings, strategies (None: all)."""
    name, _, settings = text.partition(":")
    name, _, only = name.partition("@")
    values = {}
    for item in filter(None, _top_level_items(settings)):
        key, _, value = item.partition("=")
        values[key.strip()] = ast.literal_eval(value.strip())
    return name.strip(), values, (tuple(only.split("+")) if only else None)


def _top_level_items(text: str) -> list[str]:
    """``text`` split at the commas outside brackets (a value may be a dict or a tuple)."""
    items, depth, start = [], 0, 0
    for i, char in enumerate(text):
        depth += char in "([{"
        depth -= char in ")]}"
        if char == "," and depth == 0:
            items.append(text[start:i])
            start = i + 1
    return items + [text[start:]]


def variant_config(settings: dict, **flat):
    """The explore tree of a variant: its planner settings (``explore.planner``; a key
    ``explore.NAME`` sets the explore tree's own ``NAME``, ``explore.grid_above_box_m=None``)
    and the settings named flat (:func:`~actor_drake.pipeline.config.with_settings`)."""
    from actor_drake.pipeline.config import explore_from_mapping, with_settings

    tree = {name.removeprefix("explore."): value for name, value in settings.items() if name.startswith("explore.")}
    planner = {name: value for name, value in settings.items() if not name.startswith("explore.")}
    return with_settings(explore_from_mapping({**tree, "planner": planner}), **flat)


def run_one(task: dict) -> dict:
    """One episode (the task of a worker process)."""
    from actor_drake.actions.types import Outcome
    from actor_drake.pipeline.evaluate import exploration_rows, top_gap_m
    from actor_drake.pipeline.explore import run_explore
    for name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[name] = "1"
    start = time.perf_counter()
    row = {**task, "error": ""}
    try:
        result = run_explore(variant_config(task["settings"], object=task["object"],
                                            category=object_category(task["object"]), strategy=task["strategy"],
                                            actions=task["actions"], seed=task["seed"], html=False,
                                            contact=task.get("contact", "dynamic")))
    except Exception as error:  # reported, the sweep goes on
        row.update(error=f"{type(error).__name__}: {error}".splitlines()[0], wall_s=time.perf_counter() - start)
        return row
    records = result.records
    row.update(
        wall_s=time.perf_counter() - start, sim_s=result.sim_time_s,
        exploration=[{"actions": r["actions"], "num_points": r["num_points"], "chamfer_m": r["chamfer_m"]}
                     for r in exploration_rows(result)],
        outcomes=[{"kind": r.result.action.kind, "outcome": r.result.outcome.value,
                   "points": int(len(r.result.contact_points_W)), "blocked": bool(r.result.blocked),
                   "reason": r.result.reason[:80]}
                  for r in records],
        num_points=int(len(result.tactile_points_W)),
        top_gap_m=top_gap_m(result.truth_points_W, result.tactile_points_W),
        executed=sum(r.result.outcome != Outcome.REJECTED for r in records))
    return row


def object_category(name: str) -> str:
    """A test object's category, or the first field of ``category:seed`` / ``category:family:seed``."""
    return TEST_OBJECTS.get(name) or name.split(":")[0]


def held_out_objects(objects: tuple | None, count: int) -> tuple:
    """``objects`` (None: the nine test objects, or none when ``count`` is given) and then
    ``count`` instances of each category's held-out family."""
    from actor_drake.objects.families import HELD_OUT_FAMILIES

    if objects is None:
        objects = () if count else tuple(TEST_OBJECTS)
    return tuple(objects) + tuple(f"{category}:{family}:{seed}" for category, family in HELD_OUT_FAMILIES.items()
                                  for seed in range(count))


def _key(task: dict) -> tuple:
    return (task["variant"], task["object"], task["strategy"], task["seed"], task["actions"],
            task.get("contact", "dynamic"))


def load_rows(out: Path) -> list[dict]:
    path = out / "episodes.jsonl"
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def was_blocked(outcome: dict) -> bool:
    """Whether a motion of the action stopped on something no taxel senses. Rows written
    before ``blocked`` was recorded say so only in the executor's reason, whose three
    blocked notes all contain "no taxel senses"."""
    return outcome["blocked"] if "blocked" in outcome else "no taxel senses" in outcome["reason"]


def run_sweep(args) -> None:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    variants = [parse_variant(v) for v in (args.variant or ["default"])]
    for _, settings, _ in variants:
        variant_config(settings)  # fail now on a bad setting
    done = {_key(row) for row in load_rows(out) if not row.get("error")}
    tasks = [{"variant": name, "settings": settings, "object": obj, "strategy": strategy, "seed": seed,
              "actions": args.actions, "contact": args.contact}
             for seed in range(args.seeds) for obj in args.objects for name, settings, only in variants
             for strategy in args.strategies if only is None or strategy in only]
    tasks = [t for t in tasks if _key(t) not in done]
    print(f"{len(tasks)} episodes to run ({len(done)} done) on {args.workers} worker(s)", flush=True)
    start = time.perf_counter()
    with (out / "episodes.jsonl").open("a") as log:
        def record(row):
            log.write(json.dumps(row) + "\n")
            log.flush()
            final = row["exploration"][-1]["chamfer_m"] if row.get("exploration") else None
            text = row["error"] or (f"{row['executed']} actions, {row['num_points']} points, final CD "
                                    f"{'-' if final is None else f'{1000 * final:.1f} mm'}")
            print(f"[{time.perf_counter() - start:6.0f} s] {row['variant']:12s} {row['object']:10s} "
                  f"{row['strategy']:7s} seed {row['seed']}: {text} ({row['wall_s']:.0f} s)", flush=True)

        if args.workers == 1:
            for task in tasks:
                record(run_one(task))
        else:
            context = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(max_workers=args.workers, mp_context=context) as pool:
                for future in as_completed([pool.submit(run_one, task) for task in tasks]):
                    record(future.result())


def curves(rows: list[dict], variant: str, strategies) -> dict:
    """Per strategy: {actions: mean Chamfer over seeds of the object-averaged Chamfer}, using the
    objects and seeds that every strategy of the variant ran."""
    from actor_drake.pipeline.evaluation_tables import exploration_table

    rows = [r for r in rows if r["variant"] == variant and not r.get("error")]
    objects = sorted({r["object"] for r in rows})
    pairs = {(r["object"], r["seed"]) for r in rows}
    complete = {p for p in pairs if all(any(r["object"] == p[0] and r["seed"] == p[1] and r["strategy"] == s
                                            for r in rows) for s in strategies)}
    seeds = sorted({s for _, s in complete})
    keep = [r for r in rows if (r["object"], r["seed"]) in complete
            and all((o, r["seed"]) in complete for o in objects)]
    flat = [{"object": r["object"], "strategy": r["strategy"], "seed": r["seed"], **e}
            for r in keep for e in r["exploration"]]
    table = exploration_table(flat, objects, strategies)
    out = {s: {} for s in strategies}
    for row in table:
        if row["object"] == "mean":
            out[row["strategy"]][row["actions"]] = (row["chamfer_mean_m"], row["n"])
    return {"curves": out, "objects": objects, "seeds": seeds, "episodes": len(keep), "table": table}


def ablation_table(rows: list[dict]) -> list[dict]:
    """One row per variant (its NBT episodes against the first variant's random ones, on the
    objects and seeds both ran): NBT's and random's mean final Chamfer (objects averaged,
    each over its seeds with a reconstruction), NBT's reconstructed episodes, points per
    action, blocked share and share of pinches among its executed actions, and the first
    action count at which NBT reaches random's final value."""
    from actor_drake.pipeline.evaluation_tables import TOP_REACHED_M, nbt_against_baselines

    rows = [r for r in rows if not r.get("error")]
    variants = list(dict.fromkeys(r["variant"] for r in rows))
    table = []
    for variant in variants:
        nbt = [r for r in rows if r["variant"] == variant and r["strategy"] == "nbt"]
        random = [dict(r, variant=variant) for r in rows if r["variant"] == variants[0] and r["strategy"] == "random"]
        if not nbt:
            continue
        c = curves(nbt + random, variant, ("nbt", "random") if random else ("nbt",))
        versus = nbt_against_baselines(c["table"], ("nbt", "random")).get("random", {}) if random else {}
        keep = {(r["object"], r["seed"]) for r in nbt} & ({(r["object"], r["seed"]) for r in random} if random else
                                                          {(r["object"], r["seed"]) for r in nbt})
        mine = [r for r in nbt if (r["object"], r["seed"]) in keep]
        executed = [o for r in mine for o in r["outcomes"] if o["outcome"] != "rejected"]
        finals = [r["exploration"][-1]["chamfer_m"] for r in mine if r["exploration"]]
        table.append({"variant": variant, "settings": nbt[0].get("settings", {}), "episodes": len(mine),
                      "reconstructed": sum(f is not None for f in finals),
                      "nbt_final_m": versus.get("nbt_m"), "random_final_m": versus.get("other_m"),
                      "objects_compared": len(versus.get("objects", ())),
                      "actions_to_reach": versus.get("actions_to_reach"),
                      "points_per_action": float(np.mean([o["points"] for o in executed])) if executed else None,
                      "blocked_share": float(np.mean([was_blocked(o) for o in executed])) if executed else None,
                      "pinch_share": float(np.mean([o["kind"] == "pinch" for o in executed])) if executed else None,
                      # Rows written before it was measured lack the top's distance.
                      "top_reached_share": (float(np.mean([r["top_gap_m"] <= TOP_REACHED_M for r in mine]))
                                            if mine and all(r.get("top_gap_m") is not None for r in mine) else None)})
    return table


def summarize(args) -> None:
    rows = load_rows(Path(args.out))
    variants = list(dict.fromkeys(r["variant"] for r in rows))
    for variant in variants:
        vrows = [r for r in rows if r["variant"] == variant and not r.get("error")]
        own = {r["strategy"] for r in vrows}
        # A variant of NBT alone is compared with the baselines of the first variant (their
        # planners do not read NBT's settings).
        borrowed = [dict(r, variant=variant) for r in rows if r["variant"] == variants[0]
                    and r["strategy"] not in own and not r.get("error")]
        vrows = vrows + borrowed
        strategies = [s for s in ("nbt", "random", "uniform") if any(r["strategy"] == s for r in vrows)]
        c = curves(vrows, variant, [s for s in strategies if s != "uniform" or len(
            {r["seed"] for r in vrows if r["strategy"] == "uniform"}) >= len({r["seed"] for r in vrows})])
        print(f"\n{variant}: {c['episodes']} episodes, objects {','.join(c['objects'])}, seeds {c['seeds']}")
        print(f"  {'strategy':8s} " + " ".join(f"CD@{n:<2d} mm" for n in REPORT_ACTIONS)
              + "  pts/action  touch pts  pinch pts  rejected  blocked %  recon from")
        for strategy in strategies:
            curve = c["curves"][strategy]
            cells = " ".join(f"{1000 * curve[n][0]:8.2f}" if n in curve else f"{'-':>8s}" for n in REPORT_ACTIONS)
            outs = [o for r in vrows if r["strategy"] == strategy for o in r["outcomes"]]
            executed = [o for o in outs if o["outcome"] != "rejected"]
            touch = [o["points"] for o in executed if o["kind"] == "touch"]
            pinch = [o["points"] for o in executed if o["kind"] == "pinch"]
            blocked = 100.0 * np.mean([was_blocked(o) for o in executed]) if executed else float("nan")
            # The action after which the episode first had enough points to reconstruct.
            firsts = [r["exploration"][0]["actions"] for r in vrows if r["strategy"] == strategy and r["exploration"]]
            print(f"  {strategy:8s} {cells}  {np.mean([o['points'] for o in executed]):10.1f} "
                  f"{np.mean(touch) if touch else float('nan'):9.1f} {np.mean(pinch) if pinch else float('nan'):9.1f} "
                  f"{len(outs) - len(executed):9d} {blocked:10.1f} {np.mean(firsts) if firsts else float('nan'):11.1f}")
        print(f"  {'object':10s} " + " ".join(f"{s + ' CD@last mm (recon/eps, pts, blocked %)':>44s}" for s in strategies))
        for obj in c["objects"]:
            cells = []
            for strategy in strategies:
                mine = [r for r in vrows if r["object"] == obj and r["strategy"] == strategy]
                finals = [r["exploration"][-1]["chamfer_m"] for r in mine if r["exploration"]]
                finals = [f for f in finals if f is not None]
                mean = f"{1000 * np.mean(finals):6.2f}" if finals else f"{'-':>6s}"
                points = np.mean([r["num_points"] for r in mine]) if mine else float("nan")
                executed = [o for r in mine for o in r["outcomes"] if o["outcome"] != "rejected"]
                blocked = 100.0 * np.mean([was_blocked(o) for o in executed]) if executed else float("nan")
                cells.append(f"{mean} ({len(finals)}/{len(mine)}, {points:5.1f}, {blocked:4.0f})")
            print(f"  {obj:10s} " + " ".join(f"{cell:>44s}" for cell in cells))
        for other, v in nbt_against_baselines(c["table"], strategies).items():
            if v["objects"]:
                print(f"  NBT {1000 * v['nbt_m']:.2f} mm against {other}'s {1000 * v['other_m']:.2f} mm after "
                      f"{v['count']} actions ({len(v['objects'])} objects); reaches it after "
                      f"{v['actions_to_reach'] if v['actions_to_reach'] is not None else 'no count up to the last'}")


def _count(least: int):
    """An argparse type: an integer of at least ``least`` (else a one-line error, exit 2)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < least:
            raise argparse.ArgumentTypeError(f"must be at least {least}, got {value}")
        return value
    return parse


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--objects", type=lambda s: tuple(s.split(",")), default=None,
                        help="test objects (default: the nine, unless --held-out is given) or CATEGORY:FAMILY:SEED (choose settings on the held-out "
                             "families, --held-out, never on the test objects)")
    parser.add_argument("--held-out", type=_count(0), metavar="N", default=0,
                        help="N instances of every category's held-out family (objects.families), after --objects")
    parser.add_argument("--seeds", type=_count(1), default=2)
    parser.add_argument("--strategies", type=lambda s: tuple(s.split(",")), default=("nbt", "random", "uniform"))
    parser.add_argument("--actions", type=_count(1), default=20)
    parser.add_argument("--variant", action="append", help="name:key=value,... (PlannerConfig settings)")
    parser.add_argument("--workers", type=_count(1), default=2)
    parser.add_argument("--contact", choices=("dynamic", "quasi_static"), default="quasi_static",
                        help="contact mode of every episode (default quasi_static)")
    parser.add_argument("--summary", action="store_true", help="print the summary of OUT and exit")
    args = parser.parse_args(argv)
    args.objects = held_out_objects(args.objects, args.held_out)
    if args.summary:
        summarize(args)
    else:
        run_sweep(args)
        summarize(args)


if __name__ == "__main__":
    main()
