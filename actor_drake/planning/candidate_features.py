"""What a policy that chooses among the planner's candidates is shown of each: its action's
normalised numbers (:mod:`.action_codec`) and NBT's expected information gain for it on the
current grid, with a mask of the candidates NBT would leave out (those that repeat a blocked
action, :func:`.nbt.near_blocked`).

One pure function serves the touch environment's candidate wrapper (actor_drake.gym) and
the learned strategy (:mod:`.learned`), so a policy sees the same numbers in training and
in an explore run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from actor_drake.planning.action_codec import PINCH_PARAMETERS, TOUCH_PARAMETERS, ActionCodec
from actor_drake.planning.nbt import CandidateSet, expected_information_gain, near_blocked
from actor_drake.planning.occupancy import OccupancyGrid

#: Per candidate: kind, touch numbers, pinch numbers, gain relative to the set's best,
#: log(1 + gain in bits) / 10.
FEATURES_PER_CANDIDATE = 1 + TOUCH_PARAMETERS + PINCH_PARAMETERS + 2
#: The run's progress a policy is shown: actions taken / budget, tactile points / this.
POINTS_SCALE = 100.0


@dataclass(frozen=True, eq=False)
class CandidateView:
    """A candidate set as a policy sees it: ``features`` ``(N, FEATURES_PER_CANDIDATE)``
    float32, ``mask`` ``(N,)`` bool (True: allowed) and NBT's ``gains_bits``."""

    candidates: CandidateSet
    features: np.ndarray
    mask: np.ndarray
    gains_bits: np.ndarray

    def nbt_choice(self) -> int:
        """NBT's pick among the allowed candidates: the largest gain (first on ties)."""
        return int(np.argmax(np.where(self.mask, self.gains_bits, -np.inf)))


def view_candidates(candidates: CandidateSet, grid: OccupancyGrid, codec: ActionCodec, *, planner_config,
                    blocked=()) -> CandidateView:
    """The features and mask of ``candidates`` on ``grid`` (the planner's measurement model,
    threshold, blocked radius and edges from ``planner_config``, a PlannerConfig)."""
    gains = expected_information_gain(grid, candidates, planner_config.measurement_model,
                                      planner_config.occupied_threshold,
                                      blocking_edges=planner_config.blocking_edges)
    excluded = near_blocked(candidates, list(blocked), planner_config.avoid_blocked_radius_m)
    if excluded.all():  # as NBT: rather any candidate than none
        excluded[:] = False
    best = max(float(np.max(gains, initial=0.0)), 1e-9)
    features = np.column_stack([codec.encode_candidates(candidates), gains / best,
                                np.log1p(np.maximum(gains, 0.0)) / 10.0]).astype(np.float32)
    return CandidateView(candidates, features, ~excluded, gains)


def progress(num_actions: int, max_actions: int, num_points: int) -> np.ndarray:
    """``(2,)`` float32: the share of the budget spent and the tactile points found (scaled,
    capped at 1)."""
    return np.array([num_actions / max(max_actions, 1), min(num_points / POINTS_SCALE, 1.0)], dtype=np.float32)


__all__ = ["CandidateView", "FEATURES_PER_CANDIDATE", "POINTS_SCALE", "progress", "view_candidates"]
