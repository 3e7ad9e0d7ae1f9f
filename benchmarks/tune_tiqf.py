"""How the TIQF defaults were chosen: median and 90th-percentile ADI, convergence rate
and time over a grid of filter parameters, on tactile-like scenes (20 and 50 points) of
the nine test objects, from local starts (up to 30 degrees and 2 cm off) and far starts
(up to 90 degrees), instance level, with ICP in the same run as the yardstick.

    .venv/bin/python -m benchmarks.tune_tiqf [--quick]

Not part of ``python -m benchmarks`` (it is a one-off study, minutes long); its output
backs the defaults documented in ``actor_drake.estimation.tiqf.TiqfConfig``.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

from actor_drake.estimation import IcpConfig, TiqfConfig, estimate_pose
from actor_drake.metrics import adi
from benchmarks.estimation_cases import Conditions, make_cases, test_objects


def grid(quick: bool):
    """(label, method, config) rows: ICP, the defaults, then one factor at a time."""
    base = TiqfConfig()
    rows = [("icp (yardstick)", "icp", IcpConfig()), ("tiqf defaults", "tiqf", base),
            ("all pairs, q 0.1 const.", "tiqf", replace(base, pair_sampling="all", process_noise=0.1,
                                                        process_noise_decay=1.0))]
    for pairs in ([20, 200] if quick else [20, 100, 200]):
        rows.append((f"random pairs {pairs}", "tiqf", replace(base, pairs_per_update=pairs)))
    for decay in ([1.0, 0.7] if quick else [1.0, 0.9, 0.8, 0.7]):
        rows.append((f"q decay {decay:g}", "tiqf", replace(base, process_noise_decay=decay)))
    for q in ([0.1] if quick else [0.1, 3.0]):
        rows.append((f"q0 {q:g}", "tiqf", replace(base, process_noise=q)))
    for r in ([1e-4] if quick else [1e-5, 1e-4, 1e-2]):
        rows.append((f"r {r:g}", "tiqf", replace(base, measurement_noise_m2=r)))
    for r0 in ([1e-1] if quick else [1e-2, 1e-1, 1.0]):
        rows.append((f"r annealed from {r0:g}", "tiqf", replace(base, initial_measurement_noise_m2=r0)))
    if not quick:
        rows.append(("P0 0.01", "tiqf", replace(base, initial_covariance=0.01)))
        rows.append(("P0 100", "tiqf", replace(base, initial_covariance=100.0)))
    return rows


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer objects, cases and settings")
    args = parser.parse_args(argv)
    objects = test_objects()
    if args.quick:
        objects = dict(list(objects.items())[:3])
    trials = 2 if args.quick else 6
    regimes = {"local": Conditions(), "far": Conditions(rotation_error_max_deg=90.0)}
    cases = {name: make_cases(objects, [20, 50], trials, category_level=False, seed=11, conditions=conditions)
             for name, conditions in regimes.items()}
    print(f"{len(objects)} objects, {len(cases['local'])} cases per regime (20 and 50 points, instance level); "
          "ADI median (90th percentile) in mm; local: starts up to 30 deg, far: up to 90 deg")
    print(f"{'setting':26s} {'local':>15s} {'far':>15s} {'conv %':>7s} {'iters':>6s} {'cpu ms':>7s}")
    for label, method, config in grid(args.quick):
        cells, converged, iterations, seconds = [], [], [], []
        for regime in regimes:
            adis = []
            for case in cases[regime]:
                start = time.process_time()
                estimate = estimate_pose(case.scene, case.model, method, False, config,
                                         case.rotation_init, case.translation_init)
                seconds.append(time.process_time() - start)
                converged.append(estimate.converged)
                iterations.append(estimate.iterations)
                adis.append(adi(case.truth_points, case.rotation_true, case.translation_true,
                                estimate.rotation, estimate.translation))
            cells.append(f"{np.median(adis) * 1e3:6.2f} ({np.percentile(adis, 90) * 1e3:5.2f})")
        print(f"{label:26s} {cells[0]:>15s} {cells[1]:>15s} {100 * np.mean(converged):7.0f} "
              f"{np.median(iterations):6.0f} {1e3 * np.median(seconds):7.1f}", flush=True)


if __name__ == "__main__":
    main()
