"""Refining a dense reconstruction with the measured points it came from (pure functions).

The network's output lies a millimetre or two off the surface everywhere, by the nature of a
learned prior; the tactile points are the surface to within their noise. Where they are dense
enough, the plane through the few nearest of them is a better local surface than the network's,
so :func:`snap_to_measured` moves the output points near them onto that plane (along its
normal only, so the output's spread over the surface is kept), and leaves the points far from
any measurement, the part the prior has to supply, as they are.
"""

from __future__ import annotations

import numpy as np

#: Measured points each output point's plane is fitted to (least squares).
SNAP_NEIGHBOURS = 4
#: The snap fades with the distance ``d`` from the nearest measured point as
#: ``exp(-(d / r)^2)``, ``r`` this many times the measured points' median spacing.
SNAP_RADIUS_SPACINGS = 2.0
#: Neighbourhoods whose second principal spread is below this share of their total do not
#: span a plane (points along a line: a row of taxels) and move nothing.
MIN_PLANE_SPREAD = 0.01


def median_spacing_m(points: np.ndarray) -> float:
    """The median distance from each point to its nearest other point at a distinct place
    (0 when all coincide)."""
    from scipy.spatial import cKDTree

    distinct = np.unique(np.asarray(points, dtype=np.float64), axis=0)
    if len(distinct) < 2:
        return 0.0
    return float(np.median(cKDTree(distinct).query(distinct, k=2)[0][:, 1]))


def snap_to_measured(dense, measured, *, neighbours: int = SNAP_NEIGHBOURS,
                     radius_spacings: float = SNAP_RADIUS_SPACINGS) -> np.ndarray:
    """``dense`` ``(M, 3)`` with each point moved towards the least-squares plane through its
    ``neighbours`` nearest ``measured`` points ``(N, 3)``, along the plane's normal, by the
    weight ``exp(-(d / r)^2)`` (``d``: its distance to the nearest measured point; ``r``:
    ``radius_spacings`` times :func:`median_spacing_m` of the measured points). A new array;
    ``dense`` unchanged where fewer than three distinct points were measured or a
    neighbourhood spans no plane (:data:`MIN_PLANE_SPREAD`). Raises PointCloudError for a
    cloud that is empty, not ``(N, 3)`` or not finite."""
    from scipy.spatial import cKDTree

    from actor_drake.pointcloud import as_points

    dense = as_points(dense, "reconstruction")
    measured = np.unique(as_points(measured, "measured points"), axis=0)
    radius = radius_spacings * median_spacing_m(measured)
    k = min(int(neighbours), len(measured))
    if k < 3 or radius <= 0.0:
        return dense.copy()
    distances, indices = cKDTree(measured).query(dense, k=k)
    # Neighbouring output points share their neighbourhoods: fit each distinct one once.
    neighbourhood = np.sort(indices, axis=1) @ (len(measured) ** np.arange(k - 1, -1, -1, dtype=np.int64))
    _, first, which = np.unique(neighbourhood, return_index=True, return_inverse=True)
    near = measured[indices[first]]  # (distinct neighbourhoods, k, 3)
    centre = near.mean(axis=1)
    spread = near - centre[:, None, :]
    eigenvalues, eigenvectors = np.linalg.eigh(np.swapaxes(spread, 1, 2) @ spread)
    normal = eigenvectors[:, :, 0]  # the direction of least spread
    total = np.maximum(eigenvalues.sum(axis=1), np.finfo(float).tiny)
    spans_plane = (eigenvalues[:, 1] >= MIN_PLANE_SPREAD * total)[which]
    weight = np.where(spans_plane, np.exp(-(distances[:, 0] / radius) ** 2), 0.0)
    offset = np.einsum("mi,mi->m", dense - centre[which], normal[which])
    return dense - (weight * offset)[:, None] * normal[which]

__all__ = ["MIN_PLANE_SPREAD", "SNAP_NEIGHBOURS", "SNAP_RADIUS_SPACINGS", "median_spacing_m", "snap_to_measured"]
