"""Point-set distances as the paper defines them, on KD-trees and exact assignment, and the
F-score the field reports beside them.

All take ``(N, 3)`` arrays in metres and return metres (the F-score: a fraction in [0, 1]).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial.distance import cdist

from actor_drake.pointcloud import as_points, nearest_neighbours

#: Largest cloud for which :func:`emd` solves the assignment exactly by default.
EMD_EXACT_MAX_POINTS = 2048

#: Smallest square assignment that :func:`optimal_assignment` warms up with an auction's
#: prices (below it SciPy alone is as fast).
ASSIGNMENT_WARM_START_MIN_POINTS = 256

#: The auction's epsilon-scaling phases, as fractions of the largest cost.
AUCTION_EPSILONS = (5e-2, 5e-3, 5e-4)

#: Distances (metres) at which :func:`reconstruction_metrics` reports the F-score: 5 and 10 mm,
#: the scale of the objects' details. Chamfer averages distances, so a few far outliers and
#: uniformly mediocre points can look alike; the F-score counts the share within a tolerance.
FSCORE_THRESHOLDS_M = (0.005, 0.010)


def nearest_distances(a, b) -> np.ndarray:
    """For every point of ``a``, the Euclidean distance to its nearest point of ``b``."""
    a = as_points(a, "first point cloud")
    b = as_points(b, "second point cloud")
    distances, _ = nearest_neighbours(b, a)
    return distances


def chamfer(a, b) -> float:
    """The paper's Chamfer distance: mean unsquared nearest distance from a to b plus
    the same from b to a (not halved, not squared)."""
    return float(nearest_distances(a, b).mean() + nearest_distances(b, a).mean())


def hausdorff(a, b) -> float:
    """Symmetric Hausdorff distance: the larger of the two directed maxima."""
    return float(max(nearest_distances(a, b).max(), nearest_distances(b, a).max()))


def fscore_key(threshold_m: float) -> str:
    """The metrics key of the F-score at ``threshold_m`` metres: ``fscore_5mm`` for 0.005."""
    return f"fscore_{1e3 * threshold_m:g}mm"


def fscore_from_distances(reconstruction_to_truth, truth_to_reconstruction, thresholds_m) -> np.ndarray:
    """The F-score at each of ``thresholds_m`` from the two directed nearest distances.

    Precision is the share of reconstruction points closer than the threshold to the truth,
    recall the share of truth points closer than it to the reconstruction (strictly closer,
    as in Tatarchenko et al. 2019 and Tanks and Temples); the F-score is their harmonic mean,
    0 where both are 0. Returns an array shaped like ``thresholds_m`` (a scalar gives ``()``).
    """
    thresholds = np.asarray(thresholds_m, dtype=float)
    # Broadcast as (threshold, point): every threshold reuses the same two neighbour queries.
    within = thresholds[..., None]
    precision = (np.asarray(reconstruction_to_truth, dtype=float) < within).mean(axis=-1)
    recall = (np.asarray(truth_to_reconstruction, dtype=float) < within).mean(axis=-1)
    total = precision + recall
    return np.divide(2.0 * precision * recall, total, out=np.zeros_like(total), where=total > 0)


def fscore(reconstruction, truth, threshold_m: float) -> float:
    """The F-score of ``reconstruction`` against ``truth`` at ``threshold_m`` metres
    (:func:`fscore_from_distances`); symmetric in its two clouds."""
    return float(fscore_from_distances(nearest_distances(reconstruction, truth),
                                       nearest_distances(truth, reconstruction), threshold_m))


def surface_metrics(reconstruction, truth, fscore_thresholds_m=FSCORE_THRESHOLDS_M) -> dict[str, float]:
    """``chamfer`` and ``hausdorff`` (metres) and the F-score at each threshold
    (``fscore_5mm``, ...: fractions) from one nearest-neighbour query each way (the
    functions one by one would query each direction once per metric)."""
    to_truth = nearest_distances(reconstruction, truth)
    to_reconstruction = nearest_distances(truth, reconstruction)
    thresholds = np.asarray(fscore_thresholds_m, dtype=float).reshape(-1)
    scores = fscore_from_distances(to_truth, to_reconstruction, thresholds)
    return {"chamfer": float(to_truth.mean() + to_reconstruction.mean()),
            "hausdorff": float(max(to_truth.max(), to_reconstruction.max())),
            **{fscore_key(t): float(score) for t, score in zip(thresholds, scores)}}


def emd(a, b, exact: bool | None = None, seed: int = 0) -> float:
    """Earth mover's distance: the mean distance under the best bijection ``a -> b``.

    Exact (:func:`optimal_assignment` on the full distance matrix) for clouds of up to
    :data:`EMD_EXACT_MAX_POINTS` points; for unequal sizes the smaller cloud is matched
    injectively into the larger and the mean is over the smaller. ``exact=False`` (or
    larger clouds) uses :func:`emd_approx`.
    """
    a = as_points(a, "first point cloud")
    b = as_points(b, "second point cloud")
    if exact is None:
        exact = max(len(a), len(b)) <= EMD_EXACT_MAX_POINTS
    if not exact:
        return emd_approx(a, b, seed=seed)
    cost = cdist(a, b)
    rows, cols = optimal_assignment(cost)
    return float(cost[rows, cols].mean())


def optimal_assignment(cost: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A minimum-cost assignment of ``cost`` (rows to columns), as
    ``scipy.optimize.linear_sum_assignment`` returns it, and as exact.

    A square matrix of :data:`ASSIGNMENT_WARM_START_MIN_POINTS` or more is solved on its
    reduced costs ``cost[i, j] - u[i] - v[j]``: every perfect matching's cost shifts by the
    same ``sum(u) + sum(v)``, so the optimal assignments are the same ones, whatever ``u``
    and ``v``. With ``v`` the prices of an epsilon-scaling auction (:func:`_auction_prices`)
    and ``u`` the rows' best reduced costs, the reduced costs are near-optimal duals, on
    which SciPy's shortest augmenting paths are short: 1.1 to 4.6 times faster on the final
    2048-point clouds of three NBT episodes (the most where SciPy alone is slowest). The auction only makes it faster: the assignment is
    SciPy's exact one of the reduced matrix, whose entries differ from the costs by a
    constant per row and column and by one rounding, so the assignment's cost is the
    minimum to rounding (within ``1e-15`` relative)."""
    cost = np.asarray(cost, dtype=float)
    n = cost.shape[0]
    if cost.ndim != 2 or cost.shape[1] != n or n < ASSIGNMENT_WARM_START_MIN_POINTS or not np.all(np.isfinite(cost)):
        return linear_sum_assignment(cost)
    scale = float(cost.max() - cost.min())
    if not scale > 0:
        return linear_sum_assignment(cost)
    prices = np.zeros(n)
    for fraction in AUCTION_EPSILONS:
        prices = _auction_prices(cost, prices, fraction * scale)
    row_best = (cost + prices[None, :]).min(axis=1)
    return linear_sum_assignment(cost + prices[None, :] - row_best[:, None])


def _auction_prices(cost: np.ndarray, prices: np.ndarray, epsilon: float, tail: int = 32,
                    max_bids_per_row: int = 100) -> np.ndarray:
    """The column prices at the end of one phase of Bertsekas' auction for the assignment
    minimising ``cost`` (every row bids for the column of least ``cost + prices``, raising
    its price by the margin over its second best plus ``epsilon``), from ``prices``:
    all the rows at once while more than ``tail`` of them are unassigned, then one by one.
    A phase that would take more than ``max_bids_per_row`` bids per row on average stops
    where it is (the prices only speed :func:`optimal_assignment` up)."""
    n = len(prices)
    prices = prices.copy()
    assigned = np.full(n, -1)  # row -> column
    owner = np.full(n, -1)     # column -> row
    free = np.arange(n)
    budget = max_bids_per_row * n
    while free.size > tail and budget > 0:
        budget -= free.size
        values = cost[free] + prices[None, :]
        bidders = np.arange(free.size)
        best_column = values.argmin(axis=1)
        best = values[bidders, best_column]
        values[bidders, best_column] = np.inf
        raise_by = values.min(axis=1) - best + epsilon
        # Each column goes to its highest bid.
        order = np.lexsort((-raise_by, best_column))
        columns = best_column[order]
        first = np.concatenate([[True], columns[1:] != columns[:-1]])
        winners, won = free[order[first]], columns[first]
        outbid = owner[won]
        assigned[outbid[outbid >= 0]] = -1
        owner[won], assigned[winners] = winners, won
        prices[won] += raise_by[order[first]]
        free = np.flatnonzero(assigned < 0)
    stack = list(free)
    while stack and budget > 0:
        budget -= 1
        row = stack.pop()
        values = cost[row] + prices
        column = int(values.argmin())
        best = values[column]
        values[column] = np.inf
        prices[column] += values.min() - best + epsilon
        outbid = owner[column]
        owner[column], assigned[row] = row, column
        if outbid >= 0:
            assigned[outbid] = -1
            stack.append(int(outbid))
    return prices


def emd_approx(a, b, block_size: int = 256, seed: int = 0) -> float:
    """Fast approximate EMD for training-time use: an upper bound on the exact EMD.

    Both clouds are split together by recursive median bisection along the axis of
    largest extent (each half of ``a`` paired with the matching half of ``b``) into
    spatially coherent blocks of at most ``block_size`` points, and the assignment is
    solved exactly inside each block. The union of the block assignments is a bijection,
    so the value is never below the exact EMD; it is close to it when the clouds cover
    the same region (within about 10 % on 2048-point clouds). For unequal sizes the larger
    cloud is first reduced at random to the smaller size. Use :func:`emd` for reported
    numbers."""
    a = as_points(a, "first point cloud")
    b = as_points(b, "second point cloud")
    rng = np.random.default_rng(seed)
    n = min(len(a), len(b))
    if len(a) > n:
        a = a[rng.choice(len(a), n, replace=False)]
    if len(b) > n:
        b = b[rng.choice(len(b), n, replace=False)]
    blocks = [(np.arange(n), np.arange(n))]
    while max(len(ia) for ia, _ in blocks) > block_size:
        next_blocks = []
        for ia, ib in blocks:
            if len(ia) <= block_size:
                next_blocks.append((ia, ib))
                continue
            both = np.concatenate([a[ia], b[ib]])
            axis = int(np.argmax(both.max(axis=0) - both.min(axis=0)))
            half = len(ia) // 2
            oa, ob = np.argsort(a[ia, axis]), np.argsort(b[ib, axis])
            next_blocks += [(ia[oa[:half]], ib[ob[:half]]), (ia[oa[half:]], ib[ob[half:]])]
        blocks = next_blocks
    total = 0.0
    for ia, ib in blocks:
        cost = cdist(a[ia], b[ib])
        rows, cols = linear_sum_assignment(cost)
        total += cost[rows, cols].sum()
    return float(total / n)


def add(model_points, rotation_true, translation_true, rotation_est, translation_est) -> float:
    """ADD (Hinterstoisser et al. 2012): the mean distance between each model point under the
    true pose and the same point under the estimated one. Unlike ADI it counts a turn about
    a symmetry axis as an error, so on an object with a handle or a flattened body it says
    whether the yaw was found."""
    o = as_points(model_points, "model point cloud")
    true_points = o @ np.asarray(rotation_true, dtype=float).T + np.asarray(translation_true, dtype=float)
    est_points = o @ np.asarray(rotation_est, dtype=float).T + np.asarray(translation_est, dtype=float)
    return float(np.linalg.norm(true_points - est_points, axis=1).mean())


def adi(model_points, rotation_true, translation_true, rotation_est, translation_est,
        scale_true=None, scale_est=None) -> float:
    """ADI (Hinterstoisser et al. 2012) as the paper writes it: the mean over model
    points transformed by the true pose of the distance to the nearest model point
    transformed by the estimated pose. Optional per-axis scales follow the paper's
    generative model ``s = S * (R o) + t``."""
    o = as_points(model_points, "model point cloud")
    s_true = np.ones(3) if scale_true is None else np.asarray(scale_true, dtype=float)
    s_est = np.ones(3) if scale_est is None else np.asarray(scale_est, dtype=float)
    true_points = s_true * (o @ np.asarray(rotation_true, dtype=float).T) + np.asarray(translation_true, dtype=float)
    est_points = s_est * (o @ np.asarray(rotation_est, dtype=float).T) + np.asarray(translation_est, dtype=float)
    return float(nearest_distances(true_points, est_points).mean())


def reconstruction_metrics(reconstruction, truth, exact_emd: bool | None = None) -> dict[str, float]:
    """``chamfer``, ``hausdorff`` and ``emd`` (metres) of a reconstruction against the truth,
    and the F-scores at :data:`FSCORE_THRESHOLDS_M` (``fscore_5mm``, ``fscore_10mm``: fractions)."""
    return {**surface_metrics(reconstruction, truth), "emd": emd(reconstruction, truth, exact=exact_emd)}
