"""Touches and pinches as bounded, normalised numbers (each in [-1, 1]), relative to the
object's bounding box: what a learning agent outputs, and what it is shown of a candidate.

- A touch is 3 numbers on the planner's candidate surface (:func:`.nbt.sample_touches`):
  where on the ring around the box it starts (the angle about the box's centre, -pi..pi),
  at which pad height (the action space's touch height range), and its heading off the
  box's centre (within the action space's ``touch_jitter_rad``, as NBT's candidates).
- A pinch is 4 numbers: its centre over the box's footprint (x and y across the box), its
  yaw (0..pi; the gripper is symmetric) and its depth (the action space's pinch depth range).

Decoding applies the planner's own rules, as the candidate sampler does: a touch's travel is
the executor's (cut where the gripper body would come too near the box), a pinch's centre is
moved to enclose the box and its depth cut where the body would reach it. So decoding an
encoded candidate gives the candidate back (to float32 rounding), and a touch the executor
would refuse is sent as it is (and comes back rejected).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from actor_drake.actions.types import PinchAction, TouchAction
from actor_drake.planning.action_space import (ActionSpaceConfig, enclosing_pinch_xy_m, executable_pinch_depth_m,
                                               executable_touch_travel_m, pinch_depth_range_m, touch_height_range_m,
                                               touch_ring_radius_m)
from actor_drake.planning.occupancy import BoundingBox2D

#: Numbers of each kind of action.
TOUCH_PARAMETERS = 3
PINCH_PARAMETERS = 4
#: The kinds, as an agent chooses them (index 0: touch, 1: pinch).
KINDS = ("touch", "pinch")


def _to_unit(value, low, high) -> np.ndarray:
    return np.clip(2.0 * (np.asarray(value, dtype=np.float64) - low) / max(high - low, 1e-12) - 1.0, -1.0, 1.0)


def _from_unit(unit, low, high) -> np.ndarray:
    return low + (np.clip(np.asarray(unit, dtype=np.float64), -1.0, 1.0) + 1.0) / 2.0 * (high - low)


def _wrapped(angle_rad) -> np.ndarray:
    return (np.asarray(angle_rad) + np.pi) % (2.0 * np.pi) - np.pi


@dataclass(frozen=True)
class ActionCodec:
    """Normalised action numbers around one box (see the module docstring): the box, the
    planner's grid height (pinches start there) and action space (``box_height_m`` set, as
    the explore job sets it)."""

    bbox: BoundingBox2D
    grid_height_m: float
    space: ActionSpaceConfig

    @classmethod
    def for_planner(cls, config, bbox) -> "ActionCodec":
        """The codec of a planner's settings (a PlannerConfig fitted to the box: its grid
        height and its action space's box height) around ``bbox``."""
        return cls(BoundingBox2D.coerce(bbox), float(config.grid_height_m), config.action_space)

    @property
    def ring_radius_m(self) -> float:
        return touch_ring_radius_m(self.bbox, self.space)

    @property
    def touch_heights_m(self) -> tuple[float, float]:
        return touch_height_range_m(self.grid_height_m, self.space)

    @property
    def pinch_depths_m(self) -> tuple[float, float]:
        return pinch_depth_range_m(self.grid_height_m, self.space)

    @property
    def _box_height_m(self) -> float:
        return self.space.box_height_m or self.grid_height_m

    # --- touches ----------------------------------------------------------------------------

    def encode_touches(self, starts_W: np.ndarray, directions_W: np.ndarray) -> np.ndarray:
        """``(N, 3)`` numbers of touches starting at ``starts_W`` along ``directions_W``."""
        starts, directions = np.atleast_2d(starts_W), np.atleast_2d(directions_W)
        offset = starts[:, :2] - self.bbox.center_xy_m
        theta = np.arctan2(offset[:, 1], offset[:, 0])
        heading = np.arctan2(directions[:, 1], directions[:, 0])
        jitter = max(self.space.touch_jitter_rad, 1e-12)
        return np.column_stack([theta / np.pi, _to_unit(starts[:, 2], *self.touch_heights_m),
                                np.clip(_wrapped(heading - theta - np.pi) / jitter, -1.0, 1.0)])

    def decode_touch(self, numbers) -> TouchAction:
        u = np.clip(np.asarray(numbers, dtype=np.float64).reshape(TOUCH_PARAMETERS), -1.0, 1.0)
        theta = np.pi * u[0]
        radius = self.ring_radius_m
        center = self.bbox.center_xy_m
        start = np.array([center[0] + radius * np.cos(theta), center[1] + radius * np.sin(theta),
                          float(_from_unit(u[1], *self.touch_heights_m))])
        heading = theta + np.pi + u[2] * self.space.touch_jitter_rad
        direction = np.array([np.cos(heading), np.sin(heading), 0.0])
        travel = 2.0 * radius
        if self.space.cut_to_executable:
            cut = executable_touch_travel_m(start[None], direction[None], np.array([travel]), self.bbox,
                                            self._box_height_m)[0]
            travel = travel if np.isnan(cut) else float(cut)  # NaN: the executor will refuse it
        return TouchAction(start, direction, max_travel_m=float(travel))

    # --- pinches ----------------------------------------------------------------------------

    def encode_pinches(self, starts_W: np.ndarray, yaws_rad: np.ndarray, depths_m: np.ndarray) -> np.ndarray:
        """``(N, 4)`` numbers of pinches (centre, yaw and depth)."""
        starts = np.atleast_2d(starts_W)
        low, high = self.bbox.min_xy_m, self.bbox.max_xy_m
        yaw = np.mod(np.asarray(yaws_rad, dtype=np.float64).reshape(-1), np.pi)
        return np.column_stack([_to_unit(starts[:, 0], low[0], high[0]), _to_unit(starts[:, 1], low[1], high[1]),
                                _to_unit(yaw, 0.0, np.pi), _to_unit(np.reshape(depths_m, -1), *self.pinch_depths_m)])

    def decode_pinch(self, numbers) -> PinchAction:
        u = np.clip(np.asarray(numbers, dtype=np.float64).reshape(PINCH_PARAMETERS), -1.0, 1.0)
        low, high = self.bbox.min_xy_m, self.bbox.max_xy_m
        xy = np.array([[_from_unit(u[0], low[0], high[0]), _from_unit(u[1], low[1], high[1])]])
        yaw = float(_from_unit(u[2], 0.0, np.pi))
        depth = float(_from_unit(u[3], *self.pinch_depths_m))
        if self.space.enclose_pinches:
            xy = enclosing_pinch_xy_m(xy, np.array([yaw]), self.bbox, self.space)
        start = np.array([xy[0, 0], xy[0, 1], self.grid_height_m])
        if self.space.cut_to_executable:
            depth = float(executable_pinch_depth_m(start[None], np.array([yaw]), np.array([depth]), self.bbox,
                                                   self._box_height_m)[0])
        return PinchAction(start, yaw_rad=yaw, depth_m=depth)

    # --- either -----------------------------------------------------------------------------

    def decode(self, kind: int, touch_numbers, pinch_numbers) -> TouchAction | PinchAction:
        """The action of an agent's choice: ``kind`` 0 a touch from ``touch_numbers``, 1 a
        pinch from ``pinch_numbers`` (the other kind's numbers are ignored)."""
        return self.decode_pinch(pinch_numbers) if int(kind) == 1 else self.decode_touch(touch_numbers)

    def encode(self, action: TouchAction | PinchAction) -> dict:
        """An action as the environment's inner action (``kind``, ``touch``, ``pinch``; the
        other kind's numbers zero)."""
        touch, pinch = np.zeros(TOUCH_PARAMETERS), np.zeros(PINCH_PARAMETERS)
        if isinstance(action, PinchAction):
            pinch = self.encode_pinches(action.start_W[None], [action.yaw_rad], [action.depth_m])[0]
            kind = 1
        else:
            touch = self.encode_touches(action.start_W[None], action.direction_W[None])[0]
            kind = 0
        return {"kind": kind, "touch": touch.astype(np.float32), "pinch": pinch.astype(np.float32)}

    def encode_candidates(self, candidates) -> np.ndarray:
        """``(N, 1 + 3 + 4)`` rows of a CandidateSet: the kind (0 touch, 1 pinch), the touch's
        numbers, the pinch's (zeros for the other kind)."""
        rows = np.zeros((len(candidates), 1 + TOUCH_PARAMETERS + PINCH_PARAMETERS))
        t = candidates.num_touches
        if t:
            rows[:t, 1:1 + TOUCH_PARAMETERS] = self.encode_touches(candidates.touch_start_W,
                                                                   candidates.touch_direction_W)
        if len(candidates) > t:
            rows[t:, 0] = 1.0
            rows[t:, 1 + TOUCH_PARAMETERS:] = self.encode_pinches(candidates.pinch_start_W, candidates.pinch_yaw_rad,
                                                                  candidates.pinch_depth_m)
        return rows


__all__ = ["ActionCodec", "KINDS", "PINCH_PARAMETERS", "TOUCH_PARAMETERS"]
