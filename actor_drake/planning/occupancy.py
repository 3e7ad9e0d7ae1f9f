"""Probabilistic occupancy grid over the object's bounding box (the paper's OG), in log-odds.

Each cell ``c`` holds ``L(c) = log(p(c) / (1 - p(c)))``, starting at ``p = 0.5`` (``L = 0``).
A measurement ``z`` updates it as ``L(c | z) = clamp(L(c) + l(z))`` with ``l(hit) = logit(p_hit)``
and ``l(miss) = logit(p_miss)`` (OctoMap's sensor model, ``p_hit = 0.7``, ``p_miss = 0.4``), and the
result is clamped to ``[logit(0.12), logit(0.97)]`` as OctoMap does, so the map stays able to
change its mind. The paper describes discovered cells as "set to 1 / set to 0"; the log-odds
update with clamping is how its cited OctoMap model realises that, and is what we implement.

One action's rays form one scan, integrated as OctoMap integrates a point cloud: every cell a
ray traverses before its end is a miss, the end cell of a ray that hit is a hit, each cell is
updated at most once per scan, and a hit wins over a miss for the same cell.

Entropy: the paper prints ``sum p log p + (1 - p)(1 - log p)``, a typo; we use the standard
binary (Shannon) entropy ``H(p) = -p log2 p - (1 - p) log2 (1 - p)`` in bits, summed over cells
(cells are independent), so an unknown cell contributes 1 bit.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np

from actor_drake.errors import ConfigError
from actor_drake.planning.raycast import GridGeometry, Traversal, traverse
from actor_drake.values import SharedOnCopy


def logit(p) -> np.ndarray:
    """Log-odds of a probability."""
    p = np.asarray(p, dtype=np.float64)
    return np.log(p) - np.log1p(-p)


def probability(log_odds) -> np.ndarray:
    """Probability of log-odds (the logistic function)."""
    return 1.0 / (1.0 + np.exp(-np.asarray(log_odds, dtype=np.float64)))


def binary_entropy_bits(p) -> np.ndarray:
    """Shannon entropy of a Bernoulli(p) in bits, 0 at p in {0, 1}."""
    p = np.asarray(p, dtype=np.float64)
    q = 1.0 - p
    with np.errstate(divide="ignore", invalid="ignore"):
        h = -(np.where(p > 0, p * np.log2(p), 0.0) + np.where(q > 0, q * np.log2(q), 0.0))
    return h


@dataclass(frozen=True)
class BoundingBox2D(SharedOnCopy):
    """The object's footprint on the table, axis-aligned in W (known a priori), metres."""

    min_xy_m: tuple[float, float]
    max_xy_m: tuple[float, float]

    def __post_init__(self):
        lo = np.asarray(self.min_xy_m, dtype=np.float64).reshape(-1)
        hi = np.asarray(self.max_xy_m, dtype=np.float64).reshape(-1)
        if lo.shape != (2,) or hi.shape != (2,) or not np.all(np.isfinite(np.r_[lo, hi])):
            raise ConfigError(f"bounding box corners must be two finite (x, y) pairs, got {self.min_xy_m!r}, {self.max_xy_m!r}")
        if np.any(hi <= lo):
            raise ConfigError(f"bounding box is empty: min {lo.tolist()} is not below max {hi.tolist()}")
        object.__setattr__(self, "min_xy_m", (float(lo[0]), float(lo[1])))
        object.__setattr__(self, "max_xy_m", (float(hi[0]), float(hi[1])))

    @classmethod
    def from_points(cls, points_W) -> "BoundingBox2D":
        """Footprint of a point set or of a mesh's vertices ``(N, 3)`` (or ``(N, 2)``)."""
        points = np.asarray(points_W, dtype=np.float64)
        if points.ndim != 2 or points.shape[0] == 0 or points.shape[1] not in (2, 3):
            raise ConfigError(f"need (N, 2) or (N, 3) points for a bounding box, got shape {points.shape}")
        return cls(tuple(points[:, :2].min(axis=0)), tuple(points[:, :2].max(axis=0)))

    @classmethod
    def coerce(cls, value) -> "BoundingBox2D":
        """Accept a BoundingBox2D or ``[[xmin, ymin], [xmax, ymax]]``."""
        if isinstance(value, cls):
            return value
        corners = np.asarray(value, dtype=np.float64)
        if corners.shape != (2, 2):
            raise ConfigError(f"bounding box must be [[xmin, ymin], [xmax, ymax]], got shape {corners.shape}")
        return cls(tuple(corners[0]), tuple(corners[1]))

    @property
    def center_xy_m(self) -> np.ndarray:
        return (np.asarray(self.min_xy_m) + np.asarray(self.max_xy_m)) / 2.0

    @property
    def size_xy_m(self) -> np.ndarray:
        return np.asarray(self.max_xy_m) - np.asarray(self.min_xy_m)


@dataclass(frozen=True, eq=False)
class OccupancyGridConfig(SharedOnCopy):
    """Occupancy grid parameters (defaults: the paper and OctoMap).

    ``resolution_m`` defaults to 1 cm: finer than the 2.7 cm tactile pads and close to the
    taxel pitch (6.5 to 9 mm), so neighbouring taxel rays mostly fall into distinct cells,
    while an object-sized grid (about 15 x 15 x 40 cells) keeps an NBT decision over 100
    candidates in milliseconds (see ``benchmarks/bench_planning.py``). 5 mm resolves every
    taxel but costs about twice the time per decision and eight times the memory.
    """

    #: Cell edge (the paper's og_res).
    resolution_m: float = 0.01
    #: Preset grid height above the table (z = 0).
    height_m: float = 0.4
    #: Free space added around the bounding box on every side, so that rays grazing the
    #: object's footprint still update cells.
    margin_m: float = 0.02
    p_hit: float = 0.7
    p_miss: float = 0.4
    #: OctoMap's clamping thresholds (probabilities).
    p_clamp_min: float = 0.12
    p_clamp_max: float = 0.97

    def __post_init__(self):
        for name in ("resolution_m", "height_m"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ConfigError(f"occupancy grid {name} must be positive, got {value!r}")
        if not (np.isfinite(self.margin_m) and self.margin_m >= 0):
            raise ConfigError(f"occupancy grid margin_m must be non-negative, got {self.margin_m!r}")
        if not 0.5 < self.p_hit < 1.0:
            raise ConfigError(f"p_hit must lie in (0.5, 1), got {self.p_hit!r}")
        if not 0.0 < self.p_miss < 0.5:
            raise ConfigError(f"p_miss must lie in (0, 0.5), got {self.p_miss!r}")
        if not 0.0 < self.p_clamp_min < 0.5 < self.p_clamp_max < 1.0:
            raise ConfigError(
                f"clamping thresholds must satisfy 0 < min < 0.5 < max < 1, got {self.p_clamp_min!r}, {self.p_clamp_max!r}")

    @property
    def log_odds_hit(self) -> float:
        return float(logit(self.p_hit))

    @property
    def log_odds_miss(self) -> float:
        return float(logit(self.p_miss))

    @property
    def log_odds_limits(self) -> tuple[float, float]:
        return float(logit(self.p_clamp_min)), float(logit(self.p_clamp_max))


def updated_log_odds(log_odds, hit, config: OccupancyGridConfig) -> np.ndarray:
    """Posterior log-odds of cells after one hit (``hit`` True) or miss measurement each."""
    low, high = config.log_odds_limits
    step = np.where(hit, config.log_odds_hit, config.log_odds_miss)
    return np.clip(np.asarray(log_odds, dtype=np.float64) + step, low, high)


def scan_cells(traversal: Traversal, ray_hit, ray_end_inside, extra_hit_cells=None) -> tuple[np.ndarray, np.ndarray]:
    """The cells one scan marks, as OctoMap does: ``(hit_cells, miss_cells)``, disjoint, unique.

    A ray's last visited cell is a hit when the ray hit and its end lies inside the grid; all
    its other visits (and the last one otherwise) are misses. Hits win over misses.
    """
    is_hit_visit = traversal.last_visit_mask() & np.asarray(ray_hit, dtype=bool)[traversal.ray_index]
    is_hit_visit &= np.asarray(ray_end_inside, dtype=bool)[traversal.ray_index]
    hit_cells = traversal.cell_index[is_hit_visit]
    if extra_hit_cells is not None:
        hit_cells = np.concatenate([hit_cells, np.asarray(extra_hit_cells, dtype=np.int64)])
    hit_cells = np.unique(hit_cells)
    miss_cells = np.setdiff1d(traversal.cell_index[~is_hit_visit], hit_cells)
    return hit_cells, miss_cells


@dataclass
class OccupancyGrid:
    """A log-odds occupancy grid over ``bbox`` (plus margin), from the table to the preset height."""

    config: OccupancyGridConfig
    bbox: BoundingBox2D
    geometry: GridGeometry = field(init=False)
    log_odds: np.ndarray = field(init=False)

    def __post_init__(self):
        res, margin = self.config.resolution_m, self.config.margin_m
        lower = np.array([self.bbox.min_xy_m[0] - margin, self.bbox.min_xy_m[1] - margin, 0.0])
        extent = np.array([*(self.bbox.size_xy_m + 2.0 * margin), self.config.height_m])
        # A small tolerance keeps e.g. 0.4 m / 1 cm at 40 cells, not 41 from rounding.
        shape = tuple(int(n) for n in np.maximum(np.ceil(extent / res - 1e-9), 1))
        self.geometry = GridGeometry(lower_W=lower, resolution_m=res, shape=shape)
        self.log_odds = np.zeros(shape, dtype=np.float64)

    def copy(self) -> "OccupancyGrid":
        return copy.deepcopy(self)

    @property
    def shape(self) -> tuple[int, int, int]:
        return self.geometry.shape

    @property
    def num_cells(self) -> int:
        return self.geometry.num_cells

    @property
    def nbytes(self) -> int:
        """Memory held by the cell values."""
        return int(self.log_odds.nbytes)

    def probabilities(self) -> np.ndarray:
        """Occupancy probability of every cell, shaped like the grid."""
        return probability(self.log_odds)

    def cell_entropy_bits(self) -> np.ndarray:
        return binary_entropy_bits(self.probabilities())

    def entropy_bits(self) -> float:
        """Entropy of the whole grid: the sum of its cells' binary entropies."""
        return float(self.cell_entropy_bits().sum())

    def cell_centers_W(self) -> np.ndarray:
        return self.geometry.cell_centers_W()

    def mark_free_outside_footprint(self) -> None:
        """Set the cells that lie wholly outside the bounding box's footprint (the margin) to
        the lower clamp, "known free": the box is known a priori, so nothing is there."""
        res, lower = self.geometry.resolution_m, self.geometry.lower_W
        outside = np.zeros(self.shape, dtype=bool)
        for axis in (0, 1):
            edges = lower[axis] + np.arange(self.shape[axis] + 1) * res
            lo, hi = self.bbox.min_xy_m[axis], self.bbox.max_xy_m[axis]
            cell_outside = (edges[1:] <= lo + 1e-9) | (edges[:-1] >= hi - 1e-9)
            shape = [1, 1, 1]
            shape[axis] = -1
            outside |= cell_outside.reshape(shape)
        self.log_odds[outside] = self.config.log_odds_limits[0]

    def integrate_scan(self, hit_cells, miss_cells) -> None:
        """Apply one hit to each of ``hit_cells`` and one miss to each of ``miss_cells`` (flat)."""
        flat = self.log_odds.reshape(-1)
        hit_cells = np.asarray(hit_cells, dtype=np.int64)
        miss_cells = np.asarray(miss_cells, dtype=np.int64)
        flat[miss_cells] = updated_log_odds(flat[miss_cells], False, self.config)
        flat[hit_cells] = updated_log_odds(flat[hit_cells], True, self.config)

    def integrate_rays(self, origins_W, ends_W, ray_hit, contact_points_W=None) -> tuple[np.ndarray, np.ndarray]:
        """Integrate one action's taxel rays (and its contact points, as hits) as one scan.

        Returns the ``(hit_cells, miss_cells)`` it updated.
        """
        origins = np.asarray(origins_W, dtype=np.float64).reshape(-1, 3)
        ends = np.asarray(ends_W, dtype=np.float64).reshape(-1, 3)
        ray_hit = np.asarray(ray_hit, dtype=bool).reshape(-1)
        if len(ray_hit) != len(origins):
            raise ValueError(f"{len(origins)} rays but {len(ray_hit)} hit flags")
        traversal = traverse(origins, ends, self.geometry)
        _, end_inside = self.geometry.cell_of(ends)
        extra = None
        if contact_points_W is not None and len(contact_points_W):
            contact_cells, contact_inside = self.geometry.cell_of(np.asarray(contact_points_W).reshape(-1, 3))
            extra = contact_cells[contact_inside]
        hit_cells, miss_cells = scan_cells(traversal, ray_hit, end_inside, extra)
        self.integrate_scan(hit_cells, miss_cells)
        return hit_cells, miss_cells

    def integrate_result(self, result, *, blocked_rays: bool = True,
                         blocked_setback_m: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Integrate an :class:`~actor_drake.actions.types.ActionResult` (its rays and contacts,
        and, with ``blocked_rays``, the rays of a blocked motion, each ending in a hit, moved
        ``blocked_setback_m`` back towards its origin, not past it)."""
        origins, ends, hits = result.ray_origins_W, result.ray_ends_W, result.ray_hit
        blocked_origins = getattr(result, "blocked_ray_origins_W", None)
        if blocked_rays and blocked_origins is not None and len(blocked_origins):
            blocked_ends = np.asarray(result.blocked_ray_ends_W, dtype=float)
            if blocked_setback_m > 0:
                travel = blocked_ends - blocked_origins
                length = np.linalg.norm(travel, axis=1, keepdims=True)
                kept = np.clip(length - blocked_setback_m, 0.0, None) / np.maximum(length, 1e-12)
                blocked_ends = blocked_origins + kept * travel
            origins = np.concatenate([np.reshape(origins, (-1, 3)), blocked_origins])
            ends = np.concatenate([np.reshape(ends, (-1, 3)), blocked_ends])
            hits = np.concatenate([np.reshape(hits, -1), np.ones(len(blocked_origins), dtype=bool)])
        return self.integrate_rays(origins, ends, hits, result.contact_points_W)


def make_grid(bbox, config: OccupancyGridConfig | None = None) -> OccupancyGrid:
    """A fresh grid (all cells at p = 0.5) over ``bbox`` (a BoundingBox2D or corner pairs)."""
    return OccupancyGrid(config or OccupancyGridConfig(), BoundingBox2D.coerce(bbox))
