"""Refining a dense reconstruction with the measured points it came from (pure functions).

The network's output lies a millimetre or two off the surface everywhere, by the nature of a
learned prior; the tactile points are the surface to within their noise. Where they are dense
enough, the plane through the few nearest of them is a better local surface than the network's,
so :func:`snap_to_measured` moves the output points near them onto that plane (along its
normal only, so the output's spread over the surface is kept), and leaves the points far from
any measurement, the part the prior has to supply, as they are.

The network's points also crowd in places and leave gaps in others; an even sample of a
surface is closer to every part of it than a clumped (or a random) sample of the same size,
so its Chamfer to the truth is lower. :func:`spread_evenly` pushes each point away from its
crowded neighbours within its own tangent plane, so the shape stays and the gaps close.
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
    from actor_drake.pointcloud import nearest_neighbours

    distinct = np.unique(np.asarray(points, dtype=np.float64), axis=0)
    if len(distinct) < 2:
        return 0.0
    return float(np.median(nearest_neighbours(distinct, distinct, k=2)[0][:, 1]))


def snap_to_measured(dense, measured, *, neighbours: int = SNAP_NEIGHBOURS,
                     radius_spacings: float = SNAP_RADIUS_SPACINGS) -> np.ndarray:
    """``dense`` ``(M, 3)`` with each point moved towards the least-squares plane through its
    ``neighbours`` nearest ``measured`` points ``(N, 3)``, along the plane's normal, by the
    weight ``exp(-(d / r)^2)`` (``d``: its distance to the nearest measured point; ``r``:
    ``radius_spacings`` times :func:`median_spacing_m` of the measured points). A new array;
    ``dense`` unchanged where fewer than three distinct points were measured or a
    neighbourhood spans no plane (:data:`MIN_PLANE_SPREAD`). Raises PointCloudError for a
    cloud that is empty, not ``(N, 3)`` or not finite."""
    from actor_drake.pointcloud import as_points, nearest_neighbours

    dense = as_points(dense, "reconstruction")
    measured = np.unique(as_points(measured, "measured points"), axis=0)
    radius = radius_spacings * median_spacing_m(measured)
    k = min(int(neighbours), len(measured))
    if k < 3 or radius <= 0.0:
        return dense.copy()
    distances, indices = nearest_neighbours(measured, dense, k=k)
    # Neighbouring output points share their neighbourhoods: fit each distinct one once.
    neighbourhood = np.sort(indices, axis=1) @ (len(measured) ** np.arange(k - 1, -1, -1, dtype=np.int64))
    _, first, which = np.unique(neighbourhood, return_index=True, return_inverse=True)
    near = np.take(np.ascontiguousarray(measured.T), indices[first], axis=1)  # (3, distinct neighbourhoods, k)
    centre = near.sum(axis=2) / k
    entries = covariance_entries(near - centre[:, :, None])
    eigenvalues = eigenvalues_from_entries(entries)
    normal = smallest_eigenvectors_from_entries(entries, eigenvalues[:, 0])  # the direction of least spread
    total = np.maximum(eigenvalues.sum(axis=1), np.finfo(float).tiny)
    spans_plane = (eigenvalues[:, 1] >= MIN_PLANE_SPREAD * total)[which]
    weight = np.where(spans_plane, np.exp(-(distances[:, 0] / radius) ** 2), 0.0)
    offset = np.einsum("mi,mi->m", dense - centre.T[which], normal[which])
    return dense - (weight * offset)[:, None] * normal[which]

#: Nearest other points that give each point its tangent plane and push it.
SPREAD_NEIGHBOURS = 10
#: Pushes; each moves a point at most SPREAD_STEP_SPACINGS of the cloud's median spacing.
SPREAD_ITERATIONS = 2
SPREAD_STEP_SPACINGS = 0.5
#: Neighbours push with the weight ``exp(-(d / r)^2)``, ``r`` this many median spacings.
SPREAD_RADIUS_SPACINGS = 1.5


def _upper_entries(matrices: np.ndarray) -> tuple[np.ndarray, ...]:
    """The six distinct entries ``a00, a11, a22, a01, a02, a12`` of symmetric ``(M, 3, 3)`` matrices."""
    return (matrices[:, 0, 0], matrices[:, 1, 1], matrices[:, 2, 2], matrices[:, 0, 1], matrices[:, 0, 2],
            matrices[:, 1, 2])


def covariance_entries(centred: np.ndarray) -> tuple[np.ndarray, ...]:
    """The six distinct entries (as :func:`_upper_entries` orders them) of the scatter matrices
    of ``centred`` neighbourhoods given coordinate-first, ``(3, M, K)``: each an ``(M,)``
    array. Coordinate-first, every entry is one product of two contiguous ``(M, K)`` arrays
    summed over ``K``, several times faster than a batched ``(3, K) @ (K, 3)`` product."""
    x, y, z = centred
    return (np.einsum("mk,mk->m", x, x), np.einsum("mk,mk->m", y, y), np.einsum("mk,mk->m", z, z),
            np.einsum("mk,mk->m", x, y), np.einsum("mk,mk->m", x, z), np.einsum("mk,mk->m", y, z))


def eigenvalues_from_entries(entries: tuple[np.ndarray, ...]) -> np.ndarray:
    """The eigenvalues ``(M, 3)``, ascending, of the symmetric matrices with the six distinct
    ``entries`` (``a00, a11, a22, a01, a02, a12``, each ``(M,)``), in closed form: the
    trigonometric solution of the characteristic cubic (NumPy's batched ``eigh`` and ``det``
    cost more on many small matrices)."""
    a00, a11, a22, a01, a02, a12 = entries
    q = (a00 + a11 + a22) / 3.0
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p = np.sqrt((b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * (a01 * a01 + a02 * a02 + a12 * a12)) / 6.0)
    # det((A - qI) / p) / 2, the cosine of three times the angle below.
    det = b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02) + a02 * (a01 * a12 - b11 * a02)
    phi = np.arccos(np.clip(det / (2.0 * np.where(p > 0.0, p, 1.0) ** 3), -1.0, 1.0)) / 3.0
    largest = q + 2.0 * p * np.cos(phi)
    smallest = q + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0)
    return np.stack([smallest, 3.0 * q - largest - smallest, largest], axis=1)


def smallest_eigenvectors_from_entries(entries: tuple[np.ndarray, ...], smallest: np.ndarray) -> np.ndarray:
    """Unit eigenvectors ``(M, 3)`` of the ``smallest`` eigenvalues ``(M,)`` of the symmetric
    matrices with the six distinct ``entries`` (as :func:`eigenvalues_from_entries` takes
    them): the largest cross product of two rows of ``A - lambda I``. Where the smallest
    eigenvalue is repeated (no unique direction) any unit vector of its eigenspace."""
    a00, a11, a22, r01, r02, r12 = entries
    r00, r11, r22 = a00 - smallest, a11 - smallest, a22 - smallest
    # Rows (r00, r01, r02), (r01, r11, r12), (r02, r12, r22); their three cross products,
    # written out: (cross, component, M).
    crosses = np.array([
        [r01 * r12 - r02 * r11, r02 * r01 - r00 * r12, r00 * r11 - r01 * r01],
        [r01 * r22 - r02 * r12, r02 * r02 - r00 * r22, r00 * r12 - r01 * r02],
        [r11 * r22 - r12 * r12, r12 * r02 - r01 * r22, r01 * r12 - r11 * r02]])
    lengths = np.sqrt(crosses[:, 0] * crosses[:, 0] + crosses[:, 1] * crosses[:, 1] + crosses[:, 2] * crosses[:, 2])
    best = np.argmax(lengths, axis=0)
    columns = np.arange(len(best))
    vector = crosses[best, :, columns]  # (M, 3)
    length = lengths[best, columns]
    # A repeated smallest eigenvalue leaves rank-1 rows (or none): a vector orthogonal to them.
    largest_entry = np.max(np.abs(np.stack(entries)), axis=0)
    degenerate = length <= 1e-12 * np.maximum(largest_entry ** 2, np.finfo(float).tiny)
    if np.any(degenerate):
        rows = np.stack([np.stack([r00, r01, r02], axis=1), np.stack([r01, r11, r12], axis=1),
                         np.stack([r02, r12, r22], axis=1)], axis=1)[degenerate]
        row = rows[np.arange(len(rows)), np.argmax(np.linalg.norm(rows, axis=2), axis=1)]
        helper = np.where(np.abs(row[:, :1]) < 0.9 * np.linalg.norm(row, axis=1, keepdims=True), [[1.0, 0, 0]],
                          [[0.0, 1, 0]])
        other = np.cross(row, helper)
        other[np.linalg.norm(row, axis=1) == 0.0] = [0.0, 0.0, 1.0]
        vector[degenerate], length[degenerate] = other, np.linalg.norm(other, axis=1)
    return vector / length[:, None]


def symmetric_eigenvalues(matrices: np.ndarray) -> np.ndarray:
    """The eigenvalues ``(M, 3)``, ascending, of each symmetric ``(M, 3, 3)`` matrix, in closed
    form (:func:`eigenvalues_from_entries`)."""
    return eigenvalues_from_entries(_upper_entries(np.asarray(matrices, dtype=np.float64)))


def smallest_eigenvectors(matrices: np.ndarray, *, smallest: np.ndarray | None = None) -> np.ndarray:
    """Unit eigenvectors ``(M, 3)`` of the smallest eigenvalue of each symmetric ``(M, 3, 3)``
    matrix, in closed form (:func:`smallest_eigenvectors_from_entries`); ``smallest``
    ``(M,)``: the eigenvalues, where the caller has them."""
    entries = _upper_entries(np.asarray(matrices, dtype=np.float64))
    if smallest is None:
        smallest = eigenvalues_from_entries(entries)[:, 0]
    return smallest_eigenvectors_from_entries(entries, smallest)


def spread_evenly(dense, *, neighbours: int = SPREAD_NEIGHBOURS, iterations: int = SPREAD_ITERATIONS,
                  step_spacings: float = SPREAD_STEP_SPACINGS,
                  radius_spacings: float = SPREAD_RADIUS_SPACINGS) -> np.ndarray:
    """``dense`` ``(M, 3)`` with its points spread more evenly over the surface they sample:
    ``iterations`` times, each point moves away from the weighted mean of its ``neighbours``
    nearest others (weights ``exp(-(d / r)^2)``, ``r`` ``radius_spacings`` times the median
    distance from a point to its nearest other), within its tangent plane (the least-squares
    plane of those neighbours, found once), by at most ``step_spacings`` such spacings. A new
    array; a cloud of fewer than ``neighbours + 1`` points, or with most of its points
    repeated (a median spacing of 0), is returned as it is.
    Raises PointCloudError for a cloud that is empty, not ``(M, 3)`` or not finite."""
    from actor_drake.pointcloud import as_points, nearest_neighbours

    points = as_points(dense, "reconstruction").copy()
    k = int(neighbours)
    if len(points) <= k or iterations < 1:
        return points
    distances, indices = nearest_neighbours(points, points, k=k + 1)
    spacing = float(np.median(distances[:, 1]))
    if spacing <= 0.0:
        return points
    # Coordinate-first (3, M) and (3, M, k) arrays: every step below is a few operations on
    # contiguous (M, k) blocks, several times faster than on (M, k, 3) ones.
    coordinates = np.ascontiguousarray(points.T)
    near = np.take(coordinates, indices, axis=1)
    entries = covariance_entries(near - near.sum(axis=2, keepdims=True) / (k + 1))
    normal = smallest_eigenvectors_from_entries(entries, eigenvalues_from_entries(entries)[:, 0]).T
    others = indices[:, 1:]  # the same neighbours throughout: the points move a spacing or less
    width2, largest = (radius_spacings * spacing) ** 2, step_spacings * spacing
    for _ in range(int(iterations)):
        away = coordinates[:, :, None] - np.take(coordinates, others, axis=1)
        weight = np.exp(-(away[0] * away[0] + away[1] * away[1] + away[2] * away[2]) / width2)
        push = np.einsum("mk,cmk->cm", weight, away) / np.maximum(weight.sum(axis=1), np.finfo(float).tiny)
        push -= (push[0] * normal[0] + push[1] * normal[1] + push[2] * normal[2]) * normal
        length = np.sqrt(push[0] * push[0] + push[1] * push[1] + push[2] * push[2])
        coordinates += push * np.minimum(1.0, largest / np.maximum(length, np.finfo(float).tiny))
    return np.ascontiguousarray(coordinates.T)


__all__ = ["MIN_PLANE_SPREAD", "SNAP_NEIGHBOURS", "SNAP_RADIUS_SPACINGS", "SPREAD_ITERATIONS", "SPREAD_NEIGHBOURS",
           "SPREAD_RADIUS_SPACINGS", "SPREAD_STEP_SPACINGS", "covariance_entries", "eigenvalues_from_entries",
           "median_spacing_m", "smallest_eigenvectors", "smallest_eigenvectors_from_entries", "snap_to_measured",
           "spread_evenly", "symmetric_eigenvalues"]
