"""Where the filter matters: median ADI of the TIQF, ICP and Sparse ICP against the
initial rotation (yaw up to 180 degrees, tilt up to 45), the number of touches (10 to
200), contact noise (0 to 2 mm), outliers (0 to 20 %) and coverage (all around or one
side), each method as a local refinement from the start and behind the global
initialisation (scored with the touches' free space), instance level on the nine test
objects. Prints one table per factor and where the TIQF is at least 25 % below ICP in
the same run; writes the curves to a PNG.

    .venv/bin/python -m benchmarks.study_pose                 # about 20 minutes here
    .venv/bin/python -m benchmarks.study_pose --quick         # 3 objects, 2 trials
    .venv/bin/python -m benchmarks.study_pose --out out/pose_study.png

Not part of ``python -m benchmarks`` (a study, minutes long). One factor moves at a time
from the base: 20 touches, 1 mm noise, no outliers, all around, a start up to 30 degrees
(random axis) and 2 cm off.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from benchmarks.estimation_cases import Conditions, estimator, evaluate, make_cases, test_objects

BASE_POINTS_N = 20
BASE = Conditions()
METHODS = ("tiqf", "icp", "sparse-icp")
#: A TIQF gain over ICP counts where its median ADI is at least this much lower.
CLAIM_GAIN = 0.25


def sweeps(quick: bool) -> dict[str, list[tuple[str, int, Conditions]]]:
    """factor -> [(level label, touches, conditions)], one factor moved from the base."""
    def at(**changes):
        return replace(BASE, **changes)

    yaws = (0, 90, 180) if quick else (0, 45, 90, 135, 180)
    tilts = (0, 45) if quick else (0, 15, 30, 45)
    counts = (10, 50, 200) if quick else (10, 20, 50, 100, 200)
    return {
        "start yaw (deg)": [(f"{v}", BASE_POINTS_N, at(yaw_error_max_deg=v, tilt_error_max_deg=0, exact_error=True))
                            for v in yaws],
        "start tilt (deg)": [(f"{v}", BASE_POINTS_N, at(yaw_error_max_deg=0, tilt_error_max_deg=v, exact_error=True))
                             for v in tilts],
        "touches": [(f"{n}", n, BASE) for n in counts],
        "noise (mm)": [(f"{v:g}", BASE_POINTS_N, at(noise_m=v * 1e-3)) for v in ((0, 2) if quick else (0, 0.5, 1, 2))],
        "outliers (%)": [(f"{v}", BASE_POINTS_N, at(outlier_fraction=v / 100)) for v in ((0, 20) if quick else (0, 5, 10, 20))],
        "coverage": [("all around", BASE_POINTS_N, BASE), ("one side", BASE_POINTS_N, at(one_sided=True))],
    }


def estimators():
    return {f"{method} {mode}": estimator(method, mode == "global") for mode in ("local", "global")
            for method in METHODS}


def run(objects, trials: int, quick: bool, seed: int = 21):
    """{factor: {level: {estimator: Outcome}}}"""
    results = {}
    for factor, levels in sweeps(quick).items():
        results[factor] = {}
        for index, (label, n, conditions) in enumerate(levels):
            cases = make_cases(objects, [n], trials, category_level=False, seed=seed + 100 * index, conditions=conditions)
            results[factor][label] = {name: evaluate(run_one, cases) for name, run_one in estimators().items()}
        print_factor(factor, results[factor], flush=True)
    return results


def print_factor(factor: str, table: dict, flush: bool = False) -> None:
    names = list(estimators())
    print(f"\n{factor}: median ADI in mm / median ADI against the dense surface (share of cases under 5 mm)")
    print(f"{'level':>11s} " + " ".join(f"{n:>18s}" for n in names) + f" {'tiqf/icp local':>15s} {'global':>7s}")
    for label, outcomes in table.items():
        cells = [f"{np.median(outcomes[n].adi_m) * 1e3:5.2f}/{np.median(outcomes[n].adi_surface_m) * 1e3:5.2f} "
                 f"({np.mean(outcomes[n].adi_m < 5e-3):4.2f})" for n in names]
        gains = [100 * (1 - np.median(outcomes[f"tiqf {m}"].adi_m) / np.median(outcomes[f"icp {m}"].adi_m))
                 for m in ("local", "global")]
        print(f"{label:>11s} " + " ".join(f"{c:>18s}" for c in cells) + f" {gains[0]:+14.1f}% {gains[1]:+6.1f}%",
              flush=flush)


def claims(results) -> list[str]:
    """Every (factor, level, mode) where the TIQF's median ADI is >= 25 % below ICP's, by
    the paper's ADI and by ADI against the dense surface."""
    lines = []
    for metric in ("adi_m", "adi_surface_m"):
        found, best = [], (-np.inf, "")
        for factor, table in results.items():
            for label, outcomes in table.items():
                for mode in ("local", "global"):
                    tiqf, icp = (np.median(getattr(outcomes[f"{m} {mode}"], metric)) for m in ("tiqf", "icp"))
                    gain = 1 - tiqf / icp
                    where = (f"{factor} = {label}, {mode}: TIQF {tiqf * 1e3:.2f} mm vs ICP {icp * 1e3:.2f} mm "
                             f"({-100 * gain:+.1f} %)")
                    best = max(best, (gain, where))
                    if gain >= CLAIM_GAIN:
                        found.append(where)
        title = "ADI" if metric == "adi_m" else "ADI against the surface"
        lines += [f"{title}: {line}" for line in found] or [f"{title}: nowhere; the largest gain: {best[1]}"]
    return lines


def plot(results, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(2, 6, figsize=(26, 8.5))
    colours = {"tiqf": "tab:blue", "icp": "tab:orange", "sparse-icp": "tab:green"}
    for row, (metric, title) in enumerate((("adi_m", "median ADI (mm)"), ("adi_surface_m", "median ADI vs surface (mm)"))):
        for axis, (factor, table) in zip(axes[row], results.items()):
            labels = list(table)
            for name in estimators():
                method, mode = name.rsplit(" ", 1)
                medians = [np.median(getattr(table[label][name], metric)) * 1e3 for label in labels]
                axis.plot(range(len(labels)), medians, marker="o", color=colours[method],
                          linestyle="-" if mode == "global" else "--", label=name)
            axis.set_xticks(range(len(labels)), labels)
            axis.set_xlabel(factor)
            axis.set_ylabel(title)
            axis.axhline(5.0, color="grey", linewidth=0.8, linestyle=":")
            axis.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    figure.suptitle("Pose estimation, instance level, nine test objects: dashed local from the start, "
                    "solid behind the global initialisation; top the paper's ADI (2048-point cloud), "
                    "bottom ADI against a dense sample of the surface")
    figure.tight_layout()
    figure.savefig(path, dpi=110)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 objects, 2 trials, fewer levels")
    parser.add_argument("--trials", type=int, default=None, help="random cases per object and level (default 6)")
    parser.add_argument("--out", default="out/pose_study.png", help="where the plots go (PNG)")
    args = parser.parse_args(argv)
    objects = test_objects()
    trials = args.trials or (2 if args.quick else 6)
    if args.quick:
        objects = dict(list(objects.items())[:3])
    print(f"objects: {', '.join(objects)}; {trials} cases per object and level; base: {BASE_POINTS_N} touches, "
          f"{BASE.describe()}; global: GlobalInitConfig() defaults with the touches' free space")
    results = run(objects, trials, args.quick)
    print(f"\nwhere the TIQF's median ADI is >= {CLAIM_GAIN:.0%} below ICP's (same run):")
    for line in claims(results):
        print("  " + line)
    from pathlib import Path

    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    plot(results, args.out)
    print(f"plots: {args.out}")


if __name__ == "__main__":
    main()
