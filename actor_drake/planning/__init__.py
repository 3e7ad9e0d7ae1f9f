"""Next-best-touch planning: occupancy grid, voxel traversal, virtual sensor, NBT and baselines.

The Drake system lives in :mod:`actor_drake.planning.system` (imported on demand, so the pure
modules load without pydrake).
"""

from actor_drake.planning.action_space import ActionSpaceConfig
from actor_drake.planning.baselines import Patch, bounding_box_patches, patch_action
from actor_drake.planning.nbt import (
    MEASUREMENT_MODELS,
    CandidateSet,
    NbtDecision,
    choose_next_best_touch,
    expected_information_gain,
    expected_information_gain_brute_force,
    sample_candidates,
    sample_pinches,
    sample_touches,
)
from actor_drake.planning.occupancy import BoundingBox2D, OccupancyGrid, OccupancyGridConfig, binary_entropy_bits, make_grid
from actor_drake.names import STRATEGIES
from actor_drake.planning.planner import (
    GridTrackingStrategy,
    NbtStrategy,
    Planner,
    PlannerConfig,
    RandomStrategy,
    Strategy,
    UniformStrategy,
    make_planner,
)
from actor_drake.planning.raycast import GridGeometry, Traversal, traverse, traverse_reference
from actor_drake.planning.sensor_model import (
    TaxelRays,
    action_rays,
    expected_measurement,
    pinch_rays,
    reach_probability,
    touch_rays,
)
from actor_drake.planning.voxel_world import VoxelWorld

__all__ = [
    "ActionSpaceConfig", "BoundingBox2D", "CandidateSet", "GridGeometry", "GridTrackingStrategy", "MEASUREMENT_MODELS", "NbtDecision",
    "NbtStrategy", "OccupancyGrid", "OccupancyGridConfig", "Patch", "Planner", "PlannerConfig",
    "RandomStrategy", "STRATEGIES", "Strategy", "TaxelRays", "Traversal", "UniformStrategy", "VoxelWorld", "action_rays",
    "binary_entropy_bits", "bounding_box_patches", "choose_next_best_touch", "expected_information_gain",
    "expected_information_gain_brute_force", "expected_measurement", "make_grid", "make_planner",
    "patch_action", "pinch_rays", "reach_probability", "sample_candidates", "sample_pinches",
    "sample_touches", "touch_rays", "traverse", "traverse_reference",
]
