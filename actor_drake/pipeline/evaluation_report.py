"""Files of ``actor-drake evaluate``: CSV tables, PNG plots, ``summary.md`` and
``summary.json``, and the short table printed at the end.

Written into the output directory:

- ``reconstruction.csv``, ``exploration.csv``, ``pose.csv``, ``final.csv``: the aggregate tables of
  :mod:`actor_drake.pipeline.evaluation_tables`;
- ``episodes.csv``, ``reconstruction_raw.csv``, ``exploration_raw.csv``,
  ``pose_raw.csv``: one row per episode, per reconstructed cloud and method, per episode
  and action count, per pose trial;
- ``reconstruction.png`` (bars per object for CD, HD, EMD), ``exploration.png`` (CD vs
  actions, mean with a +-1 std band over seeds), ``pose.png`` (median ADI vs points with
  the interquartile band, instance- and category-level);
- ``summary.md`` and ``summary.json``.

Beside each Chamfer table, ``summary.md`` has the F-score at 5 and 10 mm (in %) in one of the
same layout; a cell without data (rows stored before the F-scores existed) shows a dash.

Plots draw on ``matplotlib.figure.Figure`` with the Agg canvas (no pyplot state, no display).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from actor_drake.metrics import POSE_LEVELS
from actor_drake.pipeline.evaluate import FSCORE_NAMES, METRIC_NAMES, RECONSTRUCTION_METHODS, Evaluation
from actor_drake.pipeline.evaluation_tables import (
    PAPER,
    exploration_table,
    final_by_object_table,
    final_table,
    gain_calibration_table,
    headline,
    pose_table,
    reconstruction_table,
)

METRIC_LABELS = {"chamfer": "Chamfer", "hausdorff": "Hausdorff", "emd": "EMD"}
#: ``fscore_5mm`` -> ``F@5mm``.
FSCORE_LABELS = {name: f"F@{name.removeprefix('fscore_')}" for name in FSCORE_NAMES}


class _Labels(dict):
    """Method names as the report prints them; a user's strategy by its class name
    (planning.strategy_plugins.strategy_label)."""

    def __missing__(self, name: str) -> str:
        from actor_drake.planning.strategy_plugins import strategy_label

        return strategy_label(name)


METHOD_LABELS = _Labels({"actor": "ACTOR", "gpis": "GPIS", "hull": "convex hull", "input": "input", "tiqf": "TIQF",
                         "icp": "ICP", "sparse-icp": "Sparse ICP", "nbt": "NBT", "uniform": "uniform",
                         "random": "random", "learned": "learned"})


def write_csv(path: Path, rows: list[dict], columns: list[str] | None = None) -> Path:
    """Rows as CSV (None as an empty cell); ``columns`` default to the first row's keys."""
    columns = columns or (list(rows[0]) if rows else [])
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in columns})
    return path


def _figure(rows: int, cols: int, width_in: float, height_in: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(figure)
    return figure, figure.subplots(rows, cols, squeeze=False)


def _colors(names) -> dict:
    """One colour per strategy or method, the same in every panel (matplotlib's cycle would
    shift them in a panel where one has no data)."""
    return {name: f"C{index}" for index, name in enumerate(names)}


def _legend_handles(names, colors: dict, marker: str) -> list:
    from matplotlib.lines import Line2D

    return [Line2D([], [], color=colors[name], marker=marker, label=METHOD_LABELS[name]) for name in names]


def _mm(value) -> float:
    return np.nan if value is None else 1e3 * value  # NaN only as a missing bar in a plot


def plot_reconstruction(table: list[dict], path: Path) -> Path:
    """Grouped bars (ACTOR, GPIS) per object with std whiskers, one panel per metric."""
    figure, axes = _figure(1, 3, 15.0, 4.2)
    names = [row["object"] for row in table]
    x = np.arange(len(names))
    methods = [m for m in RECONSTRUCTION_METHODS if any(f"{m}_chamfer_m" in row for row in table)]
    width = 0.8 / max(1, len(methods))
    for ax, metric in zip(axes[0], METRIC_NAMES):
        for k, method in enumerate(methods):
            means = [_mm(row.get(f"{method}_{metric}_m")) for row in table]
            stds = [_mm(row.get(f"{method}_{metric}_std_m")) for row in table]
            ax.bar(x + (k - 0.5 * (len(methods) - 1)) * width, means, width, yerr=stds, capsize=2,
                   label=METHOD_LABELS[method])
        ax.set_xticks(x, names, rotation=45, ha="right")
        ax.set_ylabel(f"{METRIC_LABELS[metric]} (mm)")
        ax.set_title(METRIC_LABELS[metric])
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].legend()
    figure.suptitle("Reconstruction from tactile clouds: ACTOR vs GPIS, the convex hull and the input (lower is better)")
    figure.savefig(path, dpi=110)
    return path


def plot_exploration(table: list[dict], objects, strategies, path: Path) -> Path:
    """Chamfer vs executed actions, mean and +-1 std band over seeds: one panel per
    object and one for the object average."""
    panels = list(objects) + ["mean"]
    cols = min(4, len(panels))
    rows = int(np.ceil(len(panels) / cols))
    figure, axes = _figure(rows, cols, 4.0 * cols, 3.2 * rows)
    colors = _colors(strategies)
    for index, name in enumerate(panels):
        ax = axes[index // cols][index % cols]
        for strategy in strategies:
            series = sorted((r for r in table if r["object"] == name and r["strategy"] == strategy),
                            key=lambda r: r["actions"])
            if not series:
                continue
            actions = np.array([r["actions"] for r in series])
            mean = np.array([_mm(r["chamfer_mean_m"]) for r in series])
            std = np.array([_mm(r["chamfer_std_m"]) for r in series])
            ax.plot(actions, mean, marker=".", color=colors[strategy], label=METHOD_LABELS[strategy])
            ax.fill_between(actions, mean - std, mean + std, color=colors[strategy], alpha=0.2)
        ax.set_title("average over objects" if name == "mean" else name)
        ax.set_xlabel("actions")
        ax.set_ylabel("Chamfer (mm)")
        ax.grid(alpha=0.3)
    for index in range(len(panels), rows * cols):
        axes[index // cols][index % cols].set_visible(False)
    axes[0][0].legend(handles=_legend_handles(strategies, colors, marker="."))
    figure.suptitle("Active exploration: reconstruction Chamfer vs number of actions (mean +- std over seeds)")
    figure.savefig(path, dpi=110)
    return path


def plot_gain_calibration(gain_rows: list[dict], strategies, path: Path) -> Path:
    """Every action's realised against predicted gain (bits; new surface cells), one colour
    per strategy, blocked actions as crosses, with the line where they agree."""
    figure, axes = _figure(1, 2, 10.0, 4.2)
    colors = _colors(strategies)
    units = (("gain_bits", "gain (bits)"), ("new_surface_cells", "new surface cells"))
    for ax, (unit, label) in zip(axes[0], units):
        top = 0.0
        for strategy in strategies:
            for blocked, marker in ((False, "."), (True, "x")):
                mine = [r for r in gain_rows if r["strategy"] == strategy and bool(r["blocked"]) == blocked
                        and r.get(f"predicted_{unit}") is not None]
                if not mine:
                    continue
                x = np.array([r[f"predicted_{unit}"] for r in mine], dtype=float)
                y = np.array([r[f"realised_{unit}"] for r in mine], dtype=float)
                top = max(top, float(np.nanmax(np.r_[x, y])))
                ax.scatter(x, y, s=10, marker=marker, color=colors[strategy], alpha=0.5)
        ax.plot([0.0, top], [0.0, top], color="0.4", linewidth=1.0)
        ax.set_xlabel(f"predicted {label}")
        ax.set_ylabel(f"realised {label}")
        ax.grid(alpha=0.3)
    axes[0][0].legend(handles=_legend_handles(strategies, colors, marker="."))
    figure.suptitle("Gain calibration: what each action was predicted to gain and what it gained (x: blocked)")
    figure.savefig(path, dpi=110)
    return path


def plot_pose(table: list[dict], methods, path: Path) -> Path:
    """Median ADI vs tactile points with the interquartile band, per level."""
    figure, axes = _figure(1, 2, 11.0, 4.2)
    titles = {"instance": "instance-level (true model)", "category": "category-level (reconstruction, with scale)"}
    colors = _colors(methods)
    for ax, level in zip(axes[0], POSE_LEVELS):
        for method in methods:
            series = sorted((r for r in table if r["level"] == level and r["method"] == method
                             and r["adi_median_m"] is not None), key=lambda r: r["num_points"])
            if not series:
                continue
            n = np.array([r["num_points"] for r in series])
            ax.plot(n, [_mm(r["adi_median_m"]) for r in series], marker="o", color=colors[method],
                    label=METHOD_LABELS[method])
            ax.fill_between(n, [_mm(r["adi_q25_m"]) for r in series], [_mm(r["adi_q75_m"]) for r in series],
                            color=colors[method], alpha=0.2)
        floor = sorted((r for r in table if r["level"] == level and r["method"] == methods[0]
                        and r["error_at_true_pose_median_m"]), key=lambda r: r["num_points"])
        if floor:
            ax.plot([r["num_points"] for r in floor], [_mm(r["error_at_true_pose_median_m"]) for r in floor],
                    "k:", label="model at the true pose")
        paper_n, bound = PAPER["pose_median_adi_bound_m"][level]
        ax.axhline(1e3 * bound, color="grey", linestyle="--", linewidth=1, label=f"paper bound (at {paper_n} points)")
        ax.set_title(titles[level])
        ax.set_xlabel("tactile points")
        ax.set_ylabel("ADI (mm)")
        ax.grid(alpha=0.3)
        ax.legend()
    figure.suptitle("Pose estimation: median ADI vs number of tactile points (band: interquartile range)")
    figure.savefig(path, dpi=110)
    return path


def _pct(value) -> str:
    return "-" if value is None else f"{100 * value:.1f} %"


def _fscores_text(row: dict, key: str = "{}") -> str:
    """The row's F-scores as ``61.2 / 88.0`` (%, in :data:`FSCORE_NAMES` order; a dash for none);
    ``key`` turns a name into the row's key (``"final_{}_mean"``)."""
    return " / ".join("-" if row.get(key.format(name)) is None else f"{100 * row[key.format(name)]:.1f}"
                      for name in FSCORE_NAMES)


def _mm_text(value) -> str:
    return "-" if value is None else f"{1e3 * value:.2f}"


def _count_text(value) -> str:
    return "-" if value is None else f"{value:.0f}"


def _seconds_text(value) -> str:
    return "-" if value is None else f"{value:.1f}"


def _settings(evaluation: Evaluation) -> dict:
    config = evaluation.config
    settings = config.summary_settings()
    settings.update(max_initial_rotation_deg=float(np.degrees(config.max_initial_rotation_rad)),
                    episodes=len(evaluation.outcomes), workers=evaluation.workers,
                    wall_time_s=evaluation.wall_time_s)
    return settings


def _episode_hours(evaluation: Evaluation) -> float:
    """The episodes' own simulation and analysis wall time, summed, in hours (what the run
    would take on one worker; a rerun that reuses the episodes takes seconds)."""
    return sum((row.get("episode_wall_s") or 0.0) + (row.get("analysis_wall_s") or 0.0)
               for row in evaluation.episode_rows) / 3600.0


def summary_markdown(evaluation: Evaluation, tables: dict, head: dict) -> str:
    """The human summary: settings, then each experiment next to the paper's claim."""
    config = evaluation.config
    lines = ["# ACTOR evaluation in simulation", ""]
    lines += _settings_lines(evaluation)
    lines += _reconstruction_section(tables["reconstruction"], head["reconstruction"], config)
    lines += _exploration_section(tables, head["exploration"], config)
    lines += _pose_section(tables["pose"], head["pose"], config)
    lines += ["Files: `reconstruction.csv`, `exploration.csv`, `pose.csv`, `final.csv` (aggregates), `episodes.csv`, "
              "`reconstruction_raw.csv`, `exploration_raw.csv`, `pose_raw.csv` (raw rows), `*.png` (plots)."]
    return "\n".join(lines) + "\n"


def _settings_lines(evaluation: Evaluation) -> list[str]:
    """The summary's head: what ran, how long it took, and the failed episodes."""
    config = evaluation.config
    settings = _settings(evaluation)
    lines = [f"- mode: {'quick (CI)' if config.quick else 'full'}; objects: {', '.join(config.objects)}",
             f"- seeds: {config.seeds}; strategies: {', '.join(config.strategies)}; actions per episode: "
             f"{config.explore.actions}; episodes: {settings['episodes']} on {evaluation.workers} worker(s)",
             f"- wall time: {evaluation.wall_time_s / 60:.1f} min for this run; the episodes' own wall time "
             f"(simulation and analyses, episodes reused from an earlier run included) sums to "
             f"{_episode_hours(evaluation):.2f} worker-hours; analysis seed {config.seed}; weights: "
             f"{config.explore.reconstruction.weights or 'shipped'}{_test_time_options(config)}",
             f"- pose: {config.pose_trials} trials per episode and point count, initial error up to "
             f"{settings['max_initial_rotation_deg']:.0f} deg and {100 * config.max_initial_translation_m:.0f} cm",
             ""]
    failures = evaluation.failures
    if failures:
        lines += [f"**{len(failures)} episode(s) failed** (left out of every table):", ""]
        lines += [f"- {f['object']} {f['strategy']} seed {f['seed']}: {f['error']}" for f in failures] + [""]
    return lines


def _reconstruction_section(table: list[dict], rec: dict, config) -> list[str]:
    """Experiment 1: the distances per object and method, the improvements, the F-scores."""
    lines = ["## 1. Reconstruction: ACTOR vs GPIS, the convex hull of the input, and the input", "",
             f"{rec['clouds']} clouds of 100 to 120 points (the final clouds of the NBT episodes, cut to a random "
             f"size in [{config.cloud_min_points}, {config.cloud_max_points}]); {rec['short_clouds']} had fewer than "
             f"{config.cloud_min_points} points and were used whole (column `short`). Hull: 2048 points on the "
             "convex hull of the input; input: the cloud itself. Distances in mm.", "",
             "| object | clouds (short) | ACTOR CD | GPIS CD | hull CD | input CD | ACTOR HD | GPIS HD "
             "| ACTOR EMD | GPIS EMD | hull EMD | CD lower (GPIS) | HD lower | EMD lower | CD lower (hull) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for row in table:
        cells = [f"{row['clouds']} ({row['short_clouds']})"]
        cells += [_mm_text(row.get(f"{method}_chamfer_m")) for method in RECONSTRUCTION_METHODS]
        cells += [_mm_text(row.get(f"{method}_hausdorff_m")) for method in ("actor", "gpis")]
        cells += [_mm_text(row.get(f"{method}_emd_m")) for method in ("actor", "gpis", "hull")]
        cells += [_pct(row.get(f"{m}_improvement")) for m in METRIC_NAMES]
        cells.append(_pct(row.get("chamfer_improvement_vs_hull")))
        lines.append(f"| {row['object']} | " + " | ".join(cells) + " |")
    paper = rec["paper_improvement"]
    lines += ["", "Average relative improvement over GPIS (mean over objects of 1 - ACTOR / GPIS): "
              + ", ".join(f"{METRIC_LABELS[m]} {_pct(rec['improvement'][m])} (paper {_pct(paper[m])})"
                          for m in METRIC_NAMES) + "; over the convex hull of the input: "
              + ", ".join(f"{METRIC_LABELS[m]} {_pct((rec.get('improvement_vs_hull') or {}).get(m))}"
                          for m in METRIC_NAMES) + ".", ""]
    return lines + _fscore_reconstruction_lines(table)


def _exploration_section(tables: dict, explo: dict, config) -> list[str]:
    """Experiment 2: the strategies' Chamfer curves, their final reconstructions, NBT against each."""
    lines = _exploration_curve_lines(tables["exploration"], explo, config)
    lines += _final_reconstruction_lines(tables["final"], tables["final_by_object"], config)
    if explo["nbt_versus"]:
        lines += _nbt_versus_lines(explo)
    lines += gain_calibration_lines(tables.get("gain_calibration", []))
    lines.append("")
    return lines


def _exploration_curve_lines(table: list[dict], explo: dict, config) -> list[str]:
    """The Chamfer (and F-scores) after the first and the last action count every strategy reached."""
    lines = ["## 2. Active exploration", "",
             f"Reconstruction Chamfer (mm, mean over objects, then mean +- std over seeds) after the first and the "
             f"last action count that every strategy reached. Paper: {explo['paper']}.", ""]
    first, final = explo["first_actions"], explo["final_actions"]
    if first is None:  # the message stands where the table would
        return lines + ["No action count at which every object had a reconstruction under every strategy "
                        f"(more than n_min tactile points, from the {config.explore.reconstruct_from_action}th action on); "
                        "per-object values are in `exploration.csv`, final ones in `episodes.csv`."]
    lines += ["| strategy | " + f"CD after {first} | CD after {final} |", "|---|---|---|"]
    averaged = {(r["strategy"], r["actions"]): r for r in table if r["object"] == "mean"}
    for strategy in config.strategies:
        cells = []
        for count in (first, final):
            row = averaged.get((strategy, count))
            cells.append("-" if row is None else
                         f"{_mm_text(row['chamfer_mean_m'])} +- {_mm_text(row['chamfer_std_m'])} (n {row['n']})")
        lines.append(f"| {METHOD_LABELS[strategy]} | " + " | ".join(cells) + " |")
    return lines + _fscore_exploration_lines(averaged, config.strategies, first, final)


def _final_reconstruction_lines(final: list[dict], final_by_object: list[dict], config) -> list[str]:
    """After the last action: per strategy over all episodes, then per object."""
    lines = ["", "After the last action, over all episodes of each strategy (Chamfer in mm; episodes whose "
             "cloud never exceeded n_min points have no reconstruction):", "",
             "| strategy | episodes | reconstructed | final CD mean | final CD median | tactile points "
             "| episodes moving the object > 1 mm (max, mm) | episode wall s (robot s), median | analysis wall s, median |",
             "|---|---|---|---|---|---|---|---|---|"]
    for row in final:
        lines.append(f"| {METHOD_LABELS[row['strategy']]} | {row['episodes']} | {row['reconstructed']} | "
                     f"{_mm_text(row['final_chamfer_mean_m'])} | {_mm_text(row['final_chamfer_median_m'])} "
                     f"| {_count_text(row['num_points_mean'])} "
                     f"| {row['moved_episodes']} ({_mm_text(row['max_object_displacement_m'])}) "
                     f"| {_seconds_text(row['episode_wall_median_s'])} ({_seconds_text(row['sim_time_median_s'])}) "
                     f"| {_seconds_text(row['analysis_wall_median_s'])} |")
    lines += ["", "Per object after the last action: mean final Chamfer over the seeds with a reconstruction, mm "
              "(episodes reconstructed of all, mean tactile points):", "",
              "| object | " + " | ".join(METHOD_LABELS[s] for s in config.strategies) + " |",
              "|---|" + "---|" * len(config.strategies)]
    by_object = {(r["object"], r["strategy"]): r for r in final_by_object}
    for name in config.objects:
        cells = [by_object[(name, strategy)] for strategy in config.strategies]
        lines.append(f"| {name} | " + " | ".join(
            f"{_mm_text(c['final_chamfer_mean_m'])} ({c['reconstructed']}/{c['episodes']}, "
            f"{_count_text(c['num_points_mean'])})" for c in cells) + " |")
    return (lines + _fscore_final_lines(by_object, final, config.objects, config.strategies)
            + _reach_lines(by_object, config.objects, config.strategies))


def _share_text(value) -> str:
    return "-" if value is None else f"{100.0 * float(value):.0f} %"


def _reach_lines(by_object: dict, objects, strategies) -> list[str]:
    """Per object and strategy: the share of actions blocked by something no taxel senses,
    and of episodes with a tactile point within 5 mm of the object's true top."""
    lines = ["", "Per object: actions stopped by something no taxel senses (blocked) / episodes with a tactile "
                 "point within 5 mm of the true top / median ADD (mm) of the explore job's own instance-level pose "
                 "(the known model, global search, no initial guess):", "",
             "| object | " + " | ".join(METHOD_LABELS[s] for s in strategies) + " |",
             "|---|" + "---|" * len(strategies)]
    for name in objects:
        lines.append(f"| {name} | " + " | ".join(
            f"{_share_text(by_object[(name, s)].get('blocked_share_mean'))} / "
            f"{_share_text(by_object[(name, s)].get('top_reached_share'))} / "
            f"{_mm_text(by_object[(name, s)].get('add_instance_median_m'))}" for s in strategies) + " |")
    return lines


def gain_calibration_lines(table: list[dict]) -> list[str]:
    """The gain calibration table (mean predicted and realised gain per kind and blocked state)."""
    if not table:
        return []
    lines = ["", "Gain calibration: each action's gain as the planner predicted it on the grid it chose on, and "
                 "what integrating its result gained (bits of entropy; new surface cells, expected hits on cells "
                 "not yet believed occupied against cells that became occupied). `gain_calibration.png`, "
                 "`gains_raw.csv`.", "",
             "| strategy | kind | blocked | actions | predicted bits | realised bits | predicted new cells "
             "| realised new cells |",
             "|---|---|---|---:|---:|---:|---:|---:|"]
    for row in table:
        lines.append(f"| {METHOD_LABELS.get(row['strategy'], row['strategy'])} | {row['kind']} | "
                     f"{'yes' if row['blocked'] else 'no'} | {row['actions']} | "
                     + " | ".join("-" if row[k] is None else f"{row[k]:.2f}" for k in
                                  ("predicted_gain_bits", "realised_gain_bits", "predicted_new_surface_cells",
                                   "realised_new_surface_cells")) + " |")
    return lines


def _nbt_versus_lines(explo: dict) -> list[str]:
    """NBT against each baseline after the last action, and whether it has the lowest Chamfer."""
    lines = ["", "NBT against each baseline after the last action, over the objects on which both have a "
                 "reconstruction then (mean over objects of the per-object mean Chamfer over seeds):", "",
             "| baseline | actions | objects | NBT CD | baseline CD | NBT reaches the baseline's CD after |",
             "|---|---|---|---|---|---|"]
    for other, v in explo["nbt_versus"].items():
        reach = "-" if v["actions_to_reach"] is None else f"{v['actions_to_reach']} actions"
        lines.append(f"| {METHOD_LABELS[other]} | {v['count']} | {len(v['objects'])} | {_mm_text(v['nbt_m'])} "
                     f"| {_mm_text(v['other_m'])} | {reach} |")
    if explo["nbt_lowest_at_final"] is not None:
        lines += ["", f"NBT {'has' if explo['nbt_lowest_at_final'] else 'does not have'} the lowest mean Chamfer "
                      "against every baseline. Per-object curves: `exploration.csv`, `exploration.png`."]
    return lines


def _pose_section(table: list[dict], claims: dict, config) -> list[str]:
    """Experiment 3: the median ADI per level, point count and method, next to the paper's claim."""
    lines = ["## 3. Pose: TIQF vs ICP vs Sparse ICP", "",
             "Median ADI (mm) [interquartile range] over episodes and trials. Instance-level: the paper's ADI with "
             "the true model. Category-level: the model is the episode's reconstruction (in O) with per-axis scale "
             "estimated; the error is the mean distance from the true surface to the nearest point of the placed "
             "model, which equals ADI for the true model and cannot fall below the reconstruction's own error "
             "(`model at true pose`).", ""]
    for level in POSE_LEVELS:
        lines += _pose_level_table(level, [r for r in table if r["level"] == level], config.pose_methods)
        lines += _pose_claim_lines(claims[level])
    return lines


def _pose_level_table(level: str, level_rows: list[dict], methods) -> list[str]:
    """One level's table: a row per point count, a cell per method, TIQF's reductions."""
    lines = [f"**{level}-level**", "", "| points | " + " | ".join(METHOD_LABELS[m] for m in methods)
             + " | model at true pose | TIQF lower than " + ", ".join(
                 METHOD_LABELS[m] for m in methods if m != "tiqf") + " |",
             "|---|" + "---|" * (len(methods) + 2)]
    for n in sorted({r["num_points"] for r in level_rows}):
        by_method = {r["method"]: r for r in level_rows if r["num_points"] == n}
        cells = []
        for method in methods:
            r = by_method.get(method)
            cells.append("-" if r is None or r["adi_median_m"] is None else
                         f"{_mm_text(r['adi_median_m'])} [{_mm_text(r['adi_q25_m'])}, {_mm_text(r['adi_q75_m'])}]")
        any_row = next(iter(by_method.values()))
        cells.append(_mm_text(any_row["error_at_true_pose_median_m"]) if level == "category" else "0")
        cells.append(", ".join(_pct(by_method[m]["tiqf_reduction"]) for m in methods
                               if m != "tiqf" and m in by_method))
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    return lines


def _pose_claim_lines(claim: dict) -> list[str]:
    """The paper's pose claim for one level, and ours."""
    if claim.get("num_points") is None:
        return ["", "No scene was large enough for this level.", ""]
    tiqf = claim["median_adi_m"].get("tiqf")
    return ["", f"Paper: TIQF median ADI under {100 * claim['paper_bound_m']:.0f} cm at "
                f"{claim['paper_num_points']} points and at least "
                f"{100 * claim['paper_reduction_vs_baselines']:.0f} % lower than the baselines. Ours at "
                f"{claim['num_points']} points: {_mm_text(tiqf)} mm ("
                f"{'under' if claim['tiqf_under_bound'] else 'not under'} the bound), lower by "
                + ", ".join(f"{_pct(v)} than {METHOD_LABELS[m]}" for m, v in claim["tiqf_reduction"].items())
                + ".", ""]


def _fscore_header() -> str:
    return " / ".join(FSCORE_LABELS[name] for name in FSCORE_NAMES)


def _fscore_reconstruction_lines(table: list[dict]) -> list[str]:
    """Experiment 1's F-scores, per object and method, over the clouds of the Chamfer table."""
    lines = [f"F-score ({_fscore_header()}, %, higher is better): the harmonic mean of precision (the share of "
             "reconstruction points within that distance of the true surface samples) and recall (the share of "
             "true samples within it of the reconstruction); mean over the same clouds.", "",
             "| object | " + " | ".join(f"{METHOD_LABELS[m]} {_fscore_header()}" for m in RECONSTRUCTION_METHODS)
             + " |", "|---|" + "---|" * len(RECONSTRUCTION_METHODS)]
    for row in table:
        cells = [_fscores_text(row, f"{method}_{{}}") for method in RECONSTRUCTION_METHODS]
        lines.append(f"| {row['object']} | " + " | ".join(cells) + " |")
    return lines + [""]


def _fscore_exploration_lines(averaged: dict, strategies, first: int, final: int) -> list[str]:
    """Experiment 2's F-scores after the first and last common action count (object means)."""
    lines = ["", f"F-score ({_fscore_header()}, %, mean over objects, then mean over seeds) at the same action "
                 "counts:", "", f"| strategy | after {first} | after {final} |", "|---|---|---|"]
    for strategy in strategies:
        cells = [_fscores_text(averaged.get((strategy, count), {}), "{}_mean") for count in (first, final)]
        lines.append(f"| {METHOD_LABELS[strategy]} | " + " | ".join(cells) + " |")
    return lines


def _fscore_final_lines(by_object: dict, final: list[dict], objects, strategies) -> list[str]:
    """Experiment 2's F-scores after the last action, per object and over all episodes."""
    lines = ["", f"F-score after the last action ({_fscore_header()}, %, mean over the seeds with a "
                 "reconstruction), per object and over all episodes of each strategy:", "",
             "| object | " + " | ".join(METHOD_LABELS[s] for s in strategies) + " |",
             "|---|" + "---|" * len(strategies)]
    for name in objects:
        lines.append(f"| {name} | " + " | ".join(_fscores_text(by_object[(name, s)], "final_{}_mean")
                                                  for s in strategies) + " |")
    overall = {row["strategy"]: row for row in final}
    lines.append("| all | " + " | ".join(_fscores_text(overall.get(s, {}), "final_{}_mean") for s in strategies) + " |")
    return lines


def short_table(head: dict, wall_time_s: float) -> str:
    """The few lines printed at the end of ``evaluate``."""
    rec = head["reconstruction"]
    lines = [f"evaluation finished in {wall_time_s / 60:.1f} min",
             "experiment               ours            paper"]
    for metric in METRIC_NAMES:
        lines.append(f"ACTOR vs GPIS {METRIC_LABELS[metric]:10s} {_pct(rec['improvement'][metric]):>8s} lower"
                     f"    {_pct(rec['paper_improvement'][metric])} lower")
    fscores = rec.get("fscore_mean", {})
    for name in FSCORE_NAMES:
        lines.append(f"ACTOR vs GPIS {FSCORE_LABELS[name]:10s} {_pct(fscores.get('actor', {}).get(name)):>8s} vs "
                     f"{_pct(fscores.get('gpis', {}).get(name))}")
    explo = head["exploration"]
    for strategy, value in explo["final_chamfer_mean_m"].items():
        lines.append(f"CD after {explo['final_actions']} actions {METHOD_LABELS[strategy]:8s} {_mm_text(value):>6s} mm")
    for other, v in explo.get("nbt_versus", {}).items():
        lines.append(f"NBT {_mm_text(v['nbt_m']):>6s} vs {METHOD_LABELS[other]} {_mm_text(v['other_m']):>6s} mm after "
                     f"{v['count']} ({len(v['objects'])} objects); reaches it in "
                     f"{v['actions_to_reach'] if v['actions_to_reach'] is not None else '-'} actions")
    for row in head.get("final", ()):
        lines.append(f"final CD {METHOD_LABELS[row['strategy']]:8s} {_mm_text(row['final_chamfer_mean_m']):>6s} mm "
                     f"({row['reconstructed']}/{row['episodes']} episodes reconstructed), "
                     f"{_fscore_header()} {_fscores_text(row, 'final_{}_mean')} %")
    for level, claim in head["pose"].items():
        if claim.get("num_points") is None:
            continue
        tiqf = claim["median_adi_m"].get("tiqf")
        lines.append(f"TIQF {level:8s} ADI @{claim['num_points']:3d}  {_mm_text(tiqf):>6s} mm"
                     f"       < {1e3 * claim['paper_bound_m']:.0f} mm @{claim['paper_num_points']}")
    return "\n".join(lines)


def write_report(evaluation: Evaluation, out_dir: str | Path) -> tuple[dict[str, Path], dict]:
    """Write every file of the evaluation into ``out_dir``; return their paths and the
    summary dictionary (as in ``summary.json``)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    config = evaluation.config
    tables = {
        "reconstruction": reconstruction_table(evaluation.reconstruction_rows, config.objects),
        "exploration": exploration_table(evaluation.exploration_rows, config.objects, config.strategies),
        "pose": pose_table(evaluation.pose_rows, config.pose_methods),
        "final": final_table(evaluation.episode_rows, config.strategies),
        "final_by_object": final_by_object_table(evaluation.episode_rows, config.objects, config.strategies),
        "gain_calibration": gain_calibration_table(evaluation.gain_rows, config.strategies),
    }
    head = headline(tables["reconstruction"], tables["exploration"], tables["pose"], config.strategies,
                    config.pose_methods)
    head["final"] = tables["final"]
    paths = {name: write_csv(out / f"{name}.csv", rows) for name, rows in tables.items()}
    paths["episodes"] = write_csv(out / "episodes.csv", evaluation.episode_rows)
    for name in ("reconstruction", "exploration", "pose"):
        paths[f"{name}_raw"] = write_csv(out / f"{name}_raw.csv", getattr(evaluation, f"{name}_rows"))
    paths["reconstruction_plot"] = plot_reconstruction(tables["reconstruction"], out / "reconstruction.png")
    paths["exploration_plot"] = plot_exploration(tables["exploration"], config.objects, config.strategies,
                                                 out / "exploration.png")
    paths["pose_plot"] = plot_pose(tables["pose"], config.pose_methods, out / "pose.png")
    paths["gains_raw"] = write_csv(out / "gains_raw.csv", evaluation.gain_rows)
    paths["gain_calibration_plot"] = plot_gain_calibration(evaluation.gain_rows, config.strategies,
                                                           out / "gain_calibration.png")
    summary = {"settings": _settings(evaluation), "paper": PAPER, "headline": head,
               "failures": evaluation.failures, "tables": tables}
    paths["summary_json"] = out / "summary.json"
    paths["summary_json"].write_text(json.dumps(summary, indent=1, default=_json_default))
    paths["summary_md"] = out / "summary.md"
    paths["summary_md"].write_text(summary_markdown(evaluation, tables, head))
    return paths, summary


def _json_default(value):
    if isinstance(value, (np.integer, np.floating, np.bool_)):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def _test_time_options(config) -> str:
    """The network's test-time options where they are not the default (for the summary)."""
    from actor_drake.reconstruction.inference import CANONICAL_ASPECT, YAW_HYPOTHESES

    r = config.explore.reconstruction
    canonical, yaw = r.canonical_aspect, r.yaw_hypotheses
    options = [name for name, on in (
        ("canonical aspect" if canonical else "no canonical aspect", canonical not in (None, CANONICAL_ASPECT)),
        (f"{yaw} yaw hypotheses", yaw not in (None, YAW_HYPOTHESES))) if on]
    return f" ({', '.join(options)})" if options else ""
