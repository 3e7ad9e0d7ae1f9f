"""The data that flows between the planner and the executor (world frame W, metres).

Conventions (see ``actor_drake.tactile.layout`` for the gripper frame G):

- A **touch** ``a_t = {s_t, d_t}`` holds the gripper open (``MotionConfig.touch_opening_m``;
  the taxels' layout relative to the leading pad does not depend on it), fingers pointing down
  (G's z along -W z), yawed so that the left finger's outer 3x3 pad faces ``d_t``.
  ``start_W`` is the centre of that leading pad's surface at the start; the pad then
  moves in a guarded straight line along the horizontal unit vector ``direction_W``
  for at most ``max_travel_m``.
- A **pinch** ``a_p = {s_p}`` starts with the fully open gripper, fingers down, its
  tool centre point (mid-point of the fingertips) at ``start_W`` above the object;
  it descends vertically by ``depth_m`` (stopping early if a fingertip touches), then
  closes along G's x, which is yawed by ``yaw_rad`` about W z from W x.

Every action sent to the executor carries an ``action_id``: the number of the decision
that produced it (the planner's, or :class:`~actor_drake.actions.episode.Episode`'s count).
The executor starts an action when the id changes and echoes it in the
:class:`ActionResult`, so two equal actions in a row are two actions (values can repeat;
decisions do not).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field, replace

import numpy as np


def _vector3(value, name: str) -> np.ndarray:
    v = np.asarray(value, dtype=np.float64).reshape(-1)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be 3 finite numbers, got {value!r}")
    return v


@dataclass(frozen=True)
class TouchAction:
    start_W: np.ndarray
    direction_W: np.ndarray
    max_travel_m: float = 0.25
    #: The decision that produced this action (None until stamped; see the module docstring).
    action_id: int | None = None
    kind: str = field(default="touch", init=False)

    def __post_init__(self):
        start = _vector3(self.start_W, "touch start")
        direction = _vector3(self.direction_W, "touch direction")
        direction[2] = 0.0  # touches are horizontal
        norm = np.linalg.norm(direction)
        if norm < 1e-9:
            raise ValueError("touch direction must have a horizontal component")
        object.__setattr__(self, "start_W", start)
        object.__setattr__(self, "direction_W", direction / norm)

    def to_dict(self) -> dict:
        return {"kind": self.kind, "start_W": self.start_W.tolist(),
                "direction_W": self.direction_W.tolist(), "max_travel_m": self.max_travel_m,
                **_id_entry(self.action_id)}


@dataclass(frozen=True)
class PinchAction:
    start_W: np.ndarray
    yaw_rad: float = 0.0
    depth_m: float = 0.15
    #: The decision that produced this action (None until stamped; see the module docstring).
    action_id: int | None = None
    kind: str = field(default="pinch", init=False)

    def __post_init__(self):
        object.__setattr__(self, "start_W", _vector3(self.start_W, "pinch start"))
        if not (np.isfinite(self.depth_m) and self.depth_m >= 0):
            raise ValueError(f"pinch depth must be a non-negative number, got {self.depth_m!r}")

    def to_dict(self) -> dict:
        return {"kind": self.kind, "start_W": self.start_W.tolist(),
                "yaw_rad": float(self.yaw_rad), "depth_m": float(self.depth_m),
                **_id_entry(self.action_id)}


def _id_entry(action_id: int | None) -> dict:
    return {} if action_id is None else {"action_id": int(action_id)}


def stamped(action: TouchAction | PinchAction, action_id: int) -> TouchAction | PinchAction:
    """A copy of ``action`` carrying the decision id ``action_id``."""
    return replace(action, action_id=int(action_id))


class Outcome(str, enum.Enum):
    CONTACT = "contact"    # at least one taxel passed the threshold
    MISS = "miss"          # the guarded move reached its end without contact
    REJECTED = "rejected"  # unreachable or colliding; not executed (see reason)


def _empty3() -> np.ndarray:
    return np.zeros((0, 3))


@dataclass
class ActionResult:
    """What an executed action found.

    ``ray_origins_W``/``ray_ends_W`` are the taxel rays it swept (one per taxel of the
    pads involved); a ray with ``ray_hit`` True ended on the surface (its end cell is
    occupied), otherwise the whole segment was observed free. ``blocked``: a motion stopped
    on something no taxel senses (a finger's web, a pad's rim), so the rays end short of
    what stopped them; ``blocked_ray_origins_W``/``blocked_ray_ends_W`` then say where it
    most likely was (along the leading pads' lower edges; each ends on it, a hit).
    """

    action: TouchAction | PinchAction
    outcome: Outcome
    contact_points_W: np.ndarray = field(default_factory=_empty3)
    contact_normals_W: np.ndarray = field(default_factory=_empty3)
    ray_origins_W: np.ndarray = field(default_factory=_empty3)
    ray_ends_W: np.ndarray = field(default_factory=_empty3)
    ray_hit: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    sim_duration_s: float = 0.0
    wall_duration_s: float = 0.0
    reason: str = ""
    blocked: bool = False
    blocked_ray_origins_W: np.ndarray = field(default_factory=_empty3)
    blocked_ray_ends_W: np.ndarray = field(default_factory=_empty3)

    def to_dict(self) -> dict:
        return {
            "action": self.action.to_dict(),
            "outcome": self.outcome.value,
            "num_contact_points": int(len(self.contact_points_W)),
            "contact_points_W": np.asarray(self.contact_points_W).tolist(),
            "sim_duration_s": float(self.sim_duration_s),
            "wall_duration_s": float(self.wall_duration_s),
            "reason": self.reason,
            "blocked": bool(self.blocked),
        }
