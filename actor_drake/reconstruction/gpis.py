"""The GPIS baseline: a Gaussian-process implicit surface through a sparse cloud.

The implicit function ``f`` is negative inside, zero on and positive outside the surface. Its
training data, in the cloud's unit-cube frame: value 0 at every contact point, ``+d`` at the
point moved by ``d`` along its outward normal and ``-d`` moved by ``d`` against it, and the
centroid with the negative distance to the nearest contact. The GP has a sphere prior mean
(``|x - c| - r``, ``r`` the mean distance of the contacts from their centroid ``c``), so that
far from the contacts the surface closes like a sphere instead of dissolving into the zero
prior, and a Matern kernel with ``nu = 3/2`` (once differentiable: smooth enough for marching
cubes, less over-smoothing of rims and edges than ``nu = 5/2`` or an RBF). The field is
evaluated on a grid over the padded bounding box, the zero level set is extracted by
marching cubes (scikit-image) and 2048 points are sampled uniformly on it.

Hyperparameters (unit-cube frame, so they scale with the object): length scale 0.25 of the
cloud's largest extent (a tactile cloud of ~100 points on a household object has ~0.1
spacing; 0.25 bridges the gaps between contacts), signal variance 0.1 (field values are
distances of at most ~0.5), noise standard deviation 0.005 (contact positions are known to a
few millimetres), normal offset ``d = 0.05``, grid of 48 cells per axis over the box padded
by 15 %.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_factor, cho_solve
from scipy.spatial.distance import cdist

from actor_drake.errors import MeshError, PointCloudError
from actor_drake.pointcloud import (N_IN, UnitCubeNormalization, as_points, check_spread, limit_point_count,
                                    nearest_neighbours, sample_surface)


@dataclass(frozen=True)
class GpisConfig:
    """GPIS hyperparameters, in units of the input cloud's largest extent."""

    #: Matern smoothness: 1.5 or 2.5.
    nu: float = 1.5
    length_scale: float = 0.25
    signal_variance: float = 0.1
    noise_std: float = 0.005
    #: Offset of the off-surface training points along the normals.
    normal_offset: float = 0.05
    grid_cells: int = 48
    padding: float = 0.15
    #: Minimum number of input points.
    min_points: int = 10
    #: Most input points; a larger cloud is voxel-grid subsampled (with a warning). The GP's
    #: Gram matrix has 3 N + 1 rows and its solve costs O(N^3).
    max_points: int = 1000


def matern_kernel(a: np.ndarray, b: np.ndarray, config: GpisConfig) -> np.ndarray:
    """Matern covariance between the rows of ``a`` and ``b`` (nu = 3/2 or 5/2)."""
    r = cdist(a, b) / config.length_scale
    if config.nu == 1.5:
        s = np.sqrt(3.0) * r
        return config.signal_variance * (1.0 + s) * np.exp(-s)
    if config.nu == 2.5:
        s = np.sqrt(5.0) * r
        return config.signal_variance * (1.0 + s + s * s / 3.0) * np.exp(-s)
    raise ValueError(f"nu must be 1.5 or 2.5, got {config.nu}")


class GpisField:
    """The posterior mean of the implicit function, in the unit-cube frame of the input."""

    def __init__(self, points, normals, config: GpisConfig):
        self.config = config
        p = np.asarray(points, dtype=np.float64)
        n = np.asarray(normals, dtype=np.float64)
        n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        self.center = p.mean(axis=0)
        self.radius = float(np.linalg.norm(p - self.center, axis=1).mean())
        d = config.normal_offset
        centroid_value = -float(nearest_neighbours(p, self.center)[0][0])
        self.inputs = np.vstack([p, p + d * n, p - d * n, self.center[None]])
        values = np.concatenate([np.zeros(len(p)), np.full(len(p), d), np.full(len(p), -d), [centroid_value]])
        gram = matern_kernel(self.inputs, self.inputs, config)
        gram[np.diag_indices_from(gram)] += config.noise_std ** 2
        self._alpha = cho_solve(cho_factor(gram, lower=True), values - self.prior_mean(self.inputs))

    def prior_mean(self, x: np.ndarray) -> np.ndarray:
        return np.linalg.norm(x - self.center, axis=1) - self.radius

    def __call__(self, x: np.ndarray, chunk: int = 20_000) -> np.ndarray:
        chunk = max(1000, min(chunk, int(2.4e7) // len(self.inputs)))  # ~200 MB per kernel block
        out = np.empty(len(x))
        for start in range(0, len(x), chunk):
            block = x[start:start + chunk]
            posterior = matern_kernel(block, self.inputs, self.config) @ self._alpha
            out[start:start + chunk] = self.prior_mean(block) + posterior
        return out


def gpis_surface(points, normals=None, config: GpisConfig | None = None):
    """The GPIS zero-level surface of a sparse cloud (metres) as a trimesh.Trimesh."""
    import trimesh
    from skimage.measure import marching_cubes

    from actor_drake.reconstruction.inference import estimate_outward_normals

    config = config or GpisConfig()
    p = check_spread(as_points(points, "input point cloud", min_points=config.min_points), "input point cloud")
    n = None if normals is None else as_points(normals, "normals")
    if n is not None and len(n) != len(p):
        raise PointCloudError(f"{len(n)} normals given for {len(p)} points")
    keep = limit_point_count(p, config.max_points, "input point cloud", "the most GPIS takes")
    p, n = p[keep], (None if n is None else n[keep])
    n = estimate_outward_normals(p) if n is None else n
    normalization = UnitCubeNormalization.fit(p)
    field = GpisField(normalization.apply(p), n, config)
    lo = normalization.apply(p).min(axis=0) - config.padding
    hi = normalization.apply(p).max(axis=0) + config.padding
    spacing = float(np.max(hi - lo)) / config.grid_cells
    axes = [np.arange(lo[i], hi[i] + spacing, spacing) for i in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    values = field(grid.reshape(-1, 3)).reshape(grid.shape[:3])
    if not (values.min() < 0.0 < values.max()):
        raise MeshError("GPIS field has no zero crossing on the grid")
    vertices, faces, _, _ = marching_cubes(values, level=0.0, spacing=(spacing,) * 3)
    vertices = normalization.invert(vertices + lo)
    return trimesh.Trimesh(vertices, faces, process=False)


def gpis_reconstruct(points, normals=None, config: GpisConfig | None = None, n_out: int = N_IN,
                     seed: int = 0) -> np.ndarray:
    """``n_out`` points sampled uniformly on the GPIS surface of a sparse cloud (metres)."""
    return sample_surface(gpis_surface(points, normals, config), n_out, seed=seed)


__all__ = ["GpisConfig", "GpisField", "gpis_reconstruct", "gpis_surface", "matern_kernel"]
