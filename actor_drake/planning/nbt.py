"""Next-best-touch selection: Monte-Carlo candidate actions and their expected information gain.

The gain of a candidate ``a`` is the prior entropy minus the expected posterior entropy of the
cells its rays observe (cells it does not observe cancel out), under one of two measurement
models (see :mod:`.sensor_model`):

- ``"expected"`` (default): the expectation over the measurement distribution. A ray that
  reaches cell ``c`` with probability ``r_c`` gains ``r_c * (p_c * dH_hit(c) + (1 - p_c) *
  dH_miss(c))`` there, where ``dH`` is the entropy drop of one hit or miss update. This is the
  exact expected gain of a single ray. A cell that several rays of one candidate see counts
  once, with the largest of their reach probabilities (exact when rays see different cells).
  A cell believed free contributes a little negative gain: a hit there would raise its entropy.
- ``"most_likely"``: the entropy drop of the most likely measurement ``z_hat``, applied as one
  scan update (hits win where two rays of the candidate meet).
- ``"guarded"``: the expectation as in ``"expected"``, but a ray reaches a cell only if its
  whole motion does: the executor's guarded motions stop at the first contact of any taxel of
  the moving pad, so ``r_c`` is the product of ``1 - p`` over every cell that any ray of the
  same motion (a touch's pad, a pinch's descent, each closing finger) enters earlier (each
  cell once; cells at the grid's lower clamp stop nothing), and a pinch's closing needs its
  descent to get down without contact
  (:func:`.sensor_model.guarded_reach_probability`). Under ``"expected"`` each of a pad's rays
  goes on alone, so a pinch's twelve descending fingertip rays each sweep the unknown cells
  around a bottle's neck, which no real descent does after its first contact.

Why the expectation is the default: in the most likely measurement unknown cells let rays
through, so long sweeps through unknown free space look most informative. In voxel worlds
(``benchmarks/bench_planning.py``: 30 actions including the initial random touches, the
planner given the object's box as in an episode) NBT with the expected model touched 88
distinct surface cells of a cylinder (3.5 cm radius, 12 cm tall, mean of 8 seeds), with the
most likely model 89, uniform 62 and random 57; on voxelised test objects (3 seeds; expected,
most likely, uniform, random) 120 / 102 / 109 / 125 on bottle_1, 264 / 241 / 92 / 115 on
cup_1 and 222 / 199 / 40 / 111 on the wine glass: the expected model is ahead of the most
likely one on the three test objects and level with it on the cylinder.

All candidates' rays are traversed and scored in one batch (:func:`expected_information_gain`);
:func:`expected_information_gain_brute_force` computes the same numbers by the definitions, one
candidate and one cell at a time, for tests and the benchmark.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from actor_drake.actions.types import PinchAction, TouchAction
from actor_drake.errors import ConfigError
from actor_drake.planning.action_space import (ActionSpaceConfig, enclosing_pinch_xy_m, executable_pinch_depth_m,
                                               executable_touch_travel_m, pinch_depth_range_m, touch_height_range_m, touch_ring_radius_m)
from actor_drake.planning.occupancy import BoundingBox2D, OccupancyGrid, binary_entropy_bits, probability, updated_log_odds
from actor_drake.planning.raycast import traverse, traverse_reference
from actor_drake.planning.sensor_model import (
    TaxelRays,
    action_edge_rays,
    body_pass_log,
    action_rays,
    expected_measurement,
    guarded_reach_probability,
    pinch_edge_rays,
    pinch_rays,
    reach_probability,
    touch_body_rays,
    touch_edge_rays,
    touch_rays,
)
from actor_drake.tactile.layout import DEFAULT_GRIPPER, GripperGeometry
from actor_drake.values import SharedOnCopy


@dataclass(frozen=True, eq=False)
class CandidateSet(SharedOnCopy):
    """Candidate actions as arrays: touches first (indices ``0 .. num_touches - 1``), then
    pinches. Action objects are built only on request (:meth:`action`), so scoring many
    candidates stays array arithmetic."""

    touch_start_W: np.ndarray
    touch_direction_W: np.ndarray
    touch_travel_m: np.ndarray
    pinch_start_W: np.ndarray
    pinch_yaw_rad: np.ndarray
    pinch_depth_m: np.ndarray

    def __post_init__(self):
        for name in ("touch_start_W", "touch_direction_W", "touch_travel_m", "pinch_start_W", "pinch_yaw_rad", "pinch_depth_m"):
            array = np.array(getattr(self, name), dtype=np.float64)
            array.setflags(write=False)
            object.__setattr__(self, name, array)

    @property
    def num_touches(self) -> int:
        return len(self.touch_start_W)

    def __len__(self) -> int:
        return self.num_touches + len(self.pinch_start_W)

    def action(self, index: int) -> TouchAction | PinchAction:
        if not 0 <= index < len(self):
            raise IndexError(f"candidate {index} out of range for {len(self)} candidates")
        if index < self.num_touches:
            # Copies: the actions own their (writable) vectors, the set stays read-only.
            return TouchAction(self.touch_start_W[index].copy(), self.touch_direction_W[index].copy(),
                               float(self.touch_travel_m[index]))
        i = index - self.num_touches
        return PinchAction(self.pinch_start_W[i].copy(), yaw_rad=float(self.pinch_yaw_rad[i]), depth_m=float(self.pinch_depth_m[i]))

    def __iter__(self):
        return (self.action(i) for i in range(len(self)))

    def rays(self, gripper: GripperGeometry = DEFAULT_GRIPPER) -> TaxelRays:
        """All candidates' taxel rays, grouped by candidate index."""
        touch = touch_rays(self.touch_start_W, self.touch_direction_W, self.touch_travel_m, gripper)
        pinch = pinch_rays(self.pinch_start_W, self.pinch_yaw_rad, self.pinch_depth_m, gripper)
        return _joined(touch, pinch, self.num_touches)

    def edge_rays(self, gripper: GripperGeometry = DEFAULT_GRIPPER) -> TaxelRays:
        """The paths of all candidates' leading pads' lower edges (see sensor_model)."""
        touch = touch_edge_rays(self.touch_start_W, self.touch_direction_W, self.touch_travel_m, gripper)
        pinch = pinch_edge_rays(self.pinch_start_W, self.pinch_yaw_rad, self.pinch_depth_m, gripper)
        return _joined(touch, pinch, self.num_touches)


def _joined(touch: TaxelRays, pinch: TaxelRays, num_touches: int) -> TaxelRays:
    return TaxelRays(np.concatenate([touch.origins_W, pinch.origins_W]), np.concatenate([touch.ends_W, pinch.ends_W]),
                     np.concatenate([touch.action_index, pinch.action_index + num_touches]),
                     np.concatenate([touch.finger, pinch.finger]))


def _sample_touch_arrays(rng, bbox: BoundingBox2D, n: int, height_m: float, space: ActionSpaceConfig,
                         max_rounds: int = 10):
    """``n`` touches that the executor accepts (:func:`executable_touch_travel_m`): infeasible
    draws (a grazing line on which the body would reach the box first) are drawn again. With
    ``space.cut_to_executable`` each touch's travel is the executor's, cut where the gripper
    body would come too near the box, so the virtual sensor's rays end where the real ones can;
    and a touch whose cut line cannot bring the pad to the ellipse inscribed in the footprint
    (where a round object's wall would be) is drawn again too: low on a tall object, a
    diagonal line stops in the box's empty corner."""
    starts, directions, travel = _draw_touch_arrays(rng, bbox, n, height_m, space)
    box_height = space.box_height_m or height_m
    center, half = bbox.center_xy_m, bbox.size_xy_m / 2.0

    def usable(starts, directions, travel):
        executable = executable_touch_travel_m(starts, directions, travel, bbox, box_height)
        if space.cut_to_executable:
            executable = np.where(_segment_enters_ellipse(starts, directions, executable, center, half),
                                  executable, np.nan)
        return executable

    executable = usable(starts, directions, travel)
    for _ in range(max_rounds):
        bad = np.isnan(executable)
        if not bad.any():
            break
        redrawn = _draw_touch_arrays(rng, bbox, int(bad.sum()), height_m, space)
        starts[bad], directions[bad], travel[bad] = redrawn
        executable[bad] = usable(starts[bad], directions[bad], travel[bad])
    if space.cut_to_executable:
        travel = np.where(np.isnan(executable), travel, executable)
    return starts, directions, travel


def _segment_enters_ellipse(starts, directions, travel, center_xy_m: np.ndarray, half_xy_m: np.ndarray) -> np.ndarray:
    """Whether the pad centre's path (``travel`` along ``directions`` from ``starts``; NaN:
    none) comes inside the ellipse inscribed in the footprint (its centre and half sizes)."""
    u0 = (starts[:, :2] - center_xy_m) / half_xy_m
    du = directions[:, :2] * np.nan_to_num(travel)[:, None] / half_xy_m
    # The segment's point nearest the ellipse's centre, in coordinates where it is a unit circle.
    s = np.clip(-(u0 * du).sum(axis=1) / np.maximum((du * du).sum(axis=1), 1e-18), 0.0, 1.0)
    return (np.linalg.norm(u0 + s[:, None] * du, axis=1) <= 1.0) & ~np.isnan(travel)


def _draw_touch_arrays(rng, bbox: BoundingBox2D, n: int, height_m: float, space: ActionSpaceConfig):
    radius = touch_ring_radius_m(bbox, space)
    z_low, z_high = touch_height_range_m(height_m, space)
    theta = rng.uniform(0.0, 2.0 * np.pi, n)
    height = rng.uniform(z_low, z_high, n)
    heading = theta + np.pi + rng.uniform(-space.touch_jitter_rad, space.touch_jitter_rad, n)
    center = bbox.center_xy_m
    starts = np.column_stack([center[0] + radius * np.cos(theta), center[1] + radius * np.sin(theta), height])
    directions = np.column_stack([np.cos(heading), np.sin(heading), np.zeros(n)])
    return starts, directions, np.full(n, 2.0 * radius)


def _sample_pinch_arrays(rng, bbox: BoundingBox2D, n: int, height_m: float, space: ActionSpaceConfig):
    depth_low, depth_high = pinch_depth_range_m(height_m, space)
    xy = rng.uniform(bbox.min_xy_m, bbox.max_xy_m, (n, 2))
    yaw = rng.uniform(0.0, np.pi, n)
    depth = rng.uniform(depth_low, depth_high, n)
    if space.enclose_pinches:
        free = int(round(space.top_pinch_share * n))  # left over the box: a tip may land on the top
        xy[free:] = enclosing_pinch_xy_m(xy[free:], yaw[free:], bbox, space)
    if space.cut_to_executable:
        # The executor stops the descent where the gripper body would come down onto the box.
        starts = np.column_stack([xy, np.full(n, height_m)])
        depth = executable_pinch_depth_m(starts, yaw, depth, bbox, space.box_height_m or height_m)
    return np.column_stack([xy, np.full(n, height_m)]), yaw, depth


def sample_touches(rng: np.random.Generator, bbox: BoundingBox2D, n: int, height_m: float,
                   space: ActionSpaceConfig = ActionSpaceConfig()) -> list[TouchAction]:
    """``n`` touches from a ring outside the box, aimed at its centre with jitter."""
    starts, directions, travel = _sample_touch_arrays(rng, bbox, n, height_m, space)
    return [TouchAction(s, d, max_travel_m=float(t)) for s, d, t in zip(starts, directions, travel)]


def sample_pinches(rng: np.random.Generator, bbox: BoundingBox2D, n: int, height_m: float,
                   space: ActionSpaceConfig = ActionSpaceConfig()) -> list[PinchAction]:
    """``n`` pinches from the grid height above random points of the box, random yaw and depth."""
    starts, yaw, depth = _sample_pinch_arrays(rng, bbox, n, height_m, space)
    return [PinchAction(s, yaw_rad=float(w), depth_m=float(d)) for s, w, d in zip(starts, yaw, depth)]


def sample_candidates_touches(rng: np.random.Generator, bbox: BoundingBox2D, n: int, height_m: float,
                              space: ActionSpaceConfig = ActionSpaceConfig()) -> CandidateSet:
    """``n`` touches (as ``sample_touches`` draws them) as a CandidateSet without pinches."""
    starts, directions, travel = _sample_touch_arrays(rng, bbox, n, height_m, space)
    return CandidateSet(starts, directions, travel, np.zeros((0, 3)), np.zeros(0), np.zeros(0))


def sample_candidates(rng: np.random.Generator, bbox: BoundingBox2D, n: int, height_m: float,
                      space: ActionSpaceConfig = ActionSpaceConfig()) -> CandidateSet:
    """``n`` candidates, equally many touches and pinches (an odd one is a touch); draws the
    same numbers as ``sample_touches`` then ``sample_pinches`` would."""
    if n < 1:
        raise ConfigError(f"the number of NBT candidates must be positive, got {n}")
    n_pinch = n // 2
    touches = _sample_touch_arrays(rng, bbox, n - n_pinch, height_m, space)
    pinches = _sample_pinch_arrays(rng, bbox, n_pinch, height_m, space)
    return CandidateSet(*touches, *pinches)


MEASUREMENT_MODELS = ("expected", "most_likely", "guarded")


def _check_model(model: str) -> None:
    if model not in MEASUREMENT_MODELS:
        raise ConfigError(f"unknown measurement model {model!r}; choose one of {', '.join(MEASUREMENT_MODELS)}")


def _cell_gains(grid: OccupancyGrid) -> tuple[np.ndarray, np.ndarray]:
    """Entropy drop (bits) of every cell under one hit and under one miss update."""
    log_odds = grid.log_odds.reshape(-1)
    prior = binary_entropy_bits(probability(log_odds))
    if_hit = prior - binary_entropy_bits(probability(updated_log_odds(log_odds, True, grid.config)))
    if_miss = prior - binary_entropy_bits(probability(updated_log_odds(log_odds, False, grid.config)))
    return if_hit, if_miss


def _guarded_probability(p: np.ndarray, grid: OccupancyGrid) -> np.ndarray:
    """The guarded model takes cells at the grid's lower clamp (believed free as firmly as the
    map can say) as free: at the clamp's 12 %, the few hundred free cells that a pinch's
    descent sweeps would make every descent look certain to stop, and would each count a
    hit's rise in entropy."""
    return np.where(p <= grid.config.p_clamp_min * (1.0 + 1e-9), 0.0, p)


def _max_per_pair(action: np.ndarray, cell: np.ndarray, num_cells: int, values: np.ndarray):
    """One entry per (candidate, cell) pair seen: ``(candidate, cell, max of values)``."""
    key = action * num_cells + cell
    if len(key) == 0:
        return key, key.copy(), np.asarray(values)[:0]
    order = np.argsort(key)  # the order within a pair does not change its maximum
    key = key[order]
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    return key[starts] // num_cells, key[starts] % num_cells, np.maximum.reduceat(values[order], starts)


def _edge_stops_m(p: np.ndarray, grid: OccupancyGrid, edges: TaxelRays, num_candidates: int,
                  occupied_threshold: float) -> np.ndarray:
    """How far each candidate's finger (``(num_candidates, 2)``, metres) moves before its
    pad's lower edge enters a cell believed occupied (p above ``occupied_threshold``);
    infinity where it does not."""
    stops = np.full((num_candidates, 2), np.inf)
    traversal = traverse(edges.origins_W, edges.ends_W, grid.geometry)
    occupied = p[traversal.cell_index] > occupied_threshold
    ray = traversal.ray_index[occupied]
    np.minimum.at(stops, (edges.action_index[ray], edges.finger[ray]), traversal.t_enter_m[occupied])
    return stops


def _visits_before_edge_stops(traversal, rays: TaxelRays, stops: np.ndarray) -> np.ndarray:
    """Which visits of the taxel rays' ``traversal`` come before their finger stops (the
    descent's rays, finger -1, are never stopped by an edge)."""
    finger = rays.finger[traversal.ray_index]
    stop = stops[rays.action_index[traversal.ray_index], np.maximum(finger, 0)]
    return (finger < 0) | (traversal.t_enter_m < stop)


def _kept(traversal, mask: np.ndarray):
    from actor_drake.planning.raycast import Traversal

    return Traversal(traversal.ray_index[mask], traversal.cell_index[mask], traversal.t_enter_m[mask],
                     traversal.t_exit_m[mask], traversal.num_rays)


def expected_information_gain(grid: OccupancyGrid, candidates: CandidateSet | Sequence[TouchAction | PinchAction],
                              model: str = "expected", occupied_threshold: float = 0.5,
                              gripper: GripperGeometry = DEFAULT_GRIPPER, *, blocking_edges: bool = False,
                              with_new_surface: bool = False, free_at_clamp: bool = False,
                              body_blocking: bool = False, finger_link_blocking: bool = False,
                              body_blocking_evidence_only: bool = False):
    """Expected information gain (bits) of every candidate, ``(len(candidates),)``, in one batch.

    ``free_at_clamp``: cells at the grid's lower clamp count as free under ``"expected"`` too,
    as ``"guarded"`` takes them (see :func:`_guarded_probability`): otherwise each such cell
    that a touch's rays cross on their way to the box (the margin known free) subtracts the
    rise in entropy a hit there would bring, and a touch's gain nets out near zero.

    ``body_blocking`` (``"expected"`` and ``"guarded"``): a ray also reaches a cell only if
    nothing stopped the finger's unsensed parts first: the strip below a touch's outer pad
    (:func:`.sensor_model.touch_body_rays`) and a pinch's closing inner-pad rims
    (:func:`.sensor_model.pinch_edge_rays`), each stopping with the probability of the cells
    they enter before (cells at the clamp counting as free). This is the feasibility of the
    gripper's body against the belief: where a touch's finger would meet a shoulder the
    grid has seen below the neck, the touch's rays are predicted to stop there.
    ``finger_link_blocking`` (with ``body_blocking``): the fingers' upper links above the
    pads are in that body too (their faces, behind the pads, meet a wall that flares
    outwards above the pad, or a handle above a pinch, before the pads meet anything).
    ``body_blocking_evidence_only`` (with ``body_blocking``): a cell stops the body with the
    share by which its belief exceeds the prior, ``(p - 0.5) / 0.5``, not with ``p``: an
    unexplored cell (a wall there would meet the pads as much as the body, which the taxel
    rays already count) does not make the body's path look blocked, a surface the touches
    have shown does.

    ``with_new_surface``: also return each candidate's expected number of new surface cells
    (cells not yet believed occupied that it would hit: ``sum reach * p`` over them; under
    ``"most_likely"`` the count of its predicted hits there), as ``(gains, new_cells)``.

    ``occupied_threshold`` is used by the ``"most_likely"`` model, and by ``blocking_edges``:
    a finger's taxel rays end where its pad's unsensed lower edge (a touch's leading pad, a
    pinch's closing pads) would enter a cell believed occupied, as the executor stops
    there (a blocked motion)."""
    _check_model(model)
    is_set = isinstance(candidates, CandidateSet)
    rays = candidates.rays(gripper) if is_set else action_rays(list(candidates), gripper)
    p = probability(grid.log_odds.reshape(-1))
    gain_if_hit, gain_if_miss = _cell_gains(grid)
    if blocking_edges:
        edges = candidates.edge_rays(gripper) if is_set else action_edge_rays(list(candidates), gripper)
        stops = _edge_stops_m(p, grid, edges, len(candidates), occupied_threshold)
        traversal = traverse(rays.origins_W, rays.ends_W, grid.geometry)
        traversal = _kept(traversal, _visits_before_edge_stops(traversal, rays, stops))
    else:
        traversal = None
    if model == "most_likely":
        if traversal is None:
            traversal = traverse(rays.origins_W, rays.ends_W, grid.geometry)
        scan = expected_measurement(p, grid.geometry, rays.origins_W, rays.ends_W, occupied_threshold, traversal)
        action, cell, hit = _max_per_pair(rays.action_index[scan.visit_ray], scan.visit_cell, grid.num_cells,
                                          scan.visit_hit)  # a hit wins over a miss
        gain = np.where(hit, gain_if_hit[cell], gain_if_miss[cell])
        new_surface = hit & (p[cell] <= occupied_threshold)
    else:
        if traversal is None:
            traversal = traverse(rays.origins_W, rays.ends_W, grid.geometry, distances=model == "guarded" or body_blocking)
        p_raw = p
        if model == "guarded" or free_at_clamp:
            p = _guarded_probability(p, grid)
        if model == "guarded":
            reach = guarded_reach_probability(p, traversal, rays)
        else:
            reach = reach_probability(p, traversal)
        if body_blocking:
            p_body = _guarded_probability(p_raw, grid)
            if body_blocking_evidence_only:
                p_body = np.clip(2.0 * p_body - 1.0, 0.0, 1.0)
            reach = reach * _body_pass(candidates, rays, traversal, p_body, grid, gripper, finger_link_blocking)
        action, cell, reach = _max_per_pair(rays.action_index[traversal.ray_index], traversal.cell_index,
                                            grid.num_cells, reach)
        gain = reach * (p[cell] * gain_if_hit[cell] + (1.0 - p[cell]) * gain_if_miss[cell])
        new_surface = reach * p[cell] * (p[cell] <= occupied_threshold)
    gains = np.bincount(action, weights=gain, minlength=len(candidates))
    if with_new_surface:
        return gains, np.bincount(action, weights=np.asarray(new_surface, dtype=np.float64), minlength=len(candidates))
    return gains


def _body_rays(candidates, gripper: GripperGeometry, finger_link: bool) -> TaxelRays:
    """The unsensed parts' paths of every candidate (a CandidateSet or a list of actions)."""
    if isinstance(candidates, CandidateSet):
        touch = touch_body_rays(candidates.touch_start_W, candidates.touch_direction_W, candidates.touch_travel_m, gripper,
                                finger_link=finger_link)
        pinch = pinch_edge_rays(candidates.pinch_start_W, candidates.pinch_yaw_rad, candidates.pinch_depth_m, gripper,
                                finger_link=finger_link)
        return _joined(touch, pinch, candidates.num_touches)
    parts = []
    for index, action in enumerate(candidates):
        if isinstance(action, TouchAction):
            rays = touch_body_rays(action.start_W[None], action.direction_W[None], np.array([action.max_travel_m]), gripper,
                                   finger_link=finger_link)
        else:
            rays = pinch_edge_rays(action.start_W[None], np.array([action.yaw_rad]), np.array([action.depth_m]), gripper,
                                   finger_link=finger_link)
        parts.append(TaxelRays(rays.origins_W, rays.ends_W, np.full(len(rays), index), rays.finger))
    if not parts:
        return TaxelRays(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
    return TaxelRays(*(np.concatenate([getattr(r, name) for r in parts]) for name in ("origins_W", "ends_W", "action_index", "finger")))


def _body_pass(candidates, rays: TaxelRays, traversal, p: np.ndarray, grid: OccupancyGrid,
               gripper: GripperGeometry, finger_link: bool) -> np.ndarray:
    """For every visit of the taxel rays' ``traversal``, the probability that the finger's
    unsensed parts got there unstopped (see ``body_blocking``)."""
    finger = rays.finger[traversal.ray_index].astype(np.int64)
    motion = rays.action_index[traversal.ray_index] * 3 + finger + 1
    return np.exp(body_pass_log(p, _body_rays(candidates, gripper, finger_link), grid.geometry, motion,
                                traversal.t_enter_m))


def expected_information_gain_brute_force(grid: OccupancyGrid, candidates: CandidateSet | Sequence[TouchAction | PinchAction],
                                          model: str = "expected", occupied_threshold: float = 0.5,
                                          gripper: GripperGeometry = DEFAULT_GRIPPER, *,
                                          blocking_edges: bool = False) -> np.ndarray:
    """The same gains by the definitions, one candidate at a time, walking each ray cell by
    cell (reference traversal). ``"most_likely"``: build the expected scan, apply it to a copy
    of the grid and take the drop of the whole grid's entropy. ``"expected"``: carry the
    probability of getting through along each ray. ``"guarded"``: for each visit, the product
    over the cells its motion enters first at a smaller distance. For tests and the benchmark."""
    _check_model(model)
    p = grid.probabilities().reshape(-1)
    p_guarded = np.array([0.0 if value <= grid.config.p_clamp_min * (1.0 + 1e-9) else value for value in p])
    prior_entropy = grid.entropy_bits()
    gain_if_hit, gain_if_miss = _cell_gains(grid)
    gains = []
    for candidate in candidates:
        rays = action_rays([candidate], gripper)
        traversal = traverse_reference(rays.origins_W, rays.ends_W, grid.geometry)
        stop_m = {0: np.inf, 1: np.inf}
        if blocking_edges:
            edges = action_edge_rays([candidate], gripper)
            edge_traversal = traverse_reference(edges.origins_W, edges.ends_W, grid.geometry)
            for r in range(len(edges)):
                for cell, t in zip(edge_traversal.cell_index[edge_traversal.ray_index == r],
                                   edge_traversal.t_enter_m[edge_traversal.ray_index == r]):
                    if p[cell] > occupied_threshold:
                        finger = int(edges.finger[r])
                        stop_m[finger] = min(stop_m[finger], float(t))
                        break
        ray_cells = []
        for r in range(len(rays)):
            mine = traversal.ray_index == r
            cells, enters = traversal.cell_index[mine], traversal.t_enter_m[mine]
            finger = int(rays.finger[r])
            ray_cells.append(cells if finger < 0 else cells[enters < stop_m[finger]])
        if model == "most_likely":
            hits, misses = set(), set()
            for cells in ray_cells:
                for cell in cells:
                    if p[cell] > occupied_threshold:
                        hits.add(int(cell))
                        break
                    misses.add(int(cell))
            posterior = grid.copy()
            posterior.integrate_scan(sorted(hits), sorted(misses - hits))
            gains.append(prior_entropy - posterior.entropy_bits())
        elif model == "guarded":
            best_reach: dict[int, float] = {}
            first_entry: dict[int, dict[int, float]] = {}  # finger -> {cell: first distance of any ray}
            for r, cells in enumerate(ray_cells):
                entries = first_entry.setdefault(int(rays.finger[r]), {})
                for t, cell in zip(traversal.t_enter_m[traversal.ray_index == r], cells):
                    entries[int(cell)] = min(entries.get(int(cell), np.inf), float(t))
            passes = lambda cells: float(np.prod([1.0 - p_guarded[c] for c in cells]))
            descent = passes(first_entry.get(-1, {}))
            for r, cells in enumerate(ray_cells):
                entries = first_entry[int(rays.finger[r])]
                for t, cell in zip(traversal.t_enter_m[traversal.ray_index == r], cells):
                    reach = passes([c for c, t_c in entries.items() if t_c < t])
                    reach *= descent if rays.finger[r] >= 0 else 1.0
                    best_reach[int(cell)] = max(best_reach.get(int(cell), 0.0), reach)
        else:
            best_reach = {}
            for cells in ray_cells:
                reach = 1.0
                for cell in cells:
                    best_reach[int(cell)] = max(best_reach.get(int(cell), 0.0), reach)
                    reach *= 1.0 - p[cell]
        if model != "most_likely":
            q = p_guarded if model == "guarded" else p
            gains.append(sum(r * (q[c] * gain_if_hit[c] + (1.0 - q[c]) * gain_if_miss[c]) for c, r in best_reach.items()))
    return np.asarray(gains)


@dataclass(frozen=True, eq=False)
class NbtDecision(SharedOnCopy):
    """One NBT choice: the candidates, their gains (bits) and the index of the chosen one."""

    candidates: CandidateSet
    gains_bits: np.ndarray
    best: int
    #: Each candidate's correction by realised gains (planning.gain_calibration); None: none.
    factors: np.ndarray | None = None

    def __post_init__(self):
        for name in ("gains_bits", "factors"):
            if getattr(self, name) is not None:
                values = np.array(getattr(self, name), dtype=np.float64)
                values.setflags(write=False)
                object.__setattr__(self, name, values)

    @property
    def factor(self) -> float:
        """The chosen candidate's correction (1 without one)."""
        return 1.0 if self.factors is None else float(self.factors[self.best])

    @property
    def action(self) -> TouchAction | PinchAction:
        return self.candidates.action(self.best)


#: Touches within this angle of a blocked touch's direction count as repeating it.
BLOCKED_TOUCH_ANGLE_RAD = np.pi / 6


def near_blocked(candidates: CandidateSet, blocked: Sequence[TouchAction | PinchAction], radius_m: float) -> np.ndarray:
    """Which candidates repeat a blocked action: a touch whose start lies within
    ``radius_m`` of a blocked touch's and whose direction is within
    ``BLOCKED_TOUCH_ANGLE_RAD`` of it; a pinch whose fingertips' lowest point lies within
    ``radius_m`` of a blocked pinch's (any yaw: what stopped the fingers' sides, a
    shoulder or a rim, is there at every yaw of a round object). ``(len(candidates),)`` bool."""
    near = np.zeros(len(candidates), dtype=bool)
    if radius_m <= 0.0 or not blocked:
        return near
    touches = [a for a in blocked if isinstance(a, TouchAction)]
    pinches = [a for a in blocked if isinstance(a, PinchAction)]
    if touches and candidates.num_touches:
        starts = np.array([a.start_W for a in touches])
        directions = np.array([a.direction_W for a in touches])
        close = np.linalg.norm(candidates.touch_start_W[:, None, :] - starts[None], axis=2) <= radius_m
        aligned = candidates.touch_direction_W @ directions.T >= np.cos(BLOCKED_TOUCH_ANGLE_RAD)
        near[:candidates.num_touches] = (close & aligned).any(axis=1)
    if pinches and len(candidates.pinch_start_W):
        bottoms = np.array([a.start_W - [0.0, 0.0, a.depth_m] for a in pinches])
        candidate_bottoms = candidates.pinch_start_W.copy()
        candidate_bottoms[:, 2] -= candidates.pinch_depth_m
        close = np.linalg.norm(candidate_bottoms[:, None, :] - bottoms[None], axis=2) <= radius_m
        near[candidates.num_touches:] = close.any(axis=1)
    return near


def choose_next_best_touch(rng: np.random.Generator, grid: OccupancyGrid, n_candidates: int,
                           space: ActionSpaceConfig = ActionSpaceConfig(), model: str = "expected",
                           occupied_threshold: float = 0.5, gripper: GripperGeometry = DEFAULT_GRIPPER, *,
                           blocked: Sequence[TouchAction | PinchAction] = (),
                           blocked_radius_m: float = 0.0, blocking_edges: bool = False,
                           gain_factors=None, free_at_clamp: bool = False, body_blocking: bool = False,
                           finger_link_blocking: bool = False, body_blocking_evidence_only: bool = False) -> NbtDecision:
    """Sample ``n_candidates`` actions around the grid's box and pick the largest expected gain
    (the first one on ties), leaving out candidates that repeat a ``blocked`` action (see
    :func:`near_blocked`) unless all do. A blocked action's rays end short of what stopped
    it, so the grid keeps the gain that drew the planner there, and it would be chosen again.
    ``gain_factors``: a function of the candidates giving each one's correction, which
    multiplies its gain for the choice (planning.gain_calibration)."""
    candidates = sample_candidates(rng, grid.bbox, n_candidates, grid.config.height_m, space)
    gains = expected_information_gain(grid, candidates, model, occupied_threshold, gripper,
                                      blocking_edges=blocking_edges, free_at_clamp=free_at_clamp,
                                      body_blocking=body_blocking, finger_link_blocking=finger_link_blocking,
                                      body_blocking_evidence_only=body_blocking_evidence_only)
    factors = None if gain_factors is None else np.asarray(gain_factors(candidates), dtype=np.float64)
    # A believed-free candidate's gain is a little negative: a factor must not raise it.
    score = gains if factors is None else np.where(gains > 0, gains * factors, gains)
    excluded = near_blocked(candidates, blocked, blocked_radius_m)
    if excluded.all():
        excluded[:] = False
    return NbtDecision(candidates, gains, int(np.argmax(np.where(excluded, -np.inf, score))), factors)
