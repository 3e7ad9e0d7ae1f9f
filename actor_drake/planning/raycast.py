"""Exact voxel traversal of line segments through a regular 3D grid (Amanatides & Woo, 1987).

A segment from ``origin`` to ``end`` visits, in order, every cell of the grid that it passes
through (it is clipped to the grid's box first). Cells are addressed by a flat C-order index
``(i * ny + j) * nz + k`` into a grid of ``shape = (nx, ny, nz)`` cells of edge
``resolution_m`` whose lower corner is ``lower_W``.

:func:`traverse` steps all segments together with NumPy (one loop iteration per cell step,
shared by every segment still in the grid); :func:`traverse_reference` is the same algorithm
written one segment at a time in plain Python, with identical floating-point operations, and
is kept for tests and the benchmark.

Ties (a segment crossing an edge or a corner exactly) step along the lowest axis first, so a
zero-length visit of one of the side cells is reported; both implementations agree on this.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from actor_drake.values import SharedOnCopy


@dataclass(frozen=True, eq=False)
class GridGeometry(SharedOnCopy):
    """Where a regular grid lies: lower corner in W, cell edge and number of cells per axis."""

    lower_W: np.ndarray
    resolution_m: float
    shape: tuple[int, int, int]

    def __post_init__(self):
        lower = np.array(self.lower_W, dtype=np.float64).reshape(3)
        lower.setflags(write=False)
        object.__setattr__(self, "lower_W", lower)
        object.__setattr__(self, "shape", tuple(int(n) for n in self.shape))

    @property
    def num_cells(self) -> int:
        return int(np.prod(self.shape))

    @property
    def upper_W(self) -> np.ndarray:
        return self.lower_W + np.asarray(self.shape, dtype=np.float64) * self.resolution_m

    def flat_index(self, ijk: np.ndarray) -> np.ndarray:
        """C-order flat index of integer cell coordinates ``(..., 3)``."""
        _, ny, nz = self.shape
        return (ijk[..., 0] * ny + ijk[..., 1]) * nz + ijk[..., 2]

    def cell_of(self, points_W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flat cell index of each point ``(N, 3)`` and whether it lies inside the grid."""
        ijk = np.floor((np.asarray(points_W, dtype=np.float64) - self.lower_W) / self.resolution_m)
        inside = np.all((ijk >= 0) & (ijk < np.asarray(self.shape)), axis=-1)
        ijk = np.clip(ijk, 0, np.asarray(self.shape) - 1).astype(np.int64)
        return self.flat_index(ijk), inside

    def cell_centers_W(self) -> np.ndarray:
        """Centres of all cells, ``(num_cells, 3)``, in flat-index order."""
        axes = [self.lower_W[a] + (np.arange(n) + 0.5) * self.resolution_m for a, n in enumerate(self.shape)]
        grids = np.meshgrid(*axes, indexing="ij")
        return np.stack([g.ravel() for g in grids], axis=1)


@dataclass(frozen=True, eq=False)
class Traversal:
    """The cells visited by a batch of segments, flat arrays of one entry per visit.

    Visits are grouped by segment (ascending ``ray_index``) and ordered along each segment;
    ``t_enter_m``/``t_exit_m`` are the distances from the segment's origin where it enters
    and leaves the cell (the first visit starts where the segment enters the grid, the last
    ends at the segment's end or where it leaves the grid).
    """

    ray_index: np.ndarray
    cell_index: np.ndarray
    t_enter_m: np.ndarray
    t_exit_m: np.ndarray
    num_rays: int

    def __len__(self) -> int:
        return len(self.ray_index)

    def last_visit_mask(self) -> np.ndarray:
        """True for the last visit of each segment."""
        mask = np.ones(len(self), dtype=bool)
        mask[:-1] = self.ray_index[1:] != self.ray_index[:-1]
        return mask


_STATIC_AXIS_STEP = 1e300


def _segment_setup(origins: np.ndarray, ends: np.ndarray, grid: GridGeometry):
    """Per-segment start state of the traversal (vectorised; the reference calls it per ray)."""
    delta = ends - origins
    length = np.linalg.norm(delta, axis=1)
    safe_length = np.where(length > 0.0, length, 1.0)
    direction = delta / safe_length[:, None]
    lower, upper = grid.lower_W, grid.upper_W
    moving = direction != 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        t_a = (lower - origins) / direction
        t_b = (upper - origins) / direction
    within = (origins >= lower) & (origins <= upper)
    # An axis along which the segment does not move constrains nothing if the origin lies
    # within that slab and excludes the segment otherwise.
    t_near = np.where(moving, np.minimum(t_a, t_b), np.where(within, -np.inf, np.inf))
    t_far = np.where(moving, np.maximum(t_a, t_b), np.where(within, np.inf, -np.inf))
    t_start = np.maximum(t_near.max(axis=1), 0.0)
    t_stop = np.minimum(t_far.min(axis=1), length)
    valid = t_start <= t_stop

    # Segments that miss the grid get a harmless entry at their origin; they are dropped later.
    entry = origins + direction * np.where(valid, t_start, 0.0)[:, None]
    shape = np.asarray(grid.shape)
    ijk = np.clip(np.floor((entry - lower) / grid.resolution_m), 0, shape - 1).astype(np.int64)
    step = np.sign(direction).astype(np.int64)
    boundary = lower + (ijk + (step > 0)) * grid.resolution_m
    with np.errstate(divide="ignore", invalid="ignore"):
        t_max = np.where(moving, (boundary - origins) / direction, np.inf)
        t_delta = np.where(moving, grid.resolution_m / np.abs(direction), np.inf)
    return valid, ijk, step, t_max, t_delta, t_start, t_stop


def _as_segments(origins, ends) -> tuple[np.ndarray, np.ndarray]:
    origins = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
    ends = np.asarray(ends, dtype=np.float64).reshape(-1, 3)
    if origins.shape != ends.shape:
        raise ValueError(f"ray origins {origins.shape} and ends {ends.shape} differ in shape")
    if not (np.all(np.isfinite(origins)) and np.all(np.isfinite(ends))):
        raise ValueError("ray origins and ends must be finite")
    return origins, ends


def traverse(origins_W, ends_W, grid: GridGeometry, distances: bool = True) -> Traversal:
    """Visit the cells of every segment ``origins_W[r] -> ends_W[r]``, all segments at once.

    Each loop iteration records the current cell of every segment still inside the grid and
    advances it across the nearest cell boundary, so the Python loop runs as many times as the
    longest segment has cells; everything else is array arithmetic over the active segments.
    ``distances=False`` leaves ``t_enter_m`` and ``t_exit_m`` empty (for those that need only
    the cells, such as the expected information gain), which saves a fifth of the time.
    """
    origins, ends = _as_segments(origins_W, ends_W)
    num_rays = len(origins)
    valid, ijk, step, t_max, t_delta, t_cur, t_stop = _segment_setup(origins, ends, grid)
    # Cells are numbered in the grid padded by one layer, so that no step needs a bounds check:
    # t_stop ends each segment where it leaves the grid, and a boundary crossed a rounding error
    # early lands in the padding, whose visits are dropped at the end (a segment never returns).
    padded = tuple(n + 2 for n in grid.shape)
    padded_strides = np.array([padded[1] * padded[2], padded[2], 1])
    real_cell = np.pad(np.arange(grid.num_cells).reshape(grid.shape), 1, constant_values=-1).reshape(-1)

    ray = np.flatnonzero(valid)
    cell = (ijk[ray] + 1) @ padded_strides
    t_cur, t_stop = t_cur[ray], t_stop[ray]
    # One 1-D array per axis: columns of (N, 3) arrays are slow to select and compact.
    tx, ty, tz = (t_max[ray, a] for a in range(3))
    # A static axis is never the nearest (its boundary is at infinity); a finite step for it
    # keeps ``dx * False`` at 0 instead of NaN.
    dx, dy, dz = (np.where(np.isfinite(t_delta[ray, a]), t_delta[ray, a], _STATIC_AXIS_STEP) for a in range(3))
    cx, cy, cz = (step[ray, a] * padded_strides[a] for a in range(3))

    rays, cells, enters, exits = [], [], [], []
    alive = np.ones(len(ray), dtype=bool)
    num_alive = len(ray)
    while num_alive:
        # The nearest boundary; ties go to the lowest axis, as in the reference (x is the
        # nearest where it equals the minimum, y where it does and x does not).
        t_next = np.minimum(tx, ty)
        np.minimum(t_next, tz, out=t_next)
        on_x = tx == t_next
        on_y = ty == t_next
        on_y &= ~on_x
        on_z = ~(on_x | on_y)
        rays.append(np.where(alive, ray, -1))  # finished segments still step; drop their records
        cells.append(cell)
        if distances:
            enters.append(t_cur)
            exits.append(np.minimum(t_next, t_stop))

        # Masked steps as arithmetic (adding exactly 0 elsewhere): faster than np.where.
        tx += dx * on_x
        ty += dy * on_y
        tz += dz * on_z
        cell = cell + cx * on_x + cy * on_y + cz * on_z
        t_cur = t_next
        alive &= t_next < t_stop
        num_alive = np.count_nonzero(alive)
        if num_alive < len(alive) // 2:  # compact now and then, not at every step
            kept = np.flatnonzero(alive)
            ray, cell, t_cur, t_stop, alive = ray[kept], cell[kept], t_cur[kept], t_stop[kept], alive[kept]
            tx, ty, tz, dx, dy, dz = tx[kept], ty[kept], tz[kept], dx[kept], dy[kept], dz[kept]
            cx, cy, cz = cx[kept], cy[kept], cz[kept]

    if not rays:
        empty_i, empty_f = np.zeros(0, dtype=np.int64), np.zeros(0)
        return Traversal(empty_i, empty_i.copy(), empty_f, empty_f.copy(), num_rays)
    # Records come out step-major; place each at (start of its ray's block + its step number).
    ray_index = np.concatenate(rays)
    recorded = ray_index >= 0
    ray_index = ray_index[recorded]
    steps = np.concatenate([np.full(len(r), k, dtype=np.int64) for k, r in enumerate(rays)])[recorded]
    counts = np.bincount(ray_index, minlength=num_rays)
    offsets = np.concatenate([[0], np.cumsum(counts)[:-1]])
    order = np.empty(len(ray_index), dtype=np.int64)
    order[offsets[ray_index] + steps] = np.arange(len(ray_index))
    cell_index = real_cell[np.concatenate(cells)[recorded][order]]
    inside = cell_index >= 0
    if not distances:
        return Traversal(ray_index=ray_index[order][inside], cell_index=cell_index[inside],
                         t_enter_m=np.zeros(0), t_exit_m=np.zeros(0), num_rays=num_rays)
    return Traversal(
        ray_index=ray_index[order][inside],
        cell_index=cell_index[inside],
        t_enter_m=np.concatenate(enters)[recorded][order][inside],
        t_exit_m=np.concatenate(exits)[recorded][order][inside],
        num_rays=num_rays,
    )

def traverse_reference(origins_W, ends_W, grid: GridGeometry) -> Traversal:
    """The same traversal, one segment at a time in a plain Python loop (tests, benchmark)."""
    origins, ends = _as_segments(origins_W, ends_W)
    nx, ny, nz = grid.shape
    rays, cells, enters, exits = [], [], [], []
    for r in range(len(origins)):
        valid, ijk, step, t_max, t_delta, t_start, t_stop = _segment_setup(origins[r : r + 1], ends[r : r + 1], grid)
        if not valid[0]:
            continue
        i, j, k = (int(v) for v in ijk[0])
        si, sj, sk = (int(v) for v in step[0])
        tx, ty, tz = (float(v) for v in t_max[0])
        dx, dy, dz = (float(v) for v in t_delta[0])
        t, t_end = float(t_start[0]), float(t_stop[0])
        while True:
            t_next = min(tx, ty, tz)
            rays.append(r)
            cells.append((i * ny + j) * nz + k)
            enters.append(t)
            exits.append(min(t_next, t_end))
            if not t_next < t_end:
                break
            # Same tie rule as np.argmin: the lowest axis among equal boundaries.
            if tx <= ty and tx <= tz:
                i, tx = i + si, tx + dx
                inside = 0 <= i < nx
            elif ty <= tz:
                j, ty = j + sj, ty + dy
                inside = 0 <= j < ny
            else:
                k, tz = k + sk, tz + dz
                inside = 0 <= k < nz
            if not inside:
                break
            t = t_next
    return Traversal(
        ray_index=np.asarray(rays, dtype=np.int64),
        cell_index=np.asarray(cells, dtype=np.int64),
        t_enter_m=np.asarray(enters, dtype=np.float64),
        t_exit_m=np.asarray(exits, dtype=np.float64),
        num_rays=len(origins),
    )

