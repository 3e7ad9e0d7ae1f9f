"""Chamfer and EMD on 2048-point clouds, against baselines measured in the same run:
a straightforward single-threaded SciPy KD-tree Chamfer, a brute-force distance
matrix Chamfer, and the exact EMD by SciPy's assignment alone (no warm start)."""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

from actor_drake.metrics import chamfer, emd, emd_approx
from benchmarks import best_of_s


def kdtree_baseline(a, b) -> float:
    return cKDTree(b).query(a)[0].mean() + cKDTree(a).query(b)[0].mean()


def brute_force_baseline(a, b) -> float:
    d = cdist(a, b)
    return d.min(axis=1).mean() + d.min(axis=0).mean()


def lsap_baseline(a, b) -> float:
    cost = cdist(a, b)
    rows, cols = linear_sum_assignment(cost)
    return float(cost[rows, cols].mean())


def main() -> None:
    rng = np.random.default_rng(0)
    a, b = rng.random((2048, 3)) * 0.2, rng.random((2048, 3)) * 0.2
    assert np.isclose(chamfer(a, b), kdtree_baseline(a, b)) and np.isclose(chamfer(a, b), brute_force_baseline(a, b))
    rows = [
        ("chamfer (actor_drake, KD-tree, all cores)", best_of_s(lambda: chamfer(a, b), 20)),
        ("chamfer baseline: SciPy KD-tree, 1 thread", best_of_s(lambda: kdtree_baseline(a, b), 20)),
        ("chamfer baseline: brute-force cdist", best_of_s(lambda: brute_force_baseline(a, b), 5)),
        ("emd exact (warm-started assignment)", best_of_s(lambda: emd(a, b, exact=True), 2)),
        ("emd exact baseline: linear_sum_assignment", best_of_s(lambda: lsap_baseline(a, b), 2)),
        ("emd approx (blockwise assignment, 256)", best_of_s(lambda: emd_approx(a, b), 2)),
    ]
    base = rows[1][1]
    exact, approx = emd(a, b, exact=True), emd_approx(a, b)
    print(f"{'operation (2048 x 2048 points)':48s} {'time ms':>10s} {'x KD-tree baseline':>20s}")
    for name, seconds in rows:
        print(f"{name:48s} {seconds * 1e3:10.2f} {seconds / base:20.2f}")
    assert exact == lsap_baseline(a, b) or abs(exact / lsap_baseline(a, b) - 1) < 1e-12
    print(f"emd exact {exact * 1e3:.3f} mm, approx {approx * 1e3:.3f} mm ({(approx / exact - 1) * 100:+.1f} %)")


if __name__ == "__main__":
    main()
