"""Where tactile actions may go around the object's bounding box (metres, radians).

Shared by the NBT candidate sampler and the uniform/random baselines, so that every strategy
proposes actions the robot can run: touch pads outside the box at start, fingertips above the
table, pinches starting at the grid's preset height.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from actor_drake.errors import ConfigError
from actor_drake.planning.occupancy import BoundingBox2D
from actor_drake.tactile.layout import DEFAULT_GRIPPER, OUTER_PAD, GripperGeometry
from actor_drake.values import SharedOnCopy


@dataclass(frozen=True)
class ActionSpaceConfig(SharedOnCopy):
    """Limits of the action space.

    Touches start with the pad ``touch_standoff_m`` outside the box (on a ring that distance
    beyond its half-diagonal for sampled touches, in front of a side for the baselines), aimed
    within ``touch_jitter_rad`` of the box centre, at pad heights that keep the fingertips
    (pointing down, below the pad) at least ``min_tip_height_m`` above the table and the pad
    inside the grid. Pinches start at the grid height and descend until the fingertips are
    between ``min_tip_height_m`` above the table and ``pinch_min_depth_m`` below the start.

    The jitter is small because a touch's heading, not its aim, decides which surface point
    it meets on a round object (the one whose normal opposes the heading); the aim decides
    where on the pad that point lands. Aimed 0.3 rad off the centre (the first release), a
    touch from the ring put the contact up to 2.3 cm off the pad's centre on the can, beyond
    the pad's 1.35 cm half-width (onto its rim or the finger beside it) in about 4 touches
    of 10; at 0.08 rad it stays within 6 to 10 mm (the can to the detergent jug), where
    two taxel columns read it.
    """

    touch_standoff_m: float = 0.03
    touch_jitter_rad: float = 0.08
    min_tip_height_m: float = 0.01
    pinch_min_depth_m: float = 0.05
    #: Sampled actions carry the extent the executor will give them: a touch's travel cut
    #: where the gripper body would come within its clearance of the box, a pinch's depth
    #: where the body would come down onto it (the executor's own rules; the box is the
    #: footprint extruded to the grid height). False: the nominal extent (the first
    #: release), whose rays, for a pinch over a tall object, close the fingers near the
    #: table while the real pinch closes them 8 cm below the object's top at most.
    cut_to_executable: bool = True
    #: Pinches are enclosure grasps (the paper's "antipodal enclosure grasp"): a sampled
    #: pinch's centre is moved along its closing axis until both open inner pads clear the
    #: box's footprint by ``pinch_enclosure_margin_m`` (to the box's centre line where the
    #: box is wider than the open gripper). False: anywhere over the box (the first
    #: releases), which lowers a finger into an open vessel: on the wine glass NBT chose
    #: 12 such pinches of 20, each closing on the rim's few centimetres.
    enclose_pinches: bool = True
    pinch_enclosure_margin_m: float = 0.005
    #: With ``enclose_pinches``, this share of the sampled pinches (the first ones drawn) is
    #: left where it was drawn over the box, so a fingertip may come down on the object's
    #: top (its tip taxels read it, and the descent stops there): the only actions that
    #: reach a top, a cap or a rim from above. 0: every pinch encloses (the first releases).
    top_pinch_share: float = 0.0
    #: Height of the object's bounding box, when known (the explore job knows it: it puts
    #: the grid 3 cm above it); the executor's extent is computed against the footprint
    #: extruded to this height. None: to the grid height, which errs short: a touch whose
    #: gripper body passes over the object's top would be cut as if the object were taller.
    box_height_m: float | None = None

    def __post_init__(self):
        for name in ("touch_standoff_m", "touch_jitter_rad", "min_tip_height_m", "pinch_min_depth_m",
                     "pinch_enclosure_margin_m"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ConfigError(f"action space {name} must be a non-negative number, got {value!r}")
        if not (np.isfinite(self.top_pinch_share) and 0.0 <= self.top_pinch_share <= 1.0):
            raise ConfigError(f"action space top_pinch_share must lie in [0, 1], got {self.top_pinch_share!r}")
        for name in ("cut_to_executable", "enclose_pinches"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ConfigError(f"action space {name} must be true or false, got {getattr(self, name)!r}")
        if self.box_height_m is not None and not (np.isfinite(self.box_height_m) and self.box_height_m > 0):
            raise ConfigError(f"action space box_height_m must be a positive number, got {self.box_height_m!r}")


def touch_ring_radius_m(bbox: BoundingBox2D, space: ActionSpaceConfig) -> float:
    """Radius (about the box centre) of the circle that sampled touches start on."""
    return 0.5 * float(np.linalg.norm(bbox.size_xy_m)) + space.touch_standoff_m


def touch_height_range_m(height_m: float, space: ActionSpaceConfig,
                         gripper: GripperGeometry = DEFAULT_GRIPPER) -> tuple[float, float]:
    """Lowest and highest pad-centre height of a touch: the pad inside the grid and, when the
    box's height is known, its centre no higher than the box's top (a pad centred above it
    meets no more than the top edge with its lowest taxels, while the finger below it
    meets the object's side)."""
    half_pad = OUTER_PAD.size_m[1] / 2.0
    low = max(gripper.pad_center_from_tip_m + space.min_tip_height_m, half_pad)
    high = height_m - half_pad
    if space.box_height_m is not None:
        high = min(high, space.box_height_m)
    if high < low:
        raise ConfigError(f"grid height {height_m} m leaves no room for a touch with its pad centre above {low} m")
    return low, high


def pinch_depth_range_m(height_m: float, space: ActionSpaceConfig) -> tuple[float, float]:
    """Shallowest and deepest descent of a pinch that starts at ``height_m``."""
    deepest = height_m - space.min_tip_height_m
    if deepest < space.pinch_min_depth_m:
        raise ConfigError(f"grid height {height_m} m leaves no room for a pinch of depth {space.pinch_min_depth_m} m")
    return space.pinch_min_depth_m, deepest


def enclosing_pinch_xy_m(xy_m: np.ndarray, yaws_rad: np.ndarray, bbox: BoundingBox2D, space: ActionSpaceConfig,
                         gripper: GripperGeometry = DEFAULT_GRIPPER) -> np.ndarray:
    """Pinch centres ``(N, 2)`` moved along their closing axes (G x, at ``yaws_rad``) just
    enough that both open inner pads (``stroke_m / 2`` either side) clear the footprint
    ``bbox`` by the enclosure margin; the offset across the axis is kept. Where the box is
    wider along the axis than that allows, the centre goes onto the box's centre line."""
    xy = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
    yaw = np.asarray(yaws_rad, dtype=np.float64).reshape(-1)
    axis = np.column_stack([np.cos(yaw), np.sin(yaw)])
    half_size = 0.5 * np.asarray(bbox.size_xy_m)
    half_extent = np.abs(axis) @ half_size  # the box's half-width along each closing axis
    allowed = np.maximum(0.0, 0.5 * gripper.stroke_m - space.pinch_enclosure_margin_m - half_extent)
    along = np.einsum("ij,ij->i", xy - bbox.center_xy_m, axis)
    return xy + (np.clip(along, -allowed, allowed) - along)[:, None] * axis


def _planner_world(bbox: BoundingBox2D, height_m: float, gripper: GripperGeometry):
    from actor_drake.actions.motion import Aabb, GripperEnvelope, MotionConfig

    return (Aabb([*bbox.min_xy_m, 0.0], [*bbox.max_xy_m, height_m]), GripperEnvelope(*gripper.body_box_G(), gripper),
            MotionConfig())


@functools.lru_cache(maxsize=16)
def _touch_line_rule(min_xy_m: tuple[float, float], max_xy_m: tuple[float, float], height_m: float,
                     gripper: GripperGeometry):
    """The executor's touch rule against one box (a decision applies it several times)."""
    from actor_drake.actions.action_plan import TouchLineRule

    return TouchLineRule(*_planner_world(BoundingBox2D(min_xy_m, max_xy_m), height_m, gripper))


def executable_touch_travel_m(starts_W: np.ndarray, directions_W: np.ndarray, travels_m: np.ndarray,
                              bbox: BoundingBox2D, height_m: float,
                              gripper: GripperGeometry = DEFAULT_GRIPPER) -> np.ndarray:
    """How far the executor would run touches ``(N, 3)``, ``(N, 3)``, ``(N,)`` against the box
    ``bbox`` extruded to ``height_m`` (conservative where the object is lower), NaN for those
    it would reject: the executor's own rule, :func:`actor_drake.actions.action_plan.touch_lines`
    (the line is cut where the gripper body would come within its clearance of the box), with
    the model's body box, for all touches at once."""
    rule = _touch_line_rule(bbox.min_xy_m, bbox.max_xy_m, float(height_m), gripper)
    # Horizontal unit directions exactly as TouchAction makes them (to the last bit, so
    # that the executor later judges the very same numbers).
    directions = np.array(directions_W, dtype=np.float64).reshape(-1, 3)
    directions[:, 2] = 0.0
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    lines = rule.lines(np.asarray(starts_W, dtype=np.float64).reshape(-1, 3), directions,
                       np.asarray(travels_m, dtype=np.float64).reshape(-1))
    return np.where(lines.feasible, lines.travel_m, np.nan)


def executable_pinch_depth_m(starts_W: np.ndarray, yaws_rad: np.ndarray, depths_m: np.ndarray,
                             bbox: BoundingBox2D, height_m: float,
                             gripper: GripperGeometry = DEFAULT_GRIPPER) -> np.ndarray:
    """How far the executor would let pinches descend (the executor's rule,
    :func:`actor_drake.actions.action_plan.pinch_depth_m`: the gripper body stays above the
    box ``bbox`` extruded to ``height_m``, the fingertips above the table)."""
    from actor_drake.actions.action_plan import pinch_depths_m

    box, envelope, config = _planner_world(bbox, height_m, gripper)
    return pinch_depths_m(starts_W, yaws_rad, depths_m, box, envelope, config)


def top_probe_pinches(bbox: BoundingBox2D, height_m: float, space: ActionSpaceConfig,
                      gripper: GripperGeometry = DEFAULT_GRIPPER, *, edge: bool = False) -> list:
    """Pinches, open, whose left fingertip comes straight down from the grid height
    (``height_m``), as deep as the executor allows, so that its tip taxels meet whatever is
    highest under it, which horizontal touches and enclosing pinches do not reach:

    - on the footprint's centre (a cap, a lid, a vessel's floor), the closing axis along the
      footprint's shorter side, so the other finger comes down beside the footprint;
    - with ``edge``, then at the middle of one of the footprint's longer edges, the tip pad's
      long side across the edge and its outer end on it: on a vessel its rim, which the centre
      probe passes inside.
    """
    from actor_drake.actions.motion import R_WG
    from actor_drake.actions.types import PinchAction

    size = np.asarray(bbox.size_xy_m, dtype=float)
    center = np.asarray(bbox.center_xy_m, dtype=float)
    tip_G, _ = gripper.taxels_G(gripper.stroke_m)[("left", "tip")]
    tip_xy_G = tip_G.mean(axis=0)[:2]
    across = 0 if size[0] <= size[1] else 1  # the shorter side's axis
    targets = [(0.0 if across == 0 else 0.5 * np.pi, center)]
    if edge:
        # G y (the tip pad's long side) along that axis, the pad's outer end at the edge.
        u = np.eye(2)[across]
        pitch = float(np.ptp(tip_G[:, 1])) / max(len(tip_G) - 1, 1)
        half_pad = 0.5 * (float(np.ptp(tip_G[:, 1])) + pitch)  # the taxel row's span and one taxel
        targets.append((float(np.arctan2(u[0], -u[1])), center + (0.5 * size[across] - half_pad) * u))
    probes = []
    for yaw, tip_W in targets:
        start = np.array([*(tip_W - R_WG(yaw)[:2, :2] @ tip_xy_G), height_m])
        _, depth = pinch_depth_range_m(height_m, space)
        if space.cut_to_executable:
            depth = float(executable_pinch_depth_m(start[None], np.array([yaw]), np.array([depth]), bbox,
                                                   space.box_height_m or height_m, gripper)[0])
        probes.append(PinchAction(start, yaw_rad=yaw, depth_m=depth))
    return probes
