"""Pure NumPy point-cloud operations. Points are metres unless a function says otherwise."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from actor_drake.errors import InputWarning, PointCloudError

#: Points sampled per object surface for the dataset and the ground truth (the paper's N_in).
N_IN = 2048

#: A cloud whose second principal extent is below this fraction of its first lies on a line
#: (float32 files, such as PLY, round an exact line to about 1e-7 of its length).
COLLINEAR_RELATIVE = 1e-6


def as_points(points, name: str = "point cloud", min_points: int = 1) -> np.ndarray:
    """Return ``points`` as a float64 ``(N, 3)`` array, or raise a one-line PointCloudError
    naming the problem (wrong shape, empty, NaN/inf, fewer than ``min_points``)."""
    array = np.asarray(points, dtype=np.float64)
    if array.ndim != 2 or array.shape[-1] != 3:
        if array.size == 0:
            raise PointCloudError(f"{name} is empty")
        raise PointCloudError(f"{name} must have shape (N, 3), got {array.shape}")
    if array.shape[0] == 0:
        raise PointCloudError(f"{name} is empty")
    if not np.all(np.isfinite(array)):
        bad = int(np.count_nonzero(~np.isfinite(array).all(axis=1)))
        raise PointCloudError(f"{name} has {bad} point(s) with NaN or infinite coordinates")
    if array.shape[0] < min_points:
        raise PointCloudError(f"{name} has {array.shape[0]} point(s); at least {min_points} are needed")
    return array


def check_spread(points, name: str = "point cloud") -> np.ndarray:
    """``points`` as by :func:`as_points` if they span more than a line. Points that all
    coincide or lie on one line are a PointCloudError: no method can tell a surface (or a
    rotation about that line) from them. The one degeneracy check of every command."""
    array = as_points(points, name)
    singular = np.linalg.svd(array - array.mean(axis=0), compute_uv=False)
    if len(singular) < 2 or singular[0] == 0.0 or singular[1] <= COLLINEAR_RELATIVE * singular[0]:
        raise PointCloudError(f"{name} is degenerate: its {len(array)} points are collinear (or coincident)")
    return array


def sample_surface(mesh, n: int = N_IN, seed: int | None = 0, return_normals: bool = False):
    """Sample ``n`` points uniformly by area on a triangle mesh (a trimesh.Trimesh or any
    object with ``vertices`` and ``faces``). Returns points, and face normals if asked."""
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if faces.size == 0 or vertices.size == 0:
        from actor_drake.errors import MeshError

        raise MeshError("mesh has no triangles to sample")
    if n < 1:
        raise PointCloudError(f"number of samples must be positive, got {n}")
    rng = np.random.default_rng(seed)
    tri = vertices[faces]  # (F, 3, 3)
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    doubled_area = np.linalg.norm(cross, axis=1)
    total = doubled_area.sum()
    if not np.isfinite(total) or total <= 0:
        from actor_drake.errors import MeshError

        raise MeshError("mesh has zero surface area")
    face_index = rng.choice(len(faces), size=n, p=doubled_area / total)
    u, v = rng.random((2, n))
    flip = u + v > 1.0  # fold the unit square onto the triangle
    u[flip], v[flip] = 1.0 - u[flip], 1.0 - v[flip]
    t = tri[face_index]
    points = t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])
    if not return_normals:
        return points
    with np.errstate(invalid="ignore", divide="ignore"):
        normals = cross[face_index] / doubled_area[face_index, None]
    return points, np.nan_to_num(normals)


@dataclass(frozen=True)
class UnitCubeNormalization:
    """Maps a cloud into the ``[0, 1]^3`` cube: its bounding box is centred at 0.5 and
    scaled uniformly (aspect kept) so that the largest extent becomes 1.

    ``normalised = (p - center_m) / extent_m + 0.5``; :meth:`invert` undoes it exactly.
    """

    center_m: np.ndarray
    extent_m: float

    @classmethod
    def fit(cls, points, floor_z_m: float | None = None) -> "UnitCubeNormalization":
        """The normalisation of ``points``' bounding box; with ``floor_z_m`` the box reaches
        down to that height (the plane the object rests on) when the points do not."""
        p = as_points(points, min_points=2)
        lo, hi = p.min(axis=0), p.max(axis=0)
        if floor_z_m is not None:
            if not np.isfinite(floor_z_m):
                raise PointCloudError(f"floor height must be finite, got {floor_z_m!r}")
            lo[2] = min(lo[2], float(floor_z_m))
        extent = float(np.max(hi - lo))
        if extent <= 0:
            raise PointCloudError("point cloud has zero extent: all points coincide")
        return cls(center_m=(lo + hi) / 2.0, extent_m=extent)

    def apply(self, points) -> np.ndarray:
        return (np.asarray(points, dtype=np.float64) - self.center_m) / self.extent_m + 0.5

    def invert(self, normalised) -> np.ndarray:
        return (np.asarray(normalised, dtype=np.float64) - 0.5) * self.extent_m + self.center_m


def _voxel_keys(points: np.ndarray, voxel_size: float, offset: np.ndarray) -> np.ndarray:
    cells = np.floor((points - points.min(axis=0) + offset) / voxel_size).astype(np.int64)
    cells -= cells.min(axis=0)
    dims = cells.max(axis=0) + 1
    return np.ravel_multi_index(cells.T, dims)


def _voxel_pick(p: np.ndarray, voxel_size: float, rng: np.random.Generator) -> np.ndarray:
    """Sorted indices of one random member per occupied voxel, on a randomly offset grid."""
    keys = _voxel_keys(p, voxel_size, rng.random(3) * voxel_size)
    order = rng.permutation(len(p))
    _, first = np.unique(keys[order], return_index=True)
    return np.sort(order[first])


def voxel_subsample(
    points,
    voxel_size: float,
    rng: np.random.Generator | None = None,
    reduce: str = "random",
) -> np.ndarray:
    """Keep one point per occupied voxel of edge ``voxel_size`` (same units as the points).

    ``reduce="random"`` keeps a random member of each voxel on a randomly offset grid
    (the training-time augmentation); ``reduce="centroid"`` keeps the voxel centroids on
    a grid anchored at the cloud's minimum corner (deterministic, PCL's VoxelGrid)."""
    p = as_points(points)
    if not voxel_size > 0:
        raise PointCloudError(f"voxel size must be positive, got {voxel_size}")
    if reduce == "random":
        return p[_voxel_pick(p, voxel_size, rng or np.random.default_rng())]
    if reduce == "centroid":
        keys = _voxel_keys(p, voxel_size, np.zeros(3))
        _, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
        sums = np.zeros((len(counts), 3))
        np.add.at(sums, inverse, p)
        return sums / counts[:, None]
    raise ValueError(f"reduce must be 'random' or 'centroid', got {reduce!r}")


def voxel_subsample_indices(points, target: int, rng: np.random.Generator | None = None) -> np.ndarray:
    """Sorted indices of :func:`voxel_subsample_to_count`'s points (to keep per-point data
    such as normals alongside)."""
    p = as_points(points)
    if target < 1:
        raise PointCloudError(f"target point count must be positive, got {target}")
    if target >= len(p):
        return np.arange(len(p))
    rng = rng or np.random.default_rng()
    lo, hi = 0.0, float(np.max(p.max(axis=0) - p.min(axis=0))) or 1.0
    best = np.arange(len(p))
    for _ in range(30):
        mid = (lo + hi) / 2.0
        candidate = _voxel_pick(p, mid, rng)
        if len(candidate) >= target:
            best, lo = candidate, mid
        else:
            hi = mid
        if len(best) - target <= max(2, target // 20):
            break
    keep = rng.choice(len(best), size=target, replace=False)
    return best[np.sort(keep)]


def voxel_subsample_to_count(points, target: int, rng: np.random.Generator | None = None) -> np.ndarray:
    """Voxel-grid subsample to exactly ``target`` points: bisect the voxel size for the
    coarsest grid with at least ``target`` occupied voxels, then drop random extras."""
    p = as_points(points)
    if target >= 1 and target >= len(p):
        return p.copy()
    return p[voxel_subsample_indices(p, target, rng)]


def voxel_subsample_by_factor(points, k: float, rng: np.random.Generator | None = None) -> np.ndarray:
    """The paper's subsampling by factor ``k``: ``ceil(N / k)`` points by voxel grid."""
    p = as_points(points)
    if not k >= 1:
        raise PointCloudError(f"subsampling factor k must be >= 1, got {k}")
    return voxel_subsample_to_count(p, math.ceil(len(p) / k), rng)


def farthest_point_indices(points, count: int) -> np.ndarray:
    """Indices of ``count`` points spread evenly over a cloud by farthest-point sampling,
    started from the point nearest the centroid: independent of the points' order and of
    a shift or uniform scale of the cloud (up to exact ties)."""
    p = as_points(points)
    if count >= len(p):
        return np.arange(len(p))
    chosen = np.empty(count, dtype=int)
    chosen[0] = int(np.argmin(np.linalg.norm(p - p.mean(axis=0), axis=1)))
    distance = np.linalg.norm(p - p[chosen[0]], axis=1)
    for i in range(1, count):
        chosen[i] = int(np.argmax(distance))
        distance = np.minimum(distance, np.linalg.norm(p - p[chosen[i]], axis=1))
    return np.sort(chosen)


def limit_point_count(points, max_points: int, name: str = "point cloud", purpose: str = "") -> np.ndarray:
    """Indices of at most ``max_points`` of ``points``: all of them when there are few
    enough, else a voxel-grid subsample (seeded, so the same input gives the same result),
    announced by an :class:`~actor_drake.errors.InputWarning` (one line on the CLI).
    Keeps large inputs (a dense scan, a depth camera) in memory for methods whose cost
    grows with the square or cube of the point count."""
    p = as_points(points, name)
    if len(p) <= max_points:
        return np.arange(len(p))
    indices = voxel_subsample_indices(p, max_points, np.random.default_rng(0))
    warnings.warn(f"{name} has {len(p)} points; voxel-grid subsampled to {len(indices)}"
                  f"{' (' + purpose + ')' if purpose else ''}", InputWarning, stacklevel=2)
    return indices
