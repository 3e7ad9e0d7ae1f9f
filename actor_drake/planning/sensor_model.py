"""The virtual tactile sensor: one ray per taxel of the pads an action sweeps, in W.

Geometry comes from :mod:`actor_drake.tactile.layout` and the conventions of
:mod:`actor_drake.actions.types`, so the planner's rays are the ones the executor sweeps:

- **Touch**: fingers down (G's z along -W z), yawed so that the left finger's outer pad
  (normal +G x) faces the motion direction ``d``; ``start_W`` is that pad's centre. The
  executor touches with the fingers open (the pad leads the body), but the taxels' offsets
  from the pad centre do not depend on the opening, so they are taken at opening 0. Each of its 9 taxels casts a ray along ``d`` for ``max_travel_m``.
- **Pinch**: gripper fully open, fingers down, closing axis G x yawed by ``yaw_rad`` from W x,
  tool centre point (between the fingertips) at ``start_W``. The approach sweep: the 6 + 6
  fingertip taxels cast rays straight down by ``depth_m``. The closing sweep: at the bottom,
  the 16 + 16 inner-pad taxels cast rays along the closing axis from their fully open to
  their closed position.

Two models of what a ray will measure in the current grid:

- :func:`expected_measurement`, the most likely measurement: a ray stops in the first cell
  whose occupancy probability exceeds ``occupied_threshold`` (default 0.5, more likely
  occupied than free), its expected hit; the cells before it are expected misses, and a ray
  meeting no such cell is a miss along its whole length. Deterministic; unknown cells
  (p = 0.5) let rays pass.
- :func:`reach_probability`, the measurement distribution: a ray stops in each cell it
  enters with that cell's occupancy probability, so it reaches a cell with the product of
  ``1 - p`` over the cells before it. Expectations over this distribution are exact and
  need no sampling, so they are as reproducible as the most likely measurement.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from actor_drake.actions.types import PinchAction, TouchAction
from actor_drake.planning.raycast import GridGeometry, Traversal, traverse
from actor_drake.tactile.layout import DEFAULT_GRIPPER, INNER_PAD, OUTER_PAD, GripperGeometry


@dataclass(frozen=True, eq=False)
class TaxelRays:
    """Ray segments ``origins_W[r] -> ends_W[r]``, the index of the action that casts each,
    and which of its fingers moves it (``finger``: 0 for a touch's leading finger, 0 and 1
    for a pinch's closing fingers, -1 for a pinch's descent; None where not needed)."""

    origins_W: np.ndarray
    ends_W: np.ndarray
    action_index: np.ndarray
    finger: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.origins_W)


def rotation_fingers_down_WG(yaw_rad) -> np.ndarray:
    """``R_WG`` of a gripper pointing down with its G x yawed by ``yaw_rad`` about W z, ``(N, 3, 3)``."""
    yaw = np.atleast_1d(np.asarray(yaw_rad, dtype=np.float64))
    c, s, zero = np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)
    x_axis = np.stack([c, s, zero], axis=-1)
    y_axis = np.stack([s, -c, zero], axis=-1)  # z x x with z = -W z
    z_axis = np.broadcast_to([0.0, 0.0, -1.0], x_axis.shape)
    return np.stack([x_axis, y_axis, z_axis], axis=-1)


def _place(R_WG: np.ndarray, offsets_G: np.ndarray, anchor_W: np.ndarray) -> np.ndarray:
    """Points ``anchor + R_WG offset`` for every action and offset, ``(N * T, 3)`` action-major."""
    return (np.matmul(offsets_G, R_WG.transpose(0, 2, 1)) + anchor_W[:, None, :]).reshape(-1, 3)


@functools.lru_cache(maxsize=8)
def _touch_taxels_from_pad_center_G(gripper: GripperGeometry) -> np.ndarray:
    """The left outer pad's taxels relative to its centre, in G (independent of the opening)."""
    pad_center_G = gripper.pad_frames_G(0.0)[("left", "outer")][:3, 3]
    offsets = gripper.taxels_G(0.0)[("left", "outer")][0] - pad_center_G
    offsets.setflags(write=False)
    return offsets


@functools.lru_cache(maxsize=8)
def _touch_edge_from_pad_center_G(gripper: GripperGeometry) -> np.ndarray:
    """The left outer pad's lower edge (see GripperGeometry.pad_lower_edge_G) relative to
    its centre, in G."""
    pad_center_G = gripper.pad_frames_G(0.0)[("left", "outer")][:3, 3]
    offsets = gripper.pad_lower_edge_G(0.0, ("left", "outer")) - pad_center_G
    offsets.setflags(write=False)
    return offsets


#: How far the finger's upper link (from above the pads up to the knuckle) sits behind the
#: pad surfaces: the pads stand proud of it (world.gripper_model.FINGER_RECESS_M). An object
#: that flares by more than this above the pad over the link's length (a tapered cup's wall
#: above a low touch, a jug's handle above a pinch) meets the link first.
FINGER_LINK_SETBACK_M = 0.006


@functools.lru_cache(maxsize=8)
def _finger_link_rows_G(gripper: GripperGeometry) -> np.ndarray:
    """z in G of the sampled rows of a finger's upper link: from the pads' upper edge to the
    knuckle, at most a centimetre (a grid cell) apart."""
    pad_top = gripper.tcp_z_m - gripper.pad_center_from_tip_m - max(OUTER_PAD.size_m[1], INNER_PAD.size_m[1]) / 2.0
    rows = np.linspace(pad_top, gripper.body_length_m, int(np.ceil((pad_top - gripper.body_length_m) / 0.01)) + 1)
    rows.setflags(write=False)
    return rows


def _across_finger(gripper: GripperGeometry) -> tuple[float, float, float]:
    half_width = 0.45 * gripper.finger_width_m
    return (-half_width, 0.0, half_width)


@functools.lru_cache(maxsize=8)
def _pinch_edges_from_tcp_G(gripper: GripperGeometry, finger_link: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The inner pads' lower edges open and closed relative to the TCP, in G (left then
    right), and each point's finger (0 left, 1 right); with ``finger_link`` also the rows
    of each finger's upper link's inner face (:data:`FINGER_LINK_SETBACK_M` behind the pad)."""
    tcp_G = np.array([0.0, 0.0, gripper.tcp_z_m])
    fingers = ("left", "right")
    opened = [gripper.pad_lower_edge_G(gripper.stroke_m, (f, "inner")) - tcp_G for f in fingers]
    closed = [gripper.pad_lower_edge_G(0.0, (f, "inner")) - tcp_G for f in fingers]
    if finger_link:
        for i, sign in enumerate((1.0, -1.0)):
            face = [[0.0, y, z - gripper.tcp_z_m] for z in _finger_link_rows_G(gripper) for y in _across_finger(gripper)]
            face = np.array(face)
            for points, opening in ((opened, gripper.stroke_m), (closed, 0.0)):
                x = sign * (gripper.finger_inner_x(opening) + FINGER_LINK_SETBACK_M)
                points[i] = np.concatenate([points[i], face + [x, 0.0, 0.0]])
    finger = np.concatenate([np.full(len(points), i) for i, points in enumerate(opened)])
    opened, closed = np.concatenate(opened), np.concatenate(closed)
    for array in (opened, closed, finger):
        array.setflags(write=False)
    return opened, closed, finger


@functools.lru_cache(maxsize=8)
def _pinch_taxels_from_tcp_G(gripper: GripperGeometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fingertip taxels (open), inner-pad taxels open and closed, relative to the TCP, in G."""
    tcp_G = np.array([0.0, 0.0, gripper.tcp_z_m])
    opened, closed = gripper.taxels_G(gripper.stroke_m), gripper.taxels_G(0.0)
    fingers = ("left", "right")
    tips = np.concatenate([opened[(f, "tip")][0] for f in fingers]) - tcp_G
    inner_open = np.concatenate([opened[(f, "inner")][0] for f in fingers]) - tcp_G
    inner_closed = np.concatenate([closed[(f, "inner")][0] for f in fingers]) - tcp_G
    for offsets in (tips, inner_open, inner_closed):
        offsets.setflags(write=False)
    return tips, inner_open, inner_closed


def touch_rays(start_W, direction_W, max_travel_m, gripper: GripperGeometry = DEFAULT_GRIPPER) -> TaxelRays:
    """Rays of a batch of touches: ``start_W``, ``direction_W`` ``(N, 3)``, ``max_travel_m`` ``(N,)``."""
    start = np.asarray(start_W, dtype=np.float64).reshape(-1, 3)
    direction = np.asarray(direction_W, dtype=np.float64).reshape(-1, 3)
    travel = np.broadcast_to(np.asarray(max_travel_m, dtype=np.float64), (len(start),))
    taxels_G = _touch_taxels_from_pad_center_G(gripper)
    R_WG = rotation_fingers_down_WG(np.arctan2(direction[:, 1], direction[:, 0]))
    origins = _place(R_WG, taxels_G, start)
    per_action = len(taxels_G)
    ends = origins + np.repeat(direction * travel[:, None], per_action, axis=0)
    return TaxelRays(origins, ends, np.repeat(np.arange(len(start)), per_action),
                     np.zeros(len(origins), dtype=np.int64))


def touch_edge_rays(start_W, direction_W, max_travel_m, gripper: GripperGeometry = DEFAULT_GRIPPER) -> TaxelRays:
    """The paths of a batch of touches' leading-pad lower edges (finger 0), as
    :func:`touch_rays` casts the taxels'."""
    return _touch_paths(start_W, direction_W, max_travel_m, _touch_edge_from_pad_center_G(gripper))


def _touch_paths(start_W, direction_W, max_travel_m, offsets_G: np.ndarray) -> TaxelRays:
    """The paths of points ``offsets_G`` (from the leading pad's centre, in G) of a batch of
    touches (finger 0), each moved along its direction for its travel."""
    start = np.asarray(start_W, dtype=np.float64).reshape(-1, 3)
    direction = np.asarray(direction_W, dtype=np.float64).reshape(-1, 3)
    travel = np.broadcast_to(np.asarray(max_travel_m, dtype=np.float64), (len(start),))
    origins = _place(rotation_fingers_down_WG(np.arctan2(direction[:, 1], direction[:, 0])), offsets_G, start)
    ends = origins + np.repeat(direction * travel[:, None], len(offsets_G), axis=0)
    return TaxelRays(origins, ends, np.repeat(np.arange(len(start)), len(offsets_G)), np.zeros(len(origins), dtype=np.int64))


#: Where the finger's unsensed body below a touch's outer pad lies, from the pad's centre:
#: set back from the pad's face (the web and the fingertip sit behind the soft pad), down to
#: the fingertip, across the finger's width. On a bottle whose shoulder widens below its neck
#: by more than the set-back, this strip meets the shoulder before the pad meets the neck
#: (the executor then stops the touch, blocked, with nothing sensed).
TOUCH_BODY_SETBACK_M = 0.006


@functools.lru_cache(maxsize=8)
def _touch_body_from_pad_center_G(gripper: GripperGeometry, finger_link: bool = False) -> np.ndarray:
    """Points of the left finger's unsensed strip below its outer pad, relative to the pad's
    centre, in G: two heights (just below the pad, the tip) by three across the width; with
    ``finger_link`` also the rows of its upper link's outer face above the pad (G z points
    to the tips, so those offsets are negative)."""
    half_pad = OUTER_PAD.size_m[1] / 2.0
    heights = (half_pad + 0.5 * (gripper.pad_center_from_tip_m - half_pad), gripper.pad_center_from_tip_m)
    offsets = [[-TOUCH_BODY_SETBACK_M, y, z] for z in heights for y in _across_finger(gripper)]
    if finger_link:
        pad_z = gripper.tcp_z_m - gripper.pad_center_from_tip_m
        offsets += [[-FINGER_LINK_SETBACK_M, y, z - pad_z] for z in _finger_link_rows_G(gripper)
                    for y in _across_finger(gripper)]
    offsets = np.array(offsets)
    offsets.setflags(write=False)
    return offsets


def touch_body_rays(start_W, direction_W, max_travel_m, gripper: GripperGeometry = DEFAULT_GRIPPER, *,
                    finger_link: bool = False) -> TaxelRays:
    """The paths of a batch of touches' unsensed finger strips below the outer pad (finger 0),
    as :func:`touch_rays` casts the taxels'; with ``finger_link`` also the finger's upper link
    above the pad."""
    return _touch_paths(start_W, direction_W, max_travel_m, _touch_body_from_pad_center_G(gripper, finger_link))


def body_pass_log(occupancy_probability, body: TaxelRays, geometry: GridGeometry, query_motion: np.ndarray,
                  query_t_m: np.ndarray) -> np.ndarray:
    """``log prod(1 - p)`` over the distinct cells that the unsensed ``body`` rays of each
    motion (``action * 3 + finger + 1``, as :func:`guarded_reach_probability` numbers them)
    enter before the distance ``query_t_m`` along it, each cell once at its first entry: the
    log-probability that nothing the taxels cannot feel stopped the motion before there."""
    p = np.asarray(occupancy_probability, dtype=np.float64).reshape(-1)
    out = np.zeros(len(query_motion))
    if len(body) == 0 or len(query_motion) == 0:
        return out
    traversal = traverse(body.origins_W, body.ends_W, geometry)
    if len(traversal) == 0:
        return out
    ray = traversal.ray_index
    motion = body.action_index[ray] * 3 + body.finger[ray].astype(np.int64) + 1
    num_cells = int(traversal.cell_index.max()) + 1
    pair = motion * num_cells + traversal.cell_index
    by_pair = np.lexsort((traversal.t_enter_m, pair))
    first = np.r_[True, pair[by_pair][1:] != pair[by_pair][:-1]]
    entry = by_pair[first]
    log_pass = np.log1p(-np.minimum(p[traversal.cell_index[entry]], 1.0 - 1e-12))
    key = motion[entry] * 1e3 + traversal.t_enter_m[entry]
    order = np.argsort(key, kind="stable")
    sorted_key, through = key[order], np.r_[0.0, np.cumsum(log_pass[order])]
    query_motion = np.asarray(query_motion, dtype=np.int64)
    high = np.searchsorted(sorted_key, query_motion * 1e3 + np.asarray(query_t_m), side="left")
    low = np.searchsorted(sorted_key, query_motion * 1e3, side="left")
    return through[high] - through[low]


def pinch_rays(start_W, yaw_rad, depth_m, gripper: GripperGeometry = DEFAULT_GRIPPER) -> TaxelRays:
    """Rays of a batch of pinches (approach sweep of the tips, then the closing sweep)."""
    start = np.asarray(start_W, dtype=np.float64).reshape(-1, 3)
    n = len(start)
    yaw = np.broadcast_to(np.asarray(yaw_rad, dtype=np.float64), (n,))
    depth = np.broadcast_to(np.asarray(depth_m, dtype=np.float64), (n,))
    R_WG = rotation_fingers_down_WG(yaw)
    tips_G, inner_open_G, inner_closed_G = _pinch_taxels_from_tcp_G(gripper)

    bottom = start - depth[:, None] * np.array([0.0, 0.0, 1.0])
    n_tips, n_inner = len(tips_G), len(inner_open_G)
    origins = np.concatenate([_place(R_WG, tips_G, start).reshape(n, n_tips, 3),
                              _place(R_WG, inner_open_G, bottom).reshape(n, n_inner, 3)], axis=1)
    ends = np.concatenate([_place(R_WG, tips_G, bottom).reshape(n, n_tips, 3),
                           _place(R_WG, inner_closed_G, bottom).reshape(n, n_inner, 3)], axis=1)
    finger = np.tile(np.r_[np.full(n_tips, -1), np.repeat([0, 1], n_inner // 2)], n)
    return TaxelRays(origins.reshape(-1, 3), ends.reshape(-1, 3), np.repeat(np.arange(n), n_tips + n_inner), finger)


def pinch_edge_rays(start_W, yaw_rad, depth_m, gripper: GripperGeometry = DEFAULT_GRIPPER, *,
                    finger_link: bool = False) -> TaxelRays:
    """The closing paths of a batch of pinches' inner-pad lower edges (finger 0 left, 1 right);
    with ``finger_link`` also each finger's upper link's inner face above the pad."""
    start = np.asarray(start_W, dtype=np.float64).reshape(-1, 3)
    n = len(start)
    R_WG = rotation_fingers_down_WG(np.broadcast_to(np.asarray(yaw_rad, dtype=np.float64), (n,)))
    bottom = start - np.broadcast_to(np.asarray(depth_m, dtype=np.float64), (n,))[:, None] * np.array([0.0, 0.0, 1.0])
    opened_G, closed_G, finger = _pinch_edges_from_tcp_G(gripper, finger_link)
    return TaxelRays(_place(R_WG, opened_G, bottom), _place(R_WG, closed_G, bottom),
                     np.repeat(np.arange(n), len(opened_G)), np.tile(finger, n))


def action_rays(actions: Sequence[TouchAction | PinchAction], gripper: GripperGeometry = DEFAULT_GRIPPER) -> TaxelRays:
    """Rays of a mixed list of actions, grouped by action in list order."""
    actions = list(actions)
    touch_ids = [i for i, a in enumerate(actions) if isinstance(a, TouchAction)]
    pinch_ids = [i for i, a in enumerate(actions) if isinstance(a, PinchAction)]
    if len(touch_ids) + len(pinch_ids) != len(actions):
        bad = next(a for a in actions if not isinstance(a, (TouchAction, PinchAction)))
        raise TypeError(f"not a TouchAction or PinchAction: {bad!r}")
    parts = []
    if touch_ids:
        touches = [actions[i] for i in touch_ids]
        rays = touch_rays(np.array([a.start_W for a in touches]), np.array([a.direction_W for a in touches]),
                          np.array([a.max_travel_m for a in touches]), gripper)
        parts.append((rays, np.asarray(touch_ids)))
    if pinch_ids:
        pinches = [actions[i] for i in pinch_ids]
        rays = pinch_rays(np.array([a.start_W for a in pinches]), np.array([a.yaw_rad for a in pinches]),
                          np.array([a.depth_m for a in pinches]), gripper)
        parts.append((rays, np.asarray(pinch_ids)))
    if not parts:
        return TaxelRays(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
    origins = np.concatenate([r.origins_W for r, _ in parts])
    ends = np.concatenate([r.ends_W for r, _ in parts])
    index = np.concatenate([ids[r.action_index] for r, ids in parts])
    finger = np.concatenate([r.finger for r, _ in parts])
    order = np.argsort(index, kind="stable")
    return TaxelRays(origins[order], ends[order], index[order], finger[order])


def action_edge_rays(actions: Sequence[TouchAction | PinchAction], gripper: GripperGeometry = DEFAULT_GRIPPER) -> TaxelRays:
    """:func:`touch_edge_rays` and :func:`pinch_edge_rays` of a mixed list of actions."""
    actions = list(actions)
    parts = []
    for kind, make in ((TouchAction, lambda a: touch_edge_rays(np.array([x.start_W for x in a]),
                                                               np.array([x.direction_W for x in a]),
                                                               np.array([x.max_travel_m for x in a]), gripper)),
                       (PinchAction, lambda a: pinch_edge_rays(np.array([x.start_W for x in a]),
                                                               np.array([x.yaw_rad for x in a]),
                                                               np.array([x.depth_m for x in a]), gripper))):
        ids = np.array([i for i, a in enumerate(actions) if isinstance(a, kind)], dtype=np.int64)
        if len(ids):
            parts.append((make([actions[i] for i in ids]), ids))
    if not parts:
        return TaxelRays(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
    index = np.concatenate([ids[r.action_index] for r, ids in parts])
    order = np.argsort(index, kind="stable")
    return TaxelRays(np.concatenate([r.origins_W for r, _ in parts])[order],
                     np.concatenate([r.ends_W for r, _ in parts])[order], index[order],
                     np.concatenate([r.finger for r, _ in parts])[order])


@dataclass(frozen=True, eq=False)
class ExpectedScan:
    """The expected measurement of a set of rays.

    ``visit_*`` list the cells each ray is expected to observe (grouped by ray, in order):
    ``visit_hit`` marks a ray's expected stop cell. ``ray_hit`` and ``ray_ends_W`` describe the
    expected ray itself: whether it stops, and where (the middle of its stop cell's segment,
    or its full end).
    """

    visit_ray: np.ndarray
    visit_cell: np.ndarray
    visit_hit: np.ndarray
    ray_hit: np.ndarray
    ray_ends_W: np.ndarray


def expected_measurement(occupancy_probability, geometry: GridGeometry, origins_W, ends_W,
                         occupied_threshold: float = 0.5, traversal: Traversal | None = None) -> ExpectedScan:
    """Expected measurement of rays through a grid of occupancy probabilities (flat or shaped)."""
    origins = np.asarray(origins_W, dtype=np.float64).reshape(-1, 3)
    ends = np.asarray(ends_W, dtype=np.float64).reshape(-1, 3)
    p = np.asarray(occupancy_probability, dtype=np.float64).reshape(-1)
    if traversal is None:
        traversal = traverse(origins, ends, geometry)
    num_rays = len(origins)
    occupied = p[traversal.cell_index] > occupied_threshold
    # Visits are grouped by ray and ordered along it: the first occupied visit of each ray.
    occupied_visits = np.flatnonzero(occupied)
    occupied_rays = traversal.ray_index[occupied_visits]
    first = np.ones(len(occupied_visits), dtype=bool)
    first[1:] = occupied_rays[1:] != occupied_rays[:-1]
    stop_visit = np.full(num_rays, np.iinfo(np.int64).max)
    stop_visit[occupied_rays[first]] = occupied_visits[first]

    visit_number = np.arange(len(traversal))
    keep = visit_number <= stop_visit[traversal.ray_index]
    visit_hit = (visit_number == stop_visit[traversal.ray_index])[keep]

    ray_hit = np.zeros(num_rays, dtype=bool)
    ray_ends = ends.copy()
    hit_rays = occupied_rays[first]
    if len(hit_rays):
        ray_hit[hit_rays] = True
        stop = stop_visit[hit_rays]
        t_mid = 0.5 * (traversal.t_enter_m[stop] + traversal.t_exit_m[stop])
        delta = ends[hit_rays] - origins[hit_rays]
        length = np.linalg.norm(delta, axis=1, keepdims=True)
        direction = delta / np.where(length > 0.0, length, 1.0)
        ray_ends[hit_rays] = origins[hit_rays] + direction * t_mid[:, None]
    return ExpectedScan(traversal.ray_index[keep], traversal.cell_index[keep], visit_hit, ray_hit, ray_ends)


def reach_probability(occupancy_probability, traversal: Traversal) -> np.ndarray:
    """For every visit of ``traversal``, the probability that its ray gets into that cell when
    each cell stops it with its occupancy probability: ``prod(1 - p)`` over the ray's earlier
    visits (1 for a ray's first cell)."""
    p = np.asarray(occupancy_probability, dtype=np.float64).reshape(-1)[traversal.cell_index]
    log_pass = np.log1p(-np.minimum(p, 1.0 - 1e-12))
    through = np.cumsum(log_pass)  # inclusive, across rays
    first = np.ones(len(traversal), dtype=bool)
    first[1:] = traversal.ray_index[1:] != traversal.ray_index[:-1]
    starts = np.flatnonzero(first)
    before_ray = np.where(starts > 0, through[np.maximum(starts - 1, 0)], 0.0)
    return np.exp(through - log_pass - before_ray[np.cumsum(first) - 1])


def guarded_reach_probability(occupancy_probability, traversal: Traversal, rays: TaxelRays) -> np.ndarray:
    """For every visit of ``traversal`` (of ``rays``), the probability that the motion moving
    its ray gets into that cell, when that motion stops at the first contact of any of its
    taxels (the executor's guarded motions): ``prod(1 - p)`` over the distinct cells that the
    same motion (the same action and finger, ``rays.finger``) enters earlier along it, each
    once, at its first entry by any of the motion's rays. A pinch's closing (fingers 0 and 1)
    happens only after its descent (finger -1) went its whole depth without contact, so its
    visits also carry the product over the descent's cells."""
    p = np.asarray(occupancy_probability, dtype=np.float64).reshape(-1)
    if len(traversal) == 0:
        return np.zeros(0)
    ray = traversal.ray_index
    action = rays.action_index[ray]
    finger = np.zeros(len(ray), dtype=np.int64) if rays.finger is None else rays.finger[ray].astype(np.int64)
    motion = action * 3 + finger + 1  # each action's descent, then its two closing fingers
    # Each (motion, cell) once, at its earliest entry.
    num_cells = int(traversal.cell_index.max()) + 1
    pair = motion * num_cells + traversal.cell_index
    by_pair = np.lexsort((traversal.t_enter_m, pair))
    first = np.r_[True, pair[by_pair][1:] != pair[by_pair][:-1]]
    entry = by_pair[first]
    cell_p = p[traversal.cell_index[entry]]
    log_pass = np.log1p(-np.minimum(cell_p, 1.0 - 1e-12))
    # Cumulative sums along each motion, looked up by (motion, distance): keys sort by motion,
    # then by distance (distances are far below 1e3 m).
    entry_key = motion[entry] * 1e3 + traversal.t_enter_m[entry]
    order = np.argsort(entry_key, kind="stable")
    sorted_key = entry_key[order]
    through = np.r_[0.0, np.cumsum(log_pass[order])]

    def summed(low_key, high_key):  # log-pass over the motion entries with low <= key < high
        return through[np.searchsorted(sorted_key, high_key, side="left")] - through[
            np.searchsorted(sorted_key, low_key, side="left")]

    log_reach = summed(motion * 1e3, motion * 1e3 + traversal.t_enter_m)
    # A finger's visits also need its action's whole descent (motion 3 a; a touch has none).
    closing = finger >= 0
    log_reach[closing] += summed(action * 3e3, (action * 3 + 1) * 1e3)[closing]
    return np.exp(log_reach)
