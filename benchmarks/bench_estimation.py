"""Tactile pose estimation on the nine test objects, in four parts:

1. the paper's protocol: median ADI against the number of tactile points for the TIQF
   and its baselines (ICP, Sparse ICP), instance level (the true model) and category
   level (another instance of the category as the model, with per-axis scale, joint and
   bounding-box), from starts up to 30 degrees and 2 cm off;
2. no initial guess: starts turned by any yaw and tilted by up to 45 degrees, each method
   local and behind the global initialisation (with and without the touches' free space,
   told or not that the object stands on the table; FPFH + RANSAC as the alternative
   initialisation), instance and category level;
3. time of the pose stage for 120 touches and a 2048-point model, initialisation
   included, against the local refinement measured in the same run;
4. what the confidence says: inlier fraction of right and wrong poses.

    .venv/bin/python -m benchmarks estimation          # full: about 45 minutes here (busy machine)
    .venv/bin/python -m benchmarks.bench_estimation --quick
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from actor_drake.estimation import GlobalInitConfig, IcpConfig, SparseIcpConfig, TiqfConfig, estimate_pose
from benchmarks.estimation_cases import Conditions, estimator, evaluate, make_cases, test_objects

POINT_COUNTS = (20, 40, 60, 80, 100, 120)
METHODS = {"tiqf": TiqfConfig(), "icp": IcpConfig(), "sparse-icp": SparseIcpConfig()}
NO_GUESS = Conditions(yaw_error_max_deg=180.0, tilt_error_max_deg=45.0)
#: Targets of issue 14: median instance-level ADI with no initial guess, and time.
TARGETS_MM = {20: 5.0, 50: 3.0}
TIME_BUDGET_S = 0.05
RIGHT_POSE_M = 5e-3


def run_level(objects, point_counts, trials: int, category_level: bool, seed: int):
    cases = make_cases(objects, point_counts, trials, category_level=category_level, seed=seed)
    estimators = {method: estimator(method, False, category_level, config) for method, config in METHODS.items()}
    if category_level:
        estimators["tiqf, aabb scale"] = estimator("tiqf", False, True, TiqfConfig(scale_method="aabb"))
    return {(name, n): evaluate(run, [c for c in cases if c.n_points == n])
            for name, run in estimators.items() for n in point_counts}, list(estimators)


def print_level(title, results, names, point_counts, category_level: bool) -> dict:
    print(f"\n{title}: median ADI in mm (90th percentile)" + (
        "; per method: median scale error norm against the bounding-box ratio of the two instances / median "
        "distance (mm) from the true surface to the placed, scaled model" if category_level else ""))
    header = f"{'points':>6s} " + " ".join(f"{name:>18s}" for name in names) + f" {'tiqf vs best':>13s}"
    if category_level:
        header += " " + " ".join(f"{'S err/surf ' + name:>27s}" for name in names)
    print(header)
    medians = {}
    for n in point_counts:
        cells = []
        for name in names:
            adi_m = results[name, n].adi_m
            medians[name, n] = float(np.median(adi_m))
            cells.append(f"{medians[name, n] * 1e3:8.2f} ({np.percentile(adi_m, 90) * 1e3:6.2f}) ")
        best_baseline = min(medians["icp", n], medians["sparse-icp", n])
        line = f"{n:6d} " + " ".join(f"{c:>18s}" for c in cells) + f" {100 * (medians['tiqf', n] / best_baseline - 1):+12.1f}%"
        if category_level:
            line += " " + " ".join(f"{np.median(results[name, n].scale_error):20.3f}/{np.median(results[name, n].surface_m) * 1e3:6.2f}"
                                   for name in names)
        print(line)
    failures = {name: sum(results[name, n].failures for n in point_counts) for name in names}
    times = {name: np.median(np.concatenate([results[name, n].seconds for n in point_counts])) for name in names}
    print("time per estimate, median ms: " + ", ".join(f"{name} {t * 1e3:.1f}" for name, t in times.items())
          + ("" if not any(failures.values()) else f"; EstimationError: {failures}"))
    return medians


def no_guess(objects, point_counts, trials: int, category_level: bool, seed: int):
    """Part 2: {(estimator, n): Outcome} from starts with any yaw and up to 45 deg tilt."""
    cases = make_cases(objects, point_counts, trials, category_level=category_level, seed=seed, conditions=NO_GUESS)
    estimators = {f"{method} global": estimator(method, True, category_level) for method in METHODS}
    estimators.update({f"{method} global, no free space": estimator(method, True, category_level, free_space=False)
                       for method in ("tiqf", "icp")})
    estimators["tiqf global, fpfh init"] = estimator("tiqf", True, category_level,
                                                     init_config=GlobalInitConfig(method="fpfh"))
    estimators.update({f"{method} global, on the table": estimator(method, True, category_level, table=True)
                       for method in ("tiqf", "icp")})
    if category_level:
        estimators["tiqf global, aabb scale"] = estimator("tiqf", True, True, TiqfConfig(scale_method="aabb"))
    estimators.update({f"{method} local": estimator(method, False, category_level) for method in METHODS})
    return {(name, n): evaluate(run, [c for c in cases if c.n_points == n])
            for name, run in estimators.items() for n in point_counts}, list(estimators)


def print_no_guess(title, results, names, point_counts, category_level: bool) -> None:
    print(f"\n{title}: median ADI in mm (90th percentile) [share under 5 mm] {{median ADI against the dense "
          "surface}}" + (" <median scale error norm / surface distance of the placed, scaled model, mm>"
                                         if category_level else ""))
    print(f"{'estimator':>32s} " + " ".join(f"{f'{n} points':>36s}" for n in point_counts))
    for name in names:
        cells = []
        for n in point_counts:
            outcome = results[name, n]
            cell = (f"{np.median(outcome.adi_m) * 1e3:6.2f} ({np.percentile(outcome.adi_m, 90) * 1e3:6.2f}) "
                    f"[{np.mean(outcome.adi_m < RIGHT_POSE_M):4.2f}] {{{np.median(outcome.adi_surface_m) * 1e3:5.2f}}}")
            if category_level:
                cell += f" <{np.median(outcome.scale_error):.3f}/{np.median(outcome.surface_m) * 1e3:.2f}>"
            cells.append(cell)
        print(f"{name:>32s} " + " ".join(f"{c:>36s}" for c in cells))
    for n in point_counts:
        tiqf, icp = (np.median(results[f"{m} global", n].adi_m) for m in ("tiqf", "icp"))
        print(f"  {n} points: TIQF global {100 * (tiqf / icp - 1):+.1f} % against ICP global (median ADI)")


def timing(objects, repeats: int, seed: int = 3) -> dict:
    """Part 3: median CPU and wall seconds per pose estimate, 120 touches x 2048 model
    points, instance level (unit scale) and category level (another instance, scale)."""
    rows = {}
    for level in ("instance", "category"):
        cases = make_cases(objects, [120], 1, category_level=level == "category", seed=seed, conditions=NO_GUESS)
        for method, config in METHODS.items():
            for mode in ("local", "global"):
                initialization = GlobalInitConfig() if mode == "global" else None
                wall, cpu = [], []
                for case in cases:
                    for _ in range(repeats):
                        start, start_cpu = time.perf_counter(), time.process_time()
                        estimate_pose(case.scene, case.model, method, level == "category", config, case.rotation_init,
                                      case.translation_init, initialization=initialization, free_space=case.free_space)
                        wall.append(time.perf_counter() - start)
                        cpu.append(time.process_time() - start_cpu)
                rows[level, method, mode] = (float(np.median(cpu)), float(np.median(wall)))
    return rows


def print_timing(rows, cases_n: int, repeats: int) -> None:
    print(f"\npose stage time, 120 touches x 2048 model points ({cases_n} cases x {repeats} runs, one thread): "
          "median CPU ms (wall ms)")
    print(f"{'method':>12s} {'level':>9s} {'local':>16s} {'global (init incl.)':>20s}")
    for method in METHODS:
        for level in ("instance", "category"):
            local, glob = rows[level, method, "local"], rows[level, method, "global"]
            print(f"{method:>12s} {level:>9s} {local[0] * 1e3:7.1f} ({local[1] * 1e3:6.1f}) "
                  f"{glob[0] * 1e3:11.1f} ({glob[1] * 1e3:6.1f})")
    for level in ("instance", "category"):
        cpu = rows[level, "tiqf", "global"][0]
        print(f"  TIQF with the global initialisation, {level} level, under {TIME_BUDGET_S * 1e3:.0f} ms (CPU): "
              f"{cpu * 1e3:.1f} ms ({'met' if cpu < TIME_BUDGET_S else 'not met'})")


def print_confidence(results, names, point_counts) -> None:
    print(f"\nconfidence (no initial guess, instance level, all estimators): median inlier fraction and residual "
          f"of right poses (ADI < {RIGHT_POSE_M * 1e3:.0f} mm) and wrong ones")
    right_f, wrong_f, right_r, wrong_r = [], [], [], []
    for name in names:
        for n in point_counts:
            outcome = results[name, n]
            right = outcome.adi_m < RIGHT_POSE_M
            fractions = outcome.inlier_fraction
            residuals = np.array([e.residual_m for e in outcome.estimates])
            right_f += list(fractions[right]); wrong_f += list(fractions[~right])
            right_r += list(residuals[right]); wrong_r += list(residuals[~right])
    print(f"  right: {len(right_f)} poses, inlier fraction {np.median(right_f):.2f}, residual {np.median(right_r) * 1e3:.2f} mm")
    if wrong_f:
        print(f"  wrong: {len(wrong_f)} poses, inlier fraction {np.median(wrong_f):.2f}, "
              f"residual {np.median(wrong_r) * 1e3:.2f} mm")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 objects, fewer point counts and trials")
    parser.add_argument("--trials", type=int, default=None, help="random poses per object and point count (default 5)")
    parser.add_argument("--parts", default="1234", help="which parts to run, e.g. 3 for the time alone (default 1234)")
    args = parser.parse_args(sys.argv[2:] if argv is None and sys.argv[0].endswith("__main__.py") else argv)
    objects = test_objects()
    point_counts, trials, repeats = POINT_COUNTS, args.trials or 5, 5
    no_guess_counts = (20, 50, 120)
    if args.quick:
        objects = dict(list(objects.items())[:3])
        point_counts, trials, repeats = (20, 120), args.trials or 3, 3
    print(f"objects: {', '.join(objects)}; {trials} random true poses and starts per object and point count; "
          f"1 mm scene noise; 2048-point models")

    if "1" in args.parts:
        paper_protocol(objects, point_counts, trials)
    if "2" in args.parts or "4" in args.parts:
        print(f"\n--- 2. no initial guess: {NO_GUESS.describe()}; global = GlobalInitConfig() defaults")
        guess_results, guess_names = no_guess(objects, no_guess_counts, trials, False, seed=4)
        print_no_guess("instance level", guess_results, guess_names, no_guess_counts, False)
        for n, target_mm in TARGETS_MM.items():
            median = np.median(guess_results["tiqf global", n].adi_m) * 1e3
            print(f"  target: TIQF global median ADI at {n} points <= {target_mm:g} mm: {median:.2f} mm "
                  f"({'met' if median <= target_mm else 'not met'})")
        if "2" in args.parts:
            results, names = no_guess(objects, no_guess_counts, trials, True, seed=5)
            print_no_guess("category level (another instance, with scale)", results, names, no_guess_counts, True)
    if "3" in args.parts:
        print("\n--- 3. time")
        print_timing(timing(objects, repeats), len(objects), repeats)
    if "4" in args.parts:
        print("\n--- 4. confidence")
        print_confidence(guess_results, guess_names, no_guess_counts)


def paper_protocol(objects, point_counts, trials: int) -> None:
    print(f"\n--- 1. the paper's protocol: {Conditions().describe()}")
    results, names = run_level(objects, point_counts, trials, False, seed=1)
    instance = print_level("instance level (true model)", results, names, point_counts, False)
    results, names = run_level(objects, point_counts, trials, True, seed=2)
    category = print_level("category level (another instance of the category, with scale)", results, names,
                           point_counts, True)
    low, high = point_counts[0], point_counts[-1]
    print("\npaper's claims:")
    print(f"  instance median ADI at {low} points < 10 mm: {instance['tiqf', low] * 1e3:.2f} mm "
          f"({'met' if instance['tiqf', low] < 0.01 else 'not met'})")
    print(f"  category median ADI at {high} points < 20 mm: {category['tiqf', high] * 1e3:.2f} mm "
          f"({'met' if category['tiqf', high] < 0.02 else 'not met'})")
    for label, medians in (("instance", instance), ("category", category)):
        gains = [1 - medians["tiqf", n] / min(medians["icp", n], medians["sparse-icp", n]) for n in point_counts]
        print(f"  {label}: TIQF below the best baseline by {min(gains) * 100:+.1f} % to {max(gains) * 100:+.1f} % "
              f"(claim >= 25 %: {'met' if min(gains) >= 0.25 else 'not met'})")


if __name__ == "__main__":
    main()
