"""Aggregate tables of the evaluation (pure functions over the raw rows of
:mod:`actor_drake.pipeline.evaluate`), the paper's numbers, and the headline comparison.

A table is a list of dict rows with fixed keys; values are floats in metres (``_m``),
fractions (``_improvement``, ``_reduction``: 0.45 means 45 % lower than the baseline; the
F-scores ``fscore_5mm``, ``fscore_10mm`` in [0, 1], higher is better),
counts, or None where a cell has no data (never NaN; rows stored before the F-scores existed
give None there).
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from actor_drake.metrics import POSE_LEVELS
from actor_drake.pipeline.evaluate import FSCORE_NAMES, METRIC_NAMES, RECONSTRUCTION_METHODS

#: What the paper reports (``actor.tex``: reconstruction, active exploration and pose results).
PAPER = {
    # ACTOR vs GPIS, averaged over the nine objects: relative reduction of each metric.
    "reconstruction_improvement": {"chamfer": 0.45, "hausdorff": 0.235, "emd": 0.28},
    # TIQF median ADI bounds: instance-level at 20 points, category-level at 120 points.
    "pose_median_adi_bound_m": {"instance": (20, 0.01), "category": (120, 0.02)},
    # TIQF median ADI at least this much lower than ICP and Sparse ICP.
    "pose_reduction_vs_baselines": 0.25,
    "exploration": "NBT improves steadily with actions and beats uniform and random within 20 actions",
}

#: The method the pose baselines are compared against.
POSE_REFERENCE = "tiqf"


def _stats(values) -> dict:
    """n, mean, std, median, quartiles of finite values (None entries when there are none)."""
    v = np.asarray([x for x in values if x is not None], dtype=float)
    if len(v) == 0:
        return {"n": 0, "mean": None, "std": None, "median": None, "q25": None, "q75": None}
    q25, median, q75 = np.percentile(v, [25, 50, 75])
    return {"n": int(len(v)), "mean": float(v.mean()), "std": float(v.std()), "median": float(median),
            "q25": float(q25), "q75": float(q75)}


def _mean_or_none(values) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.mean(v)) if v else None


def _ratio_reduction(ours: float | None, baseline: float | None) -> float | None:
    """``1 - ours / baseline`` (how much lower ours is), None without data."""
    if ours is None or baseline is None or baseline <= 0:
        return None
    return 1.0 - ours / baseline


# --- experiment 1 -----------------------------------------------------------------------------

def reconstruction_table(rows: list[dict], objects) -> list[dict]:
    """Per object: clouds compared (those every method reconstructed), short clouds,
    failures per method, mean and std of each metric per method, and the improvement
    ``1 - ACTOR / GPIS`` of the means; then mean and std of each F-score per method
    (``actor_fscore_5mm``, ``actor_fscore_5mm_std``; no improvement: higher is better, so
    ``1 - ACTOR / GPIS`` does not apply). Last row ``mean``: the per-object means and improvements
    averaged over the objects that have clouds."""
    actor, gpis, hull = "actor", "gpis", "hull"
    # ACTOR and GPIS always; the other baselines when the rows have them.
    present = [m for m in RECONSTRUCTION_METHODS if m in (actor, gpis) or any(row["method"] == m for row in rows)]
    table = []
    for name in objects:
        by_seed: dict[int, dict[str, dict]] = defaultdict(dict)
        failed = dict.fromkeys(present, 0)
        category = None
        for row in rows:
            if row["object"] != name:
                continue
            category = row["category"]
            if row["error"]:
                failed[row["method"]] += 1
            else:
                by_seed[row["seed"]][row["method"]] = row
        complete = [seed for seed, methods in sorted(by_seed.items()) if set(present) <= set(methods)]
        entry = {"object": name, "category": category, "clouds": len(complete),
                 "short_clouds": sum(bool(by_seed[s][actor]["short"]) for s in complete),
                 **{f"{m}_failures": failed[m] for m in present}}
        for method in present:
            for metric in METRIC_NAMES:
                stats = _stats([by_seed[s][method][f"{metric}_m"] for s in complete])
                entry[f"{method}_{metric}_m"] = stats["mean"]
                entry[f"{method}_{metric}_std_m"] = stats["std"]
        for metric in METRIC_NAMES:
            entry[f"{metric}_improvement"] = _ratio_reduction(entry[f"{actor}_{metric}_m"], entry[f"{gpis}_{metric}_m"])
            if hull in present:
                entry[f"{metric}_improvement_vs_hull"] = _ratio_reduction(entry[f"{actor}_{metric}_m"],
                                                                          entry[f"{hull}_{metric}_m"])
        for method in present:
            for name in FSCORE_NAMES:
                stats = _stats([by_seed[s][method].get(name) for s in complete])
                entry[f"{method}_{name}"], entry[f"{method}_{name}_std"] = stats["mean"], stats["std"]
        table.append(entry)
    mean = {"object": "mean", "category": "", "clouds": sum(e["clouds"] for e in table),
            "short_clouds": sum(e["short_clouds"] for e in table),
            **{f"{m}_failures": sum(e[f"{m}_failures"] for e in table) for m in present}}
    for key in table[0] if table else ():
        if key.endswith("_m") or "_improvement" in key or "_fscore_" in key:
            mean[key] = _mean_or_none(e[key] for e in table)
    return table + [mean]


# --- experiment 2 -----------------------------------------------------------------------------

def exploration_table(rows: list[dict], objects, strategies) -> list[dict]:
    """Chamfer vs executed actions per object and strategy over seeds (n, mean, std,
    median, quartiles, mean cloud size), and the mean and std of each F-score over the
    seeds that have it (``fscore_5mm_mean``, ``fscore_5mm_std``). Rows with object ``mean``
    average the objects per seed first (only seeds where every object has a value at that
    action count), so their spread is the spread over seeds of the object-averaged metric."""
    values: dict[tuple, dict[int, float]] = defaultdict(dict)
    fscores: dict[str, dict[tuple, dict[int, float]]] = {name: defaultdict(dict) for name in FSCORE_NAMES}
    points: dict[tuple, list[int]] = defaultdict(list)
    for row in rows:
        if row["chamfer_m"] is None:
            continue
        key = (row["object"], row["strategy"], row["actions"])
        values[key][row["seed"]] = row["chamfer_m"]
        for name in FSCORE_NAMES:
            if row.get(name) is not None:  # rows stored before the F-scores lack them
                fscores[name][key][row["seed"]] = row[name]
        points[key].append(row["num_points"])
    action_counts = sorted({key[2] for key in values})
    table = []

    def add(name, strategy, count, samples, sizes, fscore_samples):
        stats = _stats(samples)
        if stats["n"]:
            fscore_stats = {f: _stats(fscore_samples[f]) for f in FSCORE_NAMES}
            table.append({"object": name, "strategy": strategy, "actions": count,
                          **{f"chamfer_{k}_m" if k != "n" else "n": v for k, v in stats.items()},
                          "num_points_mean": _mean_or_none(sizes),
                          **{f"{f}_{k}": fscore_stats[f][k] for f in FSCORE_NAMES for k in ("mean", "std")}})

    for name in objects:
        for strategy in strategies:
            for count in action_counts:
                key = (name, strategy, count)
                add(name, strategy, count, list(values[key].values()), points[key],
                    {f: list(fscores[f][key].values()) for f in FSCORE_NAMES})
    for strategy in strategies:
        for count in action_counts:
            keys = [(name, strategy, count) for name in objects]
            add("mean", strategy, count, _object_average_per_seed([values[key] for key in keys]),
                [p for key in keys for p in points[key]],
                {f: _object_average_per_seed([fscores[f][key] for key in keys]) for f in FSCORE_NAMES})
    return table


def _object_average_per_seed(per_object: list[dict[int, float]]) -> list[float]:
    """The mean over objects of each seed's values, for the seeds every object has."""
    seeds = set.intersection(*(set(v) for v in per_object)) if per_object else set()
    return [float(np.mean([v[seed] for v in per_object])) for seed in sorted(seeds)]


# --- experiment 3 -----------------------------------------------------------------------------

def pose_table(rows: list[dict], methods) -> list[dict]:
    """Per level, method and point count over all episodes and trials: n, failures,
    median / quartiles / mean of the pose error (ADI), median rotation and translation
    errors, the median error of the model at the true pose (the floor, category-level),
    and the reduction of the reference method's (TIQF's) median against this one's."""
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for row in rows:
        groups[(row["level"], row["method"], row["num_points"])].append(row)
    table = []
    for level in POSE_LEVELS:
        counts = sorted({n for (lvl, _, n) in groups if lvl == level})
        for n in counts:
            reference = _stats(r["adi_m"] for r in groups.get((level, POSE_REFERENCE, n), ()) if not r["error"])
            for method in methods:
                group = groups.get((level, method, n), [])
                if not group:
                    continue
                ok = [r for r in group if not r["error"]]
                stats = _stats(r["adi_m"] for r in ok)
                table.append({
                    "level": level, "method": method, "num_points": n, "n": stats["n"],
                    "failures": len(group) - len(ok),
                    "adi_median_m": stats["median"], "adi_q25_m": stats["q25"], "adi_q75_m": stats["q75"],
                    "adi_mean_m": stats["mean"],
                    "rotation_error_median_deg": _stats(r["rotation_error_deg"] for r in ok)["median"],
                    "translation_error_median_m": _stats(r["translation_error_m"] for r in ok)["median"],
                    "error_at_true_pose_median_m": _stats(r["error_at_true_pose_m"] for r in group)["median"],
                    "seconds_median": _stats(r["seconds"] for r in group)["median"],
                    f"{POSE_REFERENCE}_reduction": (None if method == POSE_REFERENCE
                                                    else _ratio_reduction(reference["median"], stats["median"])),
                })
    return table


#: An action that moves the object more than this breaks the paper's condition (the object stays still).
MOVED_THRESHOLD_M = 0.001
#: An episode "reached the top" when a tactile point lies this near the object's true top.
TOP_REACHED_M = 0.005


def _final_row(rows: list[dict]) -> dict:
    chamfer = _stats(_float_or_none(r["final_chamfer_m"]) for r in rows)
    displacement = [_float_or_none(r.get("max_object_displacement_m")) or 0.0 for r in rows]
    return {"episodes": len(rows), "reconstructed": chamfer["n"],
            "final_chamfer_mean_m": chamfer["mean"], "final_chamfer_median_m": chamfer["median"],
            # Episode rows stored before the F-scores lack them (None, as without a reconstruction).
            **{f"final_{name}_mean": _mean_or_none(_float_or_none(r.get(f"final_{name}")) for r in rows)
               for name in FSCORE_NAMES},
            "num_points_mean": _mean_or_none(_float_or_none(r["num_points"]) for r in rows),
            "moved_episodes": sum(d > MOVED_THRESHOLD_M for d in displacement),
            # Rows stored before these were measured lack them (None).
            "blocked_share_mean": _mean_or_none(_float_or_none(r.get("blocked_share")) for r in rows),
            "top_reached_share": _mean_or_none(None if _float_or_none(r.get("top_gap_m")) is None
                                               else float(_float_or_none(r.get("top_gap_m")) <= TOP_REACHED_M)
                                               for r in rows),
            "add_instance_median_m": _stats(_float_or_none(r.get("add_instance_m")) for r in rows)["median"],
            "max_object_displacement_m": max(displacement, default=None),
            "episode_wall_median_s": _stats(_float_or_none(r.get("episode_wall_s")) for r in rows)["median"],
            "sim_time_median_s": _stats(_float_or_none(r.get("sim_time_s")) for r in rows)["median"],
            "analysis_wall_median_s": _stats(_float_or_none(r.get("analysis_wall_s")) for r in rows)["median"]}


def final_table(episode_rows: list[dict], strategies) -> list[dict]:
    """Per strategy, over all its episodes: the reconstruction Chamfer after the last action
    (mean, median; episodes without a reconstruction are counted, not averaged) and the mean
    F-scores then (``final_fscore_5mm_mean``, over the episodes that have them), the
    tactile points gathered, how many episodes moved their object more than
    :data:`MOVED_THRESHOLD_M` during an action and the most any did, and the median wall
    and robot time of an episode. Unlike the per-action means it needs no action count
    shared by every object."""
    return [{"strategy": strategy, **_final_row([r for r in episode_rows
                                                  if r["strategy"] == strategy and not r.get("error")])}
            for strategy in strategies]


def final_by_object_table(episode_rows: list[dict], objects, strategies) -> list[dict]:
    """:func:`final_table`'s row for each object and strategy (its seeds' episodes)."""
    return [{"object": name, "strategy": strategy,
             **_final_row([r for r in episode_rows if r["object"] == name and r["strategy"] == strategy
                           and not r.get("error")])}
            for name in objects for strategy in strategies]


def gain_calibration_table(gain_rows: list[dict], strategies) -> list[dict]:
    """Per strategy, action kind and blocked state: the actions, and their mean predicted and
    realised gain in bits and in new surface cells (planning.gain_calibration)."""
    table = []
    for strategy in strategies:
        for kind in ("touch", "pinch"):
            for blocked in (False, True):
                mine = [r for r in gain_rows if r["strategy"] == strategy and r["kind"] == kind
                        and _truthy(r["blocked"]) == blocked]
                if not mine:
                    continue
                row = {"strategy": strategy, "kind": kind, "blocked": blocked, "actions": len(mine)}
                for name in ("predicted_gain_bits", "realised_gain_bits", "predicted_new_surface_cells",
                             "realised_new_surface_cells"):
                    row[name] = _mean_or_none(_float_or_none(r.get(name)) for r in mine)
                table.append(row)
    return table


def _truthy(value) -> bool:
    """A bool from a row (CSV rows hold "True" / "False")."""
    return value in (True, "True", "true", 1, "1")


def _float_or_none(value) -> float | None:
    """A number from a row (CSV rows hold strings, empty for none)."""
    return None if value is None or value == "" else float(value)


# --- headline ---------------------------------------------------------------------------------

def nbt_against_baselines(exploration: list[dict], strategies) -> dict:
    """NBT against each other strategy after the last action count, over the objects on
    which both have a reconstruction then (a strategy that never gathers n_min points on
    an object cannot be averaged there): per baseline the ``objects``, the ``count``, the
    mean over those objects of each one's per-object mean Chamfer (``nbt_m``, ``other_m``),
    and ``actions_to_reach``: the first action count at which NBT's mean over the same
    objects is at or below ``other_m`` (None if it never is)."""
    per_object: dict[tuple, dict[int, float]] = defaultdict(dict)
    for row in exploration:
        if row["object"] != "mean":
            per_object[(row["object"], row["strategy"])][row["actions"]] = row["chamfer_mean_m"]
    counts = sorted({count for values in per_object.values() for count in values})
    if "nbt" not in strategies or not counts:
        return {}
    final = counts[-1]
    names = sorted({name for name, _ in per_object})
    out = {}
    for other in strategies:
        if other == "nbt":
            continue
        objects = [n for n in names if final in per_object[(n, "nbt")] and final in per_object[(n, other)]]
        if not objects:
            out[other] = {"objects": [], "count": final, "nbt_m": None, "other_m": None, "actions_to_reach": None}
            continue
        target = float(np.mean([per_object[(n, other)][final] for n in objects]))
        curve = [(count, float(np.mean([per_object[(n, "nbt")][count] for n in objects])))
                 for count in counts if all(count in per_object[(n, "nbt")] for n in objects)]
        out[other] = {"objects": objects, "count": final, "nbt_m": curve[-1][1], "other_m": target,
                      "actions_to_reach": next((count for count, value in curve if value <= target), None)}
    return out


def headline(reconstruction: list[dict], exploration: list[dict], pose: list[dict], strategies,
             methods) -> dict:
    """Our numbers next to the paper's claims (what summary.md and summary.json lead with)."""
    mean = reconstruction[-1]
    out = {"reconstruction": {
        "clouds": mean["clouds"], "short_clouds": mean["short_clouds"],
        "improvement": {m: mean.get(f"{m}_improvement") for m in METRIC_NAMES},
        "improvement_vs_hull": {m: mean.get(f"{m}_improvement_vs_hull") for m in METRIC_NAMES},
        "paper_improvement": dict(PAPER["reconstruction_improvement"]),
        **{f"{method}_mean_m": {m: mean.get(f"{method}_{m}_m") for m in METRIC_NAMES}
           for method in RECONSTRUCTION_METHODS},
        "fscore_mean": {method: {name: mean.get(f"{method}_{name}") for name in FSCORE_NAMES}
                        for method in RECONSTRUCTION_METHODS},
    }}
    averaged = [row for row in exploration if row["object"] == "mean"]
    common = [count for count in sorted({r["actions"] for r in averaged})
              if {r["strategy"] for r in averaged if r["actions"] == count} >= set(strategies)]
    versus = nbt_against_baselines(exploration, strategies)
    explo = {"paper": PAPER["exploration"], "first_actions": None, "final_actions": None,
             "first_chamfer_mean_m": {}, "final_chamfer_mean_m": {}, "final_fscore_mean": {}, "nbt_versus": versus,
             "nbt_lowest_at_final": (all(v["nbt_m"] <= v["other_m"] for v in versus.values())
                                     if versus and all(v["objects"] for v in versus.values()) else None)}
    if common:
        def at(count, key="chamfer_mean_m"):
            return {r["strategy"]: r[key] for r in averaged if r["actions"] == count}
        explo.update(first_actions=common[0], final_actions=common[-1], first_chamfer_mean_m=at(common[0]),
                     final_chamfer_mean_m=at(common[-1]),
                     final_fscore_mean={name: at(common[-1], f"{name}_mean") for name in FSCORE_NAMES})
    out["exploration"] = explo
    out["pose"] = {}
    for level in POSE_LEVELS:
        paper_n, bound = PAPER["pose_median_adi_bound_m"][level]
        rows = [r for r in pose if r["level"] == level and r["adi_median_m"] is not None]
        counts = sorted({r["num_points"] for r in rows})
        if not counts:
            out["pose"][level] = {"num_points": None, "paper_num_points": paper_n, "paper_bound_m": bound}
            continue
        # The paper's point count, or the nearest one the clouds allowed.
        n = min(counts, key=lambda c: (abs(c - paper_n), -c))
        at_n = {r["method"]: r for r in rows if r["num_points"] == n}
        reference = at_n.get(POSE_REFERENCE)
        out["pose"][level] = {
            "num_points": n, "paper_num_points": paper_n, "paper_bound_m": bound,
            "paper_reduction_vs_baselines": PAPER["pose_reduction_vs_baselines"],
            "median_adi_m": {m: at_n[m]["adi_median_m"] for m in methods if m in at_n},
            "tiqf_under_bound": None if reference is None else bool(reference["adi_median_m"] < bound),
            "tiqf_reduction": {m: at_n[m][f"{POSE_REFERENCE}_reduction"] for m in methods
                               if m in at_n and m != POSE_REFERENCE},
        }
    return out
