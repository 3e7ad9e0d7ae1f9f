"""A worked example of a user's own exploration strategy: pinch the top first, then touch
the sides from the top down.

Run it with

    actor-drake explore --object bottle_1 --strategy examples/strategies/top_first.py:TopFirst \
        --contact quasi-static --actions 6 --out runs/top_first
    actor-drake evaluate --quick --strategies nbt,random,examples/strategies/top_first.py:TopFirst \
        --contact quasi-static --out runs/eval_top_first

A strategy is any class built as ``Class(config, bbox)`` with ``next_action(rng)`` and
``update(result)`` (the protocol: actor_drake.planning.planner.Strategy). This one does not
look at the results; the planner keeps the occupancy grid beside it. Subclass
``actor_drake.planning.planner.GridTrackingStrategy`` to choose by the grid instead.
"""

from __future__ import annotations

import numpy as np

from actor_drake.actions.types import ActionResult, PinchAction, TouchAction
from actor_drake.planning.baselines import bounding_box_patches, patch_action
from actor_drake.planning.occupancy import BoundingBox2D
from actor_drake.planning.planner import PlannerConfig


class TopFirst:
    """The box's 3 cm patches (the uniform baseline's cells), top ones first (pinches),
    then the sides' rows from the highest down (touches), each side's cells in a random
    order drawn from the planner's generator; then again from the top."""

    def __init__(self, config: PlannerConfig, bbox: BoundingBox2D):
        self.config = config
        self.bbox = bbox
        patches = bounding_box_patches(bbox, config.grid_height_m, config.patch_size_m, config.action_space)
        # Highest first: the top (at the grid height), then each row of the sides.
        self.rows = sorted({patch.center_W[2] for patch in patches}, reverse=True)
        self.patches_by_row = {z: [p for p in patches if p.center_W[2] == z] for z in self.rows}
        self.queue: list = []
        self.num_results = 0

    def next_action(self, rng: np.random.Generator) -> TouchAction | PinchAction:
        if not self.queue:  # a new round: every row, highest first, each in a random order
            for z in self.rows:
                row = self.patches_by_row[z]
                self.queue.extend(row[int(i)] for i in rng.permutation(len(row)))
        patch = self.queue.pop(0)
        return patch_action(patch, self.bbox, self.config.grid_height_m, self.config.action_space)

    def update(self, result: ActionResult) -> None:
        self.num_results += 1  # this strategy does not adapt; the grid is kept for it
