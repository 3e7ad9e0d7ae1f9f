"""Drawing the occupancy grid in Meshcat: cell centres coloured from blue (free, p -> 0)
through grey to red (occupied, p -> 1), and the cells never observed as small grey points.

:func:`draw_occupancy_grid` draws one grid; :class:`OccupancyGridVisualizer` is a Drake
system that redraws its ``occupancy`` input whenever the grid changes, keeping every version
as a snapshot so that a Meshcat recording replays the grid as it evolved. By default it
shows what matters for exploration (the cells believed occupied, and the unknown space that
is left) and not the free cells, and it starts hidden: the grid is one layer a user switches
on in Meshcat's controls, so that the first view shows the object and the touches.
"""

from __future__ import annotations

import hashlib

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import EventStatus, LeafSystem

from actor_drake.errors import ConfigError
from actor_drake.planning.occupancy import OccupancyGrid


def occupancy_colors(p) -> np.ndarray:
    """RGB (0 to 255, uint8) of occupancy probabilities ``(N,)``: blue -> grey -> red."""
    p = np.clip(np.asarray(p, dtype=np.float64), 0.0, 1.0)
    blue, grey, red = np.array([40.0, 90.0, 230.0]), np.array([160.0, 160.0, 160.0]), np.array([230.0, 40.0, 40.0])
    low = np.clip(2.0 * p, 0.0, 1.0)[:, None]
    high = np.clip(2.0 * p - 1.0, 0.0, 1.0)[:, None]
    rgb = np.where(p[:, None] < 0.5, blue + (grey - blue) * low, grey + (red - grey) * high)
    return np.round(rgb).astype(np.uint8)


def draw_occupancy_grid(meshcat, grid: OccupancyGrid, path: str = "occupancy_grid", *, show_free: bool = True,
                        show_unknown: bool = False, unknown_tolerance: float = 1e-6) -> int:
    """Show the grid in ``meshcat`` (a pydrake ``Meshcat``) as point clouds under ``path``:
    ``observed``, one point per observed cell of the grid's resolution, coloured by its
    occupancy (free cells left out unless ``show_free``), and, with ``show_unknown``,
    ``unknown``: the cells still at p = 0.5, as small grey points. Returns the number of
    cells drawn."""
    from pydrake.perception import BaseField, Fields, PointCloud

    p = grid.probabilities().reshape(-1)
    unknown = np.abs(p - 0.5) <= unknown_tolerance
    observed = ~unknown if show_free else p > 0.5 + unknown_tolerance
    centres = None
    count = 0
    for name, shown, size in (("observed", observed, 1.0), ("unknown", unknown if show_unknown else None, 0.3)):
        child = f"{path}/{name}"
        if shown is None or not shown.any():
            meshcat.Delete(child)
            continue
        centres = grid.cell_centers_W() if centres is None else centres
        n = int(np.count_nonzero(shown))
        cloud = PointCloud(n, Fields(BaseField.kXYZs | BaseField.kRGBs))
        cloud.mutable_xyzs()[:] = centres[shown].T
        cloud.mutable_rgbs()[:] = occupancy_colors(p[shown]).T
        meshcat.SetObject(child, cloud, point_size=size * grid.config.resolution_m)
        count += n
    return count


class OccupancyGridVisualizer(LeafSystem):
    """Draws the ``occupancy`` input (an OccupancyGrid, or None) in Meshcat when it changes.

    Checked every ``period_s``; each new grid becomes the snapshot ``{path}/{k}`` and is the
    only one visible from that time on (see :func:`draw_occupancy_grid` for ``show_free`` and
    ``show_unknown``); the layer ``path`` itself starts hidden unless ``visible``. The visibility switches carry the simulation time, so
    while the Meshcat is recording they enter its animation. Like Drake's own visualizers it
    does I/O by design and remembers which grid it drew last (not part of the context).
    """

    def __init__(self, meshcat, period_s: float = 0.1, path: str = "occupancy_grid", *, show_free: bool = False,
                 show_unknown: bool = True, visible: bool = False):
        super().__init__()
        if not (np.isfinite(period_s) and period_s > 0):
            raise ConfigError(f"visualizer period must be positive, got {period_s!r}")
        self._meshcat, self._path = meshcat, path.rstrip("/")
        self._show_free, self._show_unknown = show_free, show_unknown
        if not visible:
            meshcat.SetProperty(self._path, "visible", False)
        self._last_digest: str | None = None
        self._num_snapshots = 0
        self.DeclareAbstractInputPort("occupancy", AbstractValue.Make(None))
        self.DeclarePeriodicPublishEvent(period_s, 0.0, self._publish)
        self.DeclareForcedPublishEvent(self._publish)

    @property
    def num_snapshots(self) -> int:
        return self._num_snapshots

    def snapshot_path(self, index: int) -> str:
        return f"{self._path}/{index}"

    def _publish(self, context):
        port = self.get_input_port(0)
        grid = port.Eval(context) if port.HasValue(context) else None
        if grid is None:
            return EventStatus.DidNothing()
        digest = hashlib.blake2b(np.ascontiguousarray(grid.log_odds).tobytes(), digest_size=16).hexdigest()
        if digest == self._last_digest:
            return EventStatus.DidNothing()
        time = context.get_time()
        index = self._num_snapshots
        path = self.snapshot_path(index)
        draw_occupancy_grid(self._meshcat, grid, path, show_free=self._show_free, show_unknown=self._show_unknown)
        # Hidden until now in a recording; then it replaces the previous snapshot.
        self._meshcat.SetProperty(path, "visible", False, 0.0)
        self._meshcat.SetProperty(path, "visible", True, time)
        if index > 0:
            self._meshcat.SetProperty(self.snapshot_path(index - 1), "visible", False, time)
        self._last_digest = digest
        self._num_snapshots += 1
        return EventStatus.Succeeded()
