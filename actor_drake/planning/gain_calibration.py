"""What the planner learns from what happened: each action's predicted and realised gain.

The sensor model predicts an action's information gain (bits) from the occupancy grid; what
the action then changes in the grid is its realised gain. Where they differ, the model is
wrong about that part of the object: a pinch whose fingers' sides land on a bottle's
shoulder is predicted to sweep the free space around the neck, and stops before it (a
*blocked* action, realising a few bits of the tens predicted). The grid alone does not learn
this: the blocked motion's rays end short, so the cells that drew the planner there stay
unknown, and the same action is predicted to gain as much again.

Nor does the entropy: a repeated pinch observes the same free cells again, and each repeat
lowers their entropy a little more (the log-odds move towards their clamp), so it realises
as many bits as it was predicted to, or more, while it finds no new surface. What the
reconstruction needs is surface, so the share that corrects the planner is by default that
of *new surface cells* (cells not yet believed occupied that the action hit: predicted as
the expected hits there, realised as the cells that became occupied), with the bits as the
other choice (``share_of``).

So the planner keeps, per executed action, its predicted and realised gain (a
:class:`GainRecord`), and corrects each candidate's predicted gain by the realised share of
the past actions *like it* (:func:`region_factors`): the same kind, a touch from a nearby
direction at a nearby height, a pinch whose fingertips end near the past one's at a nearby
yaw. A blocked action counts as realising at most ``blocked_ratio`` of its prediction,
whatever its few points gave. Per kind, the realised share over the episode
(:func:`kind_factors`) corrects touches against pinches, and, with ``per_robot_second``,
the gain is divided by the robot time that kind of action took so far, so that a touch is
chosen when it is worth more per second than a pinch.

All functions are pure; :class:`GainCalibrationConfig` is the planner's section.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from actor_drake.errors import ConfigError
from actor_drake.values import SharedOnCopy

KINDS = ("touch", "pinch")
#: What the realised share is measured in (GainCalibrationConfig.share_of).
SHARES = ("surface", "bits")


@dataclass(frozen=True)
class GainCalibrationConfig(SharedOnCopy):
    """How realised gains correct the predicted ones (all off: the paper's planner).

    The defaults (by region and by kind) were chosen on the held-out families
    (``python -m benchmarks.ablate_nbt --held-out 3``, quasi-static), where every
    combination, with ``per_robot_second`` and the planner's ``free_at_clamp``,
    ``body_blocking`` and ``top_pinch_share`` too, ended within noise of the others; this one
    had the lowest final Chamfer of them and fewer blocked actions than the paper's planner.
    """

    #: Correct each candidate by the realised share of the past actions like it.
    by_region: bool = True
    #: Correct touches against pinches by each kind's realised share over the episode.
    by_kind: bool = True
    #: Divide each candidate's gain by the mean robot time its kind took so far
    #: (``prior_*_s`` before the first one): gain per robot second.
    per_robot_second: bool = False
    #: The realised share of "surface" (new surface cells, realised over expected) or of
    #: "bits" (the grid's entropy drop over the predicted gain).
    share_of: str = "surface"
    #: A past touch is "like" a candidate when their starts' directions about the box's
    #: centre are within this angle and their heights within ``height_m``.
    touch_angle_rad: float = 0.35
    height_m: float = 0.02
    #: A past pinch is "like" a candidate when their fingertips' lowest points are within
    #: ``pinch_radius_m`` and their closing axes within ``pinch_yaw_rad`` (modulo pi).
    pinch_radius_m: float = 0.02
    pinch_yaw_rad: float = 0.5
    #: A blocked action counts as realising at most this share of its prediction.
    blocked_ratio: float = 0.1
    #: The smallest factor a region gets (so a candidate there can still win when all are poor).
    min_factor: float = 0.02
    #: Pseudo-count of the kind factor: this much gain (in ``share_of``'s unit), predicted
    #: and realised, per kind.
    kind_prior: float = 5.0
    #: Robot time of a touch and of a pinch before any was measured (seconds).
    prior_touch_s: float = 3.0
    prior_pinch_s: float = 4.0

    def __post_init__(self):
        for name in ("by_region", "by_kind", "per_robot_second"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ConfigError(f"gain calibration {name} must be true or false, got {getattr(self, name)!r}")
        for name in ("touch_angle_rad", "height_m", "pinch_radius_m", "pinch_yaw_rad", "kind_prior"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ConfigError(f"gain calibration {name} must be a non-negative number, got {value!r}")
        for name in ("blocked_ratio", "min_factor"):
            value = getattr(self, name)
            if not (np.isfinite(value) and 0.0 <= value <= 1.0):
                raise ConfigError(f"gain calibration {name} must lie in [0, 1], got {value!r}")
        for name in ("prior_touch_s", "prior_pinch_s"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ConfigError(f"gain calibration {name} must be a positive number of seconds, got {value!r}")
        if self.share_of not in SHARES:
            raise ConfigError(f"gain calibration share_of must be one of {', '.join(SHARES)}, got {self.share_of!r}")

    @property
    def active(self) -> bool:
        return bool(self.by_region or self.by_kind or self.per_robot_second)


@dataclass(frozen=True)
class GainRecord:
    """One executed (or rejected) action, as the planner saw it, on the grid it was chosen on.

    ``predicted_bits`` / ``predicted_cells``: the sensor model's expected gain and new
    surface cells; ``realised_bits`` / ``realised_cells``: the grid's entropy drop and the
    cells that became occupied when its result was integrated; ``factor``: the correction
    the planner applied when it chose it (1: none)."""

    kind: str
    #: A touch: its start (W) and direction; a pinch: its fingertips' lowest point (W) and yaw.
    point_W: tuple[float, float, float]
    angle_rad: float
    predicted_bits: float
    realised_bits: float
    predicted_cells: float
    realised_cells: float
    blocked: bool
    rejected: bool
    robot_s: float
    factor: float = 1.0

    def predicted(self, share_of: str) -> float:
        return self.predicted_cells if share_of == "surface" else self.predicted_bits

    def realised(self, share_of: str) -> float:
        return self.realised_cells if share_of == "surface" else self.realised_bits

    def ratio(self, blocked_ratio: float, share_of: str = "surface") -> float | None:
        """Realised over predicted gain in [0, 1] (None: nothing was predicted)."""
        predicted = self.predicted(share_of)
        if not predicted > 1e-9:
            return None
        ratio = min(1.0, max(0.0, self.realised(share_of) / predicted))
        return min(ratio, blocked_ratio) if self.blocked else ratio

    def to_dict(self) -> dict:
        return {"predicted_gain_bits": self.predicted_bits, "realised_gain_bits": self.realised_bits,
                "predicted_new_surface_cells": self.predicted_cells, "realised_new_surface_cells": self.realised_cells,
                "gain_factor": self.factor}


def action_signature(action) -> tuple[str, np.ndarray, float]:
    """``(kind, point_W, angle_rad)``: a touch's start and heading, a pinch's lowest
    fingertip point (its start less its depth) and yaw."""
    if action.kind == "touch":
        direction = np.asarray(action.direction_W, dtype=np.float64)
        return "touch", np.asarray(action.start_W, dtype=np.float64), float(np.arctan2(direction[1], direction[0]))
    bottom = np.asarray(action.start_W, dtype=np.float64) - [0.0, 0.0, float(action.depth_m)]
    return "pinch", bottom, float(action.yaw_rad)


def _angle_apart(a: np.ndarray, b: np.ndarray, period: float) -> np.ndarray:
    d = np.mod(a - b, period)
    return np.minimum(d, period - d)


def region_factors(candidates, history: Sequence[GainRecord], center_xy_m, config: GainCalibrationConfig) -> np.ndarray:
    """Each candidate's factor (``(len(candidates),)`` in ``[min_factor, 1]``): the smallest
    realised share of the past actions like it (see the module docstring), 1 where there
    are none. ``candidates``: a :class:`~actor_drake.planning.nbt.CandidateSet`."""
    factors = np.ones(len(candidates))
    past = [(r, r.ratio(config.blocked_ratio, config.share_of)) for r in history if not r.rejected]
    past = [(r, ratio) for r, ratio in past if ratio is not None and ratio < 1.0]
    if not past:
        return factors
    center = np.asarray(center_xy_m, dtype=np.float64)
    touches = [(r, ratio) for r, ratio in past if r.kind == "touch"]
    if touches and candidates.num_touches:
        starts = candidates.touch_start_W
        azimuth = np.arctan2(starts[:, 1] - center[1], starts[:, 0] - center[0])
        past_points = np.array([r.point_W for r, _ in touches])
        past_azimuth = np.arctan2(past_points[:, 1] - center[1], past_points[:, 0] - center[0])
        like = ((_angle_apart(azimuth[:, None], past_azimuth[None], 2 * np.pi) <= config.touch_angle_rad)
                & (np.abs(starts[:, 2, None] - past_points[None, :, 2]) <= config.height_m))
        ratios = np.array([ratio for _, ratio in touches])
        factors[:candidates.num_touches] = np.where(like, ratios[None], 1.0).min(axis=1)
    pinches = [(r, ratio) for r, ratio in past if r.kind == "pinch"]
    if pinches and len(candidates.pinch_start_W):
        bottoms = candidates.pinch_start_W.copy()
        bottoms[:, 2] -= candidates.pinch_depth_m
        past_points = np.array([r.point_W for r, _ in pinches])
        past_yaw = np.array([r.angle_rad for r, _ in pinches])
        like = ((np.linalg.norm(bottoms[:, None] - past_points[None], axis=2) <= config.pinch_radius_m)
                & (_angle_apart(candidates.pinch_yaw_rad[:, None], past_yaw[None], np.pi) <= config.pinch_yaw_rad))
        ratios = np.array([ratio for _, ratio in pinches])
        factors[candidates.num_touches:] = np.where(like, ratios[None], 1.0).min(axis=1)
    return np.maximum(factors, config.min_factor)


def kind_factors(history: Sequence[GainRecord], config: GainCalibrationConfig) -> dict[str, float]:
    """Each kind's realised share of its predicted gain over the episode, shrunk towards 1
    by ``kind_prior`` (blocked actions at most ``blocked_ratio``)."""
    factors = {}
    for kind in KINDS:
        predicted = realised = config.kind_prior
        for r in history:
            ratio = r.ratio(config.blocked_ratio, config.share_of)
            if r.kind == kind and not r.rejected and ratio is not None:
                predicted += r.predicted(config.share_of)
                realised += ratio * r.predicted(config.share_of)
        factors[kind] = realised / predicted if predicted > 0 else 1.0
    return factors


def robot_seconds(history: Sequence[GainRecord], config: GainCalibrationConfig) -> dict[str, float]:
    """Mean robot time per kind of the executed actions so far (the prior before any)."""
    prior = {"touch": config.prior_touch_s, "pinch": config.prior_pinch_s}
    out = {}
    for kind in KINDS:
        times = [r.robot_s for r in history if r.kind == kind and not r.rejected and r.robot_s > 0]
        out[kind] = float(np.mean(times)) if times else prior[kind]
    return out


def candidate_factors(candidates, history: Sequence[GainRecord], center_xy_m,
                      config: GainCalibrationConfig) -> np.ndarray:
    """The product of the corrections ``config`` turns on, per candidate."""
    factors = np.ones(len(candidates))
    if config.by_region:
        factors *= region_factors(candidates, history, center_xy_m, config)
    is_touch = np.arange(len(candidates)) < candidates.num_touches
    if config.by_kind:
        kinds = kind_factors(history, config)
        factors *= np.where(is_touch, kinds["touch"], kinds["pinch"])
    if config.per_robot_second:
        seconds = robot_seconds(history, config)
        factors /= np.where(is_touch, seconds["touch"], seconds["pinch"])
    return factors


def calibration_rows(records: Sequence[GainRecord]) -> list[dict]:
    """Predicted against realised gain per kind and blocked state (for tables and plots)."""
    rows = []
    for kind in KINDS:
        for blocked in (False, True):
            mine = [r for r in records if r.kind == kind and r.blocked == blocked and not r.rejected]
            if mine:
                row = {"kind": kind, "blocked": blocked, "actions": len(mine)}
                for unit in SHARES:
                    predicted = np.array([r.predicted(unit) for r in mine])
                    realised = np.array([r.realised(unit) for r in mine])
                    row.update({f"predicted_{unit}": float(predicted.mean()), f"realised_{unit}": float(realised.mean())})
                rows.append(row)
    return rows


__all__ = ["GainCalibrationConfig", "GainRecord", "action_signature", "calibration_rows", "candidate_factors",
           "kind_factors", "region_factors", "robot_seconds"]
