"""Results report: ``docs/results.md`` written from stored results, and the README's one
summary table copied from it. No figure in the results is typed by hand.

    python -m benchmarks report --evaluation dynamic=runs/eval_dyn [--evaluation quasi-static=runs/eval_qs]
        [--contact-modes runs/contact_modes] [--reconstruction runs/bench_reconstruction.json]
    python -m benchmarks report --quick        # runs actor-drake evaluate --quick into a temp folder first

Sources (each optional, at least one):

- ``--evaluation [LABEL=]DIR`` (repeatable): an ``actor-drake evaluate --out DIR`` folder; its
  ``summary.json`` (settings, headline, tables) and its PNG plots, copied into ``docs/results/``;
- ``--contact-modes DIR``: ``python -m benchmarks contact_modes --out DIR``'s ``summary.json``;
- ``--reconstruction FILE``: ``python -m benchmarks.bench_reconstruction --quick --json FILE``.

The document's header names the package version, the date and the machine writing it; each
section names the command that produced its figures (recorded in the JSON, or rebuilt from
evaluate's recorded settings). The summary table (the paper's claims against the first
evaluation's, one column per evaluation) is written into the README between
:data:`BEGIN_MARKER` and :data:`END_MARKER`. A missing folder or file, or a README without
the markers, is one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import datetime
import importlib.metadata
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

PROG = "python -m benchmarks report"
REPO = Path(__file__).resolve().parents[1]
BEGIN_MARKER = "<!-- results-summary:begin (written by python -m benchmarks report from docs/results.md; do not edit) -->"
END_MARKER = "<!-- results-summary:end -->"
#: evaluate's plots, copied beside the document as ``<label>-<name>``.
EVALUATION_PLOTS = ("reconstruction.png", "exploration.png", "pose.png")
STRATEGY_LABELS = {"nbt": "NBT", "uniform": "uniform", "random": "random"}
POSE_LABELS = {"tiqf": "TIQF", "icp": "ICP", "sparse-icp": "Sparse ICP"}
#: The claims the paper states in words (the rest are in evaluate's ``summary.json``).
PAPER_POINTS_PER_ACTION = "about 5"
PAPER_NBT_REACHES_RANDOM = "within 15 actions"
PAPER_EPISODE_TIME = "5 to 7 min (real robot)"


class ReportError(Exception):
    """Bad input: printed as one line, exit status 2."""


@dataclass(frozen=True)
class Source:
    """One stored result: what the user named, the JSON it holds and when it was written."""

    label: str
    path: str
    data: dict
    written: str


# ---------------------------------------------------------------- reading the sources

def _written(path: Path) -> str:
    return datetime.datetime.fromtimestamp(path.stat().st_mtime).strftime("%Y-%m-%d")


def _read_json(path: Path, what: str, hint: str) -> dict:
    if not path.is_file():
        raise ReportError(f"{what}: no {path.name} in {path.parent} ({hint})")
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise ReportError(f"{what}: {path} is not readable JSON ({error})") from None


def split_label(text: str) -> tuple[str | None, str]:
    """``dynamic=runs/eval`` -> ``("dynamic", "runs/eval")``; a bare path has no label."""
    label, sep, path = text.partition("=")
    return (label.strip(), path) if sep and label.strip() and "/" not in label else (None, text)


def load_evaluation(text: str) -> Source:
    label, folder = split_label(text)
    summary = _read_json(Path(folder) / "summary.json", f"--evaluation {text}",
                         f"run actor-drake evaluate --out {folder} first")
    if "settings" not in summary or "headline" not in summary:
        raise ReportError(f"--evaluation {text}: {folder}/summary.json is not evaluate's (no settings or headline)")
    contact = summary["settings"].get("contact", "dynamic").replace("_", "-")
    return Source(label or contact, folder, summary, _written(Path(folder) / "summary.json"))


def load_contact_modes(folder: str) -> Source:
    summary = _read_json(Path(folder) / "summary.json", f"--contact-modes {folder}",
                         f"run python -m benchmarks contact_modes --out {folder} first")
    if "overall" not in summary:
        raise ReportError(f"--contact-modes {folder}: {folder}/summary.json is not the contact-modes benchmark's")
    return Source("contact modes", folder, summary, _written(Path(folder) / "summary.json"))


def load_reconstruction(file: str) -> Source:
    path = Path(file)
    if path.is_dir():
        raise ReportError(f"--reconstruction {file}: a folder; give the file of bench_reconstruction --json FILE")
    data = _read_json(path, f"--reconstruction {file}",
                      f"run python -m benchmarks.bench_reconstruction --quick --json {file} first")
    if "groups" not in data.get("summary", {}):
        raise ReportError(f"--reconstruction {file}: not the JSON of bench_reconstruction's tables "
                          "(an A/B comparison's JSON has no tables)")
    return Source("reconstruction", file, data, _written(path))


def load_pipeline(file: str) -> Source:
    """``python -m benchmarks pipeline --json FILE``: the episode's phase split per path."""
    path = Path(file)
    data = _read_json(path, f"--pipeline {file}", f"run python -m benchmarks pipeline --json {file} first")
    if "rows" not in data:
        raise ReportError(f"--pipeline {file}: not the pipeline benchmark's JSON (no rows)")
    return Source("pipeline", file, data, _written(path))


def load_ablation(folder: str) -> Source:
    """``python -m benchmarks.ablate_nbt --out FOLDER``'s episode lines."""
    path = Path(folder) / "episodes.jsonl"
    if not path.is_file():
        raise ReportError(f"--ablation {folder}: no episodes.jsonl (run python -m benchmarks.ablate_nbt --out {folder} first)")
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    if not rows:
        raise ReportError(f"--ablation {folder}: no episodes in it")
    return Source("ablation", folder, {"rows": rows}, _written(path))


def load_soak(file: str) -> Source:
    """The soak's JSON lines (``python -m benchmarks soak --out FILE``), the records of the
    settings most of them share."""
    path = Path(file)
    if not path.is_file():
        raise ReportError(f"--soak {file}: no such file (run python -m benchmarks soak --out {file} first)")
    records = []
    for line in path.read_text().splitlines():
        try:
            records.append(json.loads(line))
        except ValueError:
            continue  # a torn last line
    records = [r for r in records if isinstance(r, dict) and "settings" in r]
    if not records:
        raise ReportError(f"--soak {file}: no soak episodes in it")
    settings = max((r["settings"] for r in records), key=lambda x: sum(r["settings"] == x for r in records))
    return Source("soak", file, {"settings": settings, "records": [r for r in records if r["settings"] == settings]},
                  _written(path))


# ---------------------------------------------------------------- formatting

def _missing(value) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def mm(value, digits: int = 2) -> str:
    return "-" if _missing(value) else f"{1e3 * value:.{digits}f}"


def pct(fraction, digits: int = 1) -> str:
    return "-" if _missing(fraction) else f"{100 * fraction:.{digits}f} %"


def number(value, digits: int = 1) -> str:
    return "-" if _missing(value) else f"{value:.{digits}f}"


def table(header: list[str], rows: list[list[str]], numeric_from: int = 1) -> list[str]:
    """A Markdown table; columns from ``numeric_from`` on are right-aligned."""
    rule = ["---" if i < numeric_from else "---:" for i in range(len(header))]
    return ["| " + " | ".join(cells) + " |" for cells in [header, rule, *rows]]


# ---------------------------------------------------------------- the commands behind the figures

#: EvaluationConfig field -> evaluate's flag (the fields with no flag are listed apart).
EVALUATE_FLAGS = {"objects": "--objects", "strategies": "--strategies", "seeds": "--seeds", "actions": "--actions",
                  "pose_trials": "--pose-trials", "weights": "--weights", "yaw_hypotheses": "--yaw-hypotheses",
                  "contact": "--contact", "seed": "--seed"}


def _flag_value(value) -> str:
    if isinstance(value, (list, tuple)):
        return ",".join(map(str, value))
    return str(value).replace("_", "-") if isinstance(value, str) and value == "quasi_static" else str(value)


def evaluate_command(settings: dict, folder: str) -> str:
    """The ``actor-drake evaluate`` command that gives ``settings`` (summary.json's), rebuilt
    against the defaults of the mode it ran in (the full protocol, or ``--quick``'s)."""
    from actor_drake.pipeline.evaluate import EvaluationConfig

    quick = bool(settings.get("quick"))
    base = (EvaluationConfig.quick_mode() if quick else EvaluationConfig()).summary_settings()
    words = ["actor-drake evaluate"] + (["--quick"] if quick else [])
    unflagged = _template_differences(settings.get("explore"), base["explore"])
    for field, default in base.items():
        # A summary written before evaluate recorded its contact mode ran the dynamic one.
        value = settings.get(field, "dynamic" if field == "contact" else default)
        if field in ("quick", "workers", "explore") or _same(value, default):
            continue
        if field in EVALUATE_FLAGS:
            words += [EVALUATE_FLAGS[field], _flag_value(value)]
        elif field == "canonical_aspect":
            words.append("--canonical-aspect" if value else "--no-canonical-aspect")
        else:
            unflagged.append(f"{field}={value}")
    if settings.get("workers"):
        words += ["--workers", str(settings["workers"])]
    command = " ".join(words + ["--out", folder])
    return command + (f"; settings no flag sets: {', '.join(unflagged)}" if unflagged else "")


def _template_differences(template, default: dict, prefix: str = "explore") -> list[str]:
    """``path=value`` for each setting of a summary's explore template (None: not recorded)
    that differs from ``default`` and that no flag sets (those are compared by their flat names)."""
    from actor_drake.pipeline.config import FLAT_NAMES
    from actor_drake.pipeline.evaluate import TEMPLATE_FLAGS

    if not isinstance(template, dict):
        return []
    flagged = {"explore." + ".".join(FLAT_NAMES[name]) for name in TEMPLATE_FLAGS}
    differences = []
    for name, value in template.items():
        path, other = f"{prefix}.{name}", default.get(name)
        if isinstance(value, dict) and isinstance(other, dict):
            differences += _template_differences(value, other, path)
        elif path not in flagged and not _same(value, other):
            differences.append(f"{path}={value}")
    return differences


def _same(a, b) -> bool:
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return list(a) == list(b)
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, rel_tol=1e-9)
    return a == b


def recorded_command(data: dict, fallback: str) -> str:
    return data.get("command") or f"{fallback} (its options were not recorded)"


# ---------------------------------------------------------------- the machine

def cpu_model(cpuinfo: Path = Path("/proc/cpuinfo")) -> str:
    try:
        for line in cpuinfo.read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _version(package: str) -> str:
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def machine() -> dict:
    return {"cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
            "cpu": cpu_model(), "python": platform.python_version(), "torch": _version("torch"),
            "drake": _version("drake"), "system": f"{platform.system()} {platform.release()}"}


def header(command: str, today: str, host: dict) -> list[str]:
    import actor_drake

    return ["# Results", "",
            f"Written by `{command}` (do not edit by hand: run it again). Each section names the command that "
            "produced its figures; distances in mm unless said.", "",
            f"- actor-drake {actor_drake.__version__}, report written {today}",
            f"- machine writing the report: {host['cores']} cores, {host['cpu']}; {host['system']}; Python "
            f"{host['python']}, torch {host['torch']}, Drake {host['drake']} (the stored results do not record "
            "their machine: they were made on this one unless a section says otherwise)", ""]


# ---------------------------------------------------------------- the summary table (README and results.md)

def _points_per_action(summary: dict) -> str:
    actions = summary["settings"].get("actions")
    rows = {row["strategy"]: row for row in summary["headline"].get("final", ())}
    if not actions or "nbt" not in rows:
        return "-"
    text = f"{rows['nbt']['num_points_mean'] / actions:.1f} (NBT)"
    others = [f"{STRATEGY_LABELS.get(s, s)} {r['num_points_mean'] / actions:.1f}" for s, r in rows.items() if s != "nbt"]
    return text + (f"; {', '.join(others)}" if others else "")


def _improvement(summary: dict) -> str:
    values = summary["headline"]["reconstruction"]["improvement"]
    return " / ".join(pct(values.get(m)).removesuffix(" %") for m in ("chamfer", "hausdorff", "emd")) + " %"


def _final_chamfers(summary: dict) -> str:
    explo = summary["headline"]["exploration"]
    means = explo.get("final_chamfer_mean_m") or {}
    lowest = explo.get("nbt_lowest_at_final")
    where = ""
    if not means:
        # No action count at which every strategy reconstructs every object (a baseline
        # short of points somewhere): the means over each strategy's reconstructed episodes.
        means = {row["strategy"]: row["final_chamfer_mean_m"] for row in summary["headline"].get("final", [])
                 if row.get("final_chamfer_mean_m") is not None}
        lowest = bool(means) and min(means, key=means.get) == "nbt"
        where = ", over the episodes each strategy reconstructs"
    values = ", ".join(f"{STRATEGY_LABELS.get(s, s)} {mm(v)}" for s, v in means.items())
    lowest_text = {True: "NBT lowest", False: "NBT not lowest", None: ""}[lowest]
    return f"{values} mm" + (f" ({lowest_text}{where})" if lowest_text else "")


def _reaches_random(summary: dict) -> str:
    versus = summary["headline"]["exploration"].get("nbt_versus", {}).get("random")
    if not versus:
        return "-"
    reached = versus.get("actions_to_reach")
    return f"{reached} actions" if reached is not None else f"not within {versus['count']} actions"


def _reduction_text(reductions: dict) -> str:
    parts = [f"{pct(abs(r))} {'below' if r >= 0 else 'above'} {POSE_LABELS.get(m, m)}"
             for m, r in reductions.items() if not _missing(r)]
    return ", ".join(parts)


def _pose(summary: dict, level: str) -> str:
    claim = summary["headline"]["pose"].get(level, {})
    if claim.get("num_points") is None:
        return "-"
    text = f"{mm(claim['median_adi_m'].get('tiqf'))} mm"
    if claim["num_points"] != claim.get("paper_num_points"):
        text += f" (at {claim['num_points']} points)"
    reductions = _reduction_text(claim.get("tiqf_reduction") or {})
    return text + (f"; {reductions}" if reductions else "")


def _paper_pose(summary: dict, level: str) -> str:
    claim = summary["headline"]["pose"].get(level, {})
    bound, share = claim.get("paper_bound_m"), claim.get("paper_reduction_vs_baselines")
    return "-" if bound is None else f"< {mm(bound, 0)} mm, {pct(share, 0)} below ICP / Sparse ICP"


def _episode_time(summary: dict) -> str:
    rows = {row["strategy"]: row for row in summary["headline"].get("final", ())}
    nbt = rows.get("nbt")
    if not nbt or _missing(nbt.get("episode_wall_median_s")):
        return "-"
    return f"{nbt['episode_wall_median_s']:.0f} s wall for {number(nbt.get('sim_time_median_s'), 0)} s of robot time"


def summary_rows(evaluations: list[Source]) -> list[list[str]]:
    """The paper's claims (their figures from the first evaluation's ``paper`` block) against
    each evaluation's."""
    first = evaluations[0].data
    paper = first["paper"]["reconstruction_improvement"]
    actions = first["settings"].get("actions")
    pose = first["headline"]["pose"]
    claims = [
        ("tactile points per action", PAPER_POINTS_PER_ACTION, _points_per_action),
        ("experiment 1: ACTOR's Chamfer / Hausdorff / EMD below GPIS's",
         " / ".join(f"{100 * paper[m]:g}" for m in ("chamfer", "hausdorff", "emd")) + " %", _improvement),
        (f"experiment 2: mean final Chamfer after {actions} actions", "NBT lowest", _final_chamfers),
        ("NBT reaches random's final Chamfer after", PAPER_NBT_REACHES_RANDOM, _reaches_random),
        (f"experiment 3: TIQF's median ADI, instance level, {pose.get('instance', {}).get('paper_num_points')} points",
         _paper_pose(first, "instance"), lambda s: _pose(s, "instance")),
        (f"the same, category level, {pose.get('category', {}).get('paper_num_points')} points",
         _paper_pose(first, "category"), lambda s: _pose(s, "category")),
        ("one NBT episode, median", PAPER_EPISODE_TIME, _episode_time),
    ]
    return [[claim, paper_text] + [ours(e.data) for e in evaluations] for claim, paper_text, ours in claims]


def summary_table(evaluations: list[Source]) -> list[str]:
    header_cells = ["the paper's claim", "paper"] + [e.label for e in evaluations]
    return table(header_cells, summary_rows(evaluations), numeric_from=len(header_cells))


# ---------------------------------------------------------------- sections

def _figure(lines: list[str], source: Path, figures: Path, name: str, doc_dir: Path, caption: str) -> None:
    if source.is_file():
        figures.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(source, figures / name)
        lines += [f"![{caption}]({os.path.relpath(figures / name, doc_dir)})", ""]


def evaluation_section(source: Source, figures: Path, doc_dir: Path) -> list[str]:
    s = source.data
    settings, head, tables = s["settings"], s["headline"], s.get("tables", {})
    label, folder = source.label, Path(source.path)
    lines = [f"## Evaluation: {label}", "",
             f"`{evaluate_command(settings, source.path)}` (summary.json written {source.written}): "
             f"{settings.get('episodes', '-')} episodes, {len(settings.get('objects', ()))} objects x "
             f"{settings.get('seeds')} seeds x {', '.join(settings.get('strategies', ()))}, {settings.get('actions')} "
             f"actions each, contact {settings.get('contact', 'dynamic').replace('_', '-')}, on "
             f"{settings.get('workers')} worker(s), {number(settings.get('wall_time_s', 0) / 60)} min for the run that "
             "wrote it (episodes it reused from an earlier run count seconds).", ""]
    failures = s.get("failures") or []
    if failures:
        lines += [f"{len(failures)} episode(s) failed and are left out of every table.", ""]
    rec = head["reconstruction"]
    lines += [f"### Experiment 1: reconstruction from NBT's final clouds ({rec['clouds']} clouds, "
              f"{rec['short_clouds']} shorter than 100 points used whole)", ""]
    rows = [[row["object"], str(row["clouds"]), mm(row.get("actor_chamfer_m")), mm(row.get("gpis_chamfer_m")),
             mm(row.get("hull_chamfer_m")), mm(row.get("actor_hausdorff_m")), mm(row.get("gpis_hausdorff_m")),
             mm(row.get("actor_emd_m")), mm(row.get("gpis_emd_m")), pct(row.get("chamfer_improvement")),
             pct(row.get("chamfer_improvement_vs_hull")),
             f"{pct(row.get('actor_fscore_5mm')).removesuffix(' %')} / {pct(row.get('actor_fscore_10mm'))}"]
            for row in tables.get("reconstruction", ())]
    lines += table(["object", "clouds", "ACTOR CD", "GPIS CD", "hull CD", "ACTOR HD", "GPIS HD", "ACTOR EMD",
                    "GPIS EMD", "CD below GPIS", "CD below hull", "ACTOR F@5mm / F@10mm"], rows) + [""]
    lines += [f"ACTOR below GPIS (mean over objects of 1 - ACTOR / GPIS): Chamfer / Hausdorff / EMD "
              f"{_improvement(s)} (paper {' / '.join(f'{100 * v:g}' for v in rec['paper_improvement'].values())} %).",
              ""]
    _figure(lines, folder / "reconstruction.png", figures, f"{label}-reconstruction.png", doc_dir,
            f"Experiment 1 ({label}): CD, HD, EMD per object")
    lines += [f"### Experiment 2: active exploration, after {settings.get('actions')} actions", ""]
    rows = [[STRATEGY_LABELS.get(r["strategy"], r["strategy"]), f"{r['reconstructed']} / {r['episodes']}",
             f"{mm(r.get('final_chamfer_mean_m'))} ({mm(r.get('final_chamfer_median_m'))})",
             f"{pct(r.get('final_fscore_5mm_mean')).removesuffix(' %')} / {pct(r.get('final_fscore_10mm_mean'))}",
             number(r.get("num_points_mean"), 0), f"{r.get('moved_episodes')} ({mm(r.get('max_object_displacement_m'))})",
             f"{number(r.get('episode_wall_median_s'), 1)} ({number(r.get('sim_time_median_s'), 1)})"]
            for r in head.get("final", ())]
    lines += table(["strategy", "reconstructed episodes", "final CD mean (median)", "final F@5mm / F@10mm",
                    "points per episode", "episodes moving the object > 1 mm (most, mm)",
                    "episode wall s, median (robot s)"], rows) + [""]
    for other, v in head["exploration"].get("nbt_versus", {}).items():
        reached = v.get("actions_to_reach")
        lines.append(f"- against {STRATEGY_LABELS.get(other, other)} on the {len(v['objects'])} objects both "
                     f"reconstruct: NBT {mm(v['nbt_m'])} mm, {STRATEGY_LABELS.get(other, other)} {mm(v['other_m'])} mm "
                     f"after {v['count']} actions; NBT reaches that value after "
                     f"{reached if reached is not None else '-'} actions")
    lines.append("")
    by_object = tables.get("final_by_object", ())
    strategies = list(dict.fromkeys(r["strategy"] for r in by_object))
    objects = list(dict.fromkeys(r["object"] for r in by_object))
    cells = {(r["object"], r["strategy"]): r for r in by_object}
    if by_object:
        lines += ["Final Chamfer per object (mean over the episodes with a reconstruction):", ""]
        lines += table(["object"] + [STRATEGY_LABELS.get(x, x) for x in strategies],
                       [[o] + [mm(cells.get((o, x), {}).get("final_chamfer_mean_m")) for x in strategies]
                        for o in objects]) + [""]
        if any(r.get("blocked_share_mean") is not None for r in by_object):
            lines += ["Per object: the share of actions stopped by something no taxel senses (blocked), of "
                      "episodes with a tactile point within 5 mm of the object's true top, and the median ADD "
                      "of the explore job's own instance-level pose (the known model, global search, no initial "
                      "guess; mm):", ""]
            lines += table(["object"] + [f"{STRATEGY_LABELS.get(x, x)} blocked / top reached / ADD" for x in strategies],
                           [[o] + [f"{pct(cells.get((o, x), {}).get('blocked_share_mean'), 0)} / "
                                   f"{pct(cells.get((o, x), {}).get('top_reached_share'), 0)} / "
                                   f"{mm(cells.get((o, x), {}).get('add_instance_median_m'))}" for x in strategies]
                            for o in objects]) + [""]
    calibration = tables.get("gain_calibration", ())
    if calibration:
        lines += ["Gain calibration: each action's predicted gain (on the grid it was chosen on) against what "
                  "integrating its result gained, in bits and in new surface cells (means):", ""]
        lines += table(["strategy", "kind", "blocked", "actions", "predicted bits", "realised bits",
                        "predicted new cells", "realised new cells"],
                       [[STRATEGY_LABELS.get(r["strategy"], r["strategy"]), r["kind"], "yes" if r["blocked"] else "no",
                         str(r["actions"]), number(r["predicted_gain_bits"], 2), number(r["realised_gain_bits"], 2),
                         number(r["predicted_new_surface_cells"], 2), number(r["realised_new_surface_cells"], 2)]
                        for r in calibration], numeric_from=3) + [""]
        _figure(lines, folder / "gain_calibration.png", figures, f"{label}-gain-calibration.png", doc_dir,
                f"Gain calibration ({label}): realised against predicted gain per action")
    _figure(lines, folder / "exploration.png", figures, f"{label}-exploration.png", doc_dir,
            f"Experiment 2 ({label}): Chamfer against the action count")
    lines += ["### Experiment 3: pose from starts within the paper's error bounds", ""]
    rows = []
    for level, claim in head["pose"].items():
        if claim.get("num_points") is None:
            continue
        medians = claim["median_adi_m"]
        rows.append([level, str(claim["num_points"])] + [mm(medians.get(m)) for m in POSE_LABELS]
                    + [_reduction_text(claim.get("tiqf_reduction") or {}) or "-", _paper_pose(s, level)])
    lines += table(["level", "points"] + [f"{v} median ADI" for v in POSE_LABELS.values()]
                   + ["TIQF against the others", "paper"], rows, numeric_from=1) + [""]
    _figure(lines, folder / "pose.png", figures, f"{label}-pose.png", doc_dir,
            f"Experiment 3 ({label}): median ADI against the point count")
    return lines


CONTACT_COLUMNS = [("episodes", str), ("actions", str), ("outcome_agreement", pct), ("blocked_agreement", pct),
                   ("median_point_m", lambda v: mm(v, 3)), ("p95_point_m", lambda v: mm(v, 3)),
                   ("chamfer_dynamic_m", mm), ("chamfer_quasi_static_m", mm), ("chamfer_difference", pct),
                   ("simulation_speedup", number), ("explore_speedup", number)]
CONTACT_HEADER = ["object", "episodes", "actions", "outcomes agree", "blocked agrees", "point distance median",
                  "point distance p95", "final CD dynamic", "final CD quasi-static", "CD difference",
                  "simulation x faster", "explore x faster"]
TARGET_UNITS = {"median_point_m": lambda v: f"{mm(v, 1)} mm", "p95_point_m": lambda v: f"{mm(v, 1)} mm",
                "outcome_agreement": pct, "chamfer_difference": pct,
                "simulation_speedup": lambda v: f"{number(v)} x", "explore_speedup": lambda v: f"{number(v)} x"}
TARGET_SENSE = {"chamfer_difference": "<", "median_point_m": "<=", "p95_point_m": "<="}


def contact_modes_section(source: Source) -> list[str]:
    s = source.data
    blocks = [*s.get("objects", {}).items(), ("all", s["overall"])]
    rows = [[name] + [form(block.get(key)) for key, form in CONTACT_COLUMNS] for name, block in blocks]
    o = s["overall"]
    lines = ["## Contact modes: quasi-static against dynamic", "",
             f"`{recorded_command(s, 'python -m benchmarks contact_modes')}` (summary.json written {source.written}, "
             f"{s.get('workers', '-')} workers). Each dynamic episode's actions replayed in the quasi-static mode: "
             "outcomes and points compared action by action; the final reconstruction from each mode's cloud; "
             "speed-ups are medians over the NBT episodes"
             + (" (`--replay`: the dynamic episodes, and their wall times, are the ones stored by the run that "
                "simulated them, with as many workers)." if "--replay" in recorded_command(s, "") else "."), ""]
    lines += table(CONTACT_HEADER, rows) + [""]
    if o.get("simulation_wall_s") and o.get("explore_wall_s"):
        lines += [f"NBT episode medians: simulation stage {number(o['simulation_wall_s'][0])} s dynamic, "
                  f"{number(o['simulation_wall_s'][1], 2)} s quasi-static; the whole explore job "
                  f"{number(o['explore_wall_s'][0])} s and {number(o['explore_wall_s'][1], 2)} s.", ""]
    targets, met = s.get("targets", {}), s.get("met", {})
    rows = [[name.replace("_m", "").replace("_", " "), f"{TARGET_SENSE.get(name, '>=')} "
             f"{TARGET_UNITS.get(name, str)(required)}", TARGET_UNITS.get(name, str)(o.get(name)),
             "met" if met.get(name) else "missed"] for name, required in targets.items()]
    if rows:
        lines += table(["target", "needed", "measured", ""], rows) + [""]
    return lines


PIPELINE_STAGES = ("total", "startup", "simulation", "planning", "inference", "metrics", "final")


def pipeline_section(source: Source) -> list[str]:
    d = source.data
    rows = [[row["object"], row["path"], *(number(row[k]) for k in PIPELINE_STAGES), number(row["robot_time_s"])]
            for row in d["rows"]]
    repeats = int(d.get("repeats", 1))
    episodes = ("one NBT episode per path" if repeats == 1 else
                f"{repeats} NBT episodes per path, run in turn (the medians)")
    profiled = bool(d.get("quasi_static_profile"))
    lines = ["## An episode's cost, stage by stage" + (", profiled" if profiled else ""), "",
             f"`{d.get('command', 'python -m benchmarks pipeline')}` (written {source.written}): {episodes}, "
             "wall seconds on this machine; simulation is the Simulator's advance less planning"
             + ("; the quasi-static row ran under cProfile, which slows it." if d.get("quasi_static_profile")
                else "."), ""]
    lines += table(["object", "path", *PIPELINE_STAGES, "robot time"], rows, numeric_from=2) + [""]
    for qs in (r for r in d["rows"] if r["path"] == "quasi-static"):
        default = next((r for r in d["rows"] if r["path"] == "default" and r["object"] == qs["object"]), None)
        if default is not None:
            spread = ""
            if len(qs.get("simulation_runs", ())) > 1:
                from benchmarks.bench_pipeline import speedups

                simulation, total = speedups(default, qs, "simulation"), speedups(default, qs, "total")
                spread = (f" (the paired runs: {number(min(simulation))} to {number(max(simulation))} x and "
                          f"{number(min(total))} to {number(max(total))} x)")
            lines += [f"{qs['object']}: the quasi-static simulation stage is "
                      f"{number(default['simulation'] / max(qs['simulation'], 1e-9))} x faster than the default "
                      f"(dynamic) path's, the whole episode {number(default['total'] / max(qs['total'], 1e-9))} x"
                      f"{spread}.", ""]
    if d.get("quasi_static_profile"):
        lines += ["The quasi-static episode's functions by own time (cProfile):", "", "```text",
                  *d["quasi_static_profile"], "```", ""]
    return lines


def ablation_section(source: Source) -> list[str]:
    """The planner's parts against the planner without them, on the held-out families."""
    from benchmarks.ablate_nbt import ablation_table

    rows = source.data["rows"]
    objects = sorted({r["object"] for r in rows})
    seeds = sorted({r["seed"] for r in rows})
    contact = sorted({r.get("contact", "dynamic") for r in rows})
    lines = ["## Planner ablation on the held-out families", "",
             f"`python -m benchmarks.ablate_nbt --out {source.path} --held-out 3 --strategies nbt,random "
             f"--variant NAME@nbt:SETTINGS ...` ({len(objects)} objects: "
             f"{', '.join(sorted({o.rsplit(':', 1)[0] for o in objects}))}, seeds {', '.join(map(str, seeds))}, "
             f"20 actions, contact {', '.join(contact)}; the settings are chosen here, never on the test objects). "
             "Each variant's NBT against the first variant's random episodes, same objects and seeds; "
             "final Chamfer is the mean over objects of each object's mean over the seeds that reconstruct; "
             "pinches and blocked are shares of NBT's executed actions.", ""]
    body = []
    for r in ablation_table(rows):
        settings = ", ".join(f"{k}={v}" for k, v in r["settings"].items()) or "(the defaults when it ran)"
        body.append([r["variant"], settings, f"{r['reconstructed']} / {r['episodes']}", mm(r["nbt_final_m"]),
                     mm(r["random_final_m"]), str(r["objects_compared"]),
                     "-" if r["actions_to_reach"] is None else str(r["actions_to_reach"]),
                     number(r["points_per_action"], 1), pct(r["pinch_share"], 0), pct(r["blocked_share"], 0),
                     pct(r["top_reached_share"], 0)])
    lines += table(["variant", "NBT settings", "NBT reconstructed", "NBT final CD", "random final CD",
                    "objects", "NBT reaches random after", "points per action", "pinches", "blocked",
                    "top within 5 mm"],
                   body, numeric_from=2)
    return lines + [""]


def soak_section(source: Source) -> list[str]:
    from benchmarks.bench_soak import SoakSettings, summarise

    settings = SoakSettings(**source.data["settings"])
    command = (f"python -m benchmarks soak --episodes {settings.episodes} --actions {settings.actions} "
               f"--seed {settings.seed} --repeats {settings.repeats}")
    return ["## Soak: random objects, strategies, settings and placements", "",
            f"`{command}` (episodes file written {source.written}).", "", "```text",
            *summarise(source.data["records"], settings), "```", ""]


def reconstruction_section(source: Source) -> list[str]:
    d = source.data
    groups = d["summary"]["groups"]
    shipped = d.get("targets_method", "actor+input")
    lines = ["## Reconstruction benchmark: tactile-like clouds", "",
             f"`{recorded_command(d, 'python -m benchmarks.bench_reconstruction --json FILE')}` (written "
             f"{source.written}; {d.get('n_clouds', '-')} clouds per object and reach, EMD "
             f"{'exact' if d.get('exact_emd') else 'approximate'}; ACTOR as `reconstruct` returns it, "
             f"{'with' if d.get('canonical_aspect', True) else 'without'} the canonicalisation, "
             f"{d.get('yaw_hypotheses', 1)} yaw hypothesis(es)).", ""]
    rows = []
    for group, entry in groups.items():
        overall = entry["overall"]
        rows.append([group, mm(overall.get(shipped, {}).get("chamfer")), mm(overall.get("gpis", {}).get("chamfer")),
                     mm(overall.get("hull", {}).get("chamfer")), mm(overall.get(shipped, {}).get("emd")),
                     mm(overall.get("gpis", {}).get("emd")),
                     f"{number(entry.get(f'{shipped}_vs_gpis_percent', {}).get('chamfer'))} %",
                     f"{number(entry.get(f'{shipped}_vs_hull_percent', {}).get('chamfer'))} %",
                     f"{number(entry.get(f'{shipped}_vs_gpis_worst_object_percent', {}).get('chamfer'))} %"])
    lines += table(["clouds (set/reach)", "ACTOR CD", "GPIS CD", "hull CD", "ACTOR EMD", "GPIS EMD",
                    "CD below GPIS", "CD below hull", "worst object below GPIS"], rows) + [""]
    targets = d.get("targets") or []
    if targets:
        lines += table(["target", "needed", "measured", ""],
                       [[label, f">= {required:.0f} %", f"{measured:.1f} %", "met" if ok else "missed"]
                        for label, measured, required, ok in targets]) + [""]
    latency, training = d["summary"].get("latency", {}), d["summary"].get("training", {})
    if latency.get("actor_median_s") is not None:
        lines += [f"One reconstruction of {latency.get('num_points', 120)} points: "
                  f"{number(1e3 * latency['actor_median_s'])} ms (median; forward pass "
                  f"{number(1e3 * latency.get('forward_median_s', float('nan')))} ms, {latency.get('threads')} "
                  f"threads); GPIS {number(latency.get('gpis_s'))} s."
                  + (f" Training: {number(training.get('kdtree+sliced_steps_per_s'), 2)} steps/s (batch 8, one thread)."
                     if training else ""), ""]
    return lines


# ---------------------------------------------------------------- the README's block

def replace_between_markers(text: str, block: list[str], where: str = "README") -> str:
    """``text`` with the lines between the markers replaced by ``block``."""
    start, end = text.find(BEGIN_MARKER), text.find(END_MARKER)
    if start < 0 or end < start:
        raise ReportError(f"{where}: no summary markers ({BEGIN_MARKER} ... {END_MARKER}) to write the table between")
    head = text[:start + len(BEGIN_MARKER)]
    return head + "\n" + "\n".join(block) + "\n" + text[end:]


def readme_block(evaluations: list[Source], today: str, results_link: str) -> list[str]:
    return summary_table(evaluations) + ["", f"(Copied from [{results_link}]({results_link}), written {today} by "
                                             f"`{PROG}`; the commands behind each figure are there.)"]


# ---------------------------------------------------------------- the whole document

def report_lines(command: str, today: str, host: dict, evaluations: list[Source], contact: Source | None,
                 reconstruction: Source | None, figures: Path, doc_dir: Path, soak: Source | None = None,
                 pipelines: tuple[Source, ...] = (), ablation: Source | None = None) -> list[str]:
    lines = header(command, today, host)
    if evaluations:
        lines += ["## Summary: the paper's claims", "",
                  "Ours from the evaluations below (one column each); the paper's from its text.", ""]
        lines += summary_table(evaluations) + [""]
    for source in evaluations:
        lines += evaluation_section(source, figures, doc_dir)
    if ablation is not None:
        lines += ablation_section(ablation)
    if contact is not None:
        lines += contact_modes_section(contact)
    if reconstruction is not None:
        lines += reconstruction_section(reconstruction)
    for pipeline in pipelines:
        lines += pipeline_section(pipeline)
    if soak is not None:
        lines += soak_section(soak)
    return lines


def write_text(path: Path, text: str) -> None:
    """Atomically: a failed write leaves the previous file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.tmp")
    temporary.write_text(text)
    temporary.replace(path)


def quick_evaluation(folder: Path) -> str:
    """``actor-drake evaluate --quick`` into ``folder`` (about five minutes on two cores)."""
    print(f"running actor-drake evaluate --quick --out {folder} ...", flush=True)
    result = subprocess.run([sys.executable, "-m", "actor_drake", "evaluate", "--quick", "--out", str(folder)])
    if result.returncode != 0:
        raise ReportError(f"--quick: actor-drake evaluate --quick failed with status {result.returncode}")
    return f"quick={folder}"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    parser.add_argument("--evaluation", action="append", default=[], metavar="[LABEL=]DIR",
                        help="an actor-drake evaluate --out folder (repeatable; LABEL names its column, "
                             "default: its contact mode)")
    parser.add_argument("--contact-modes", default=None, metavar="DIR",
                        help="python -m benchmarks contact_modes --out folder")
    parser.add_argument("--reconstruction", default=None, metavar="FILE",
                        help="python -m benchmarks.bench_reconstruction --json FILE")
    parser.add_argument("--pipeline", action="append", default=[], metavar="FILE",
                        help="python -m benchmarks pipeline --json FILE (an episode's stages per path; "
                             "repeat it for a --repeats run and a --profile run)")
    parser.add_argument("--ablation", default=None, metavar="DIR",
                        help="python -m benchmarks.ablate_nbt --out DIR (the planner's parts on the held-out families)")
    parser.add_argument("--soak", default=None, metavar="FILE",
                        help="python -m benchmarks soak --out FILE (its JSON lines)")
    parser.add_argument("--quick", action="store_true",
                        help="with no --evaluation: run actor-drake evaluate --quick into a temporary folder first")
    parser.add_argument("--out", default=str(REPO / "docs" / "results.md"), metavar="FILE",
                        help="the document (default: docs/results.md); its plots go into results/ beside it")
    parser.add_argument("--readme", default=str(REPO / "README.md"), metavar="FILE",
                        help="the README whose summary table is rewritten between its markers")
    parser.add_argument("--no-readme", action="store_true", help="leave the README alone")
    return parser


def _command_line(argv: list[str]) -> str:
    return " ".join([PROG] + [a if " " not in a else repr(a) for a in argv])


def run(argv: list[str]) -> list[Path]:
    args = build_parser().parse_args(argv)
    if not (args.evaluation or args.contact_modes or args.reconstruction or args.soak or args.pipeline or args.quick
            or args.ablation):
        raise ReportError("nothing to report: give --evaluation DIR, --contact-modes DIR, --reconstruction FILE, "
                          "--soak FILE, --ablation DIR or --quick")
    readme = Path(args.readme)
    if not args.no_readme and not readme.is_file():
        raise ReportError(f"--readme {args.readme}: no such file")
    with tempfile.TemporaryDirectory(prefix="actor_report_") as scratch:
        evaluation_args = list(args.evaluation)
        if args.quick and not evaluation_args:
            evaluation_args.append(quick_evaluation(Path(scratch) / "evaluate_quick"))
        evaluations = [load_evaluation(text) for text in evaluation_args]
        labels = [e.label for e in evaluations]
        if len(set(labels)) != len(labels):
            raise ReportError(f"--evaluation: two columns named alike ({', '.join(labels)}); name them LABEL=DIR")
        contact = load_contact_modes(args.contact_modes) if args.contact_modes else None
        reconstruction = load_reconstruction(args.reconstruction) if args.reconstruction else None
        soak = load_soak(args.soak) if args.soak else None
        pipelines = tuple(load_pipeline(file) for file in args.pipeline)
        ablation = load_ablation(args.ablation) if args.ablation else None
        out = Path(args.out)
        today = datetime.date.today().isoformat()
        lines = report_lines(_command_line(argv), today, machine(), evaluations, contact, reconstruction,
                             figures=out.parent / "results", doc_dir=out.parent, soak=soak, pipelines=pipelines,
                             ablation=ablation)
    readme_text = None
    if evaluations and not args.no_readme:  # the markers are checked before anything is written
        link = os.path.relpath(out, readme.parent)
        readme_text = replace_between_markers(readme.read_text(), readme_block(evaluations, today, link), args.readme)
    write_text(out, "\n".join(lines).rstrip() + "\n")
    if readme_text is None:
        return [out]
    write_text(readme, readme_text)
    return [out, readme]


def main(argv: list[str] | None = None) -> int:
    try:
        written = run(list(argv or []))
    except ReportError as error:
        print(f"{PROG}: error: {error}", file=sys.stderr)
        raise SystemExit(2) from None
    print("wrote " + ", ".join(map(str, written)))
    return 0


if __name__ == "__main__":
    main(sys.argv[1:])
