"""The touch environment's spaces, and the pure functions that fill its observation.

Everything is in the world frame W, metres, with the object standing on the table at the
origin (as in an explore run): the prediction, the target and the tactile cloud share it.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from actor_drake.gym.config import TouchEnvConfig
from actor_drake.planning.action_codec import PINCH_PARAMETERS, TOUCH_PARAMETERS
from actor_drake.planning.occupancy import OccupancyGrid, probability

#: Where points can be (W, metres): the table top's neighbourhood around the origin; every
#: category's training range fits with room to spare.
WORKSPACE_LOW_M = np.array([-0.4, -0.4, -0.05], dtype=np.float32)
WORKSPACE_HIGH_M = np.array([0.4, 0.4, 0.6], dtype=np.float32)
#: The gripper's position bounds (W, metres): the UR5's reach with room to spare.
GRIPPER_REACH_M = 2.0


def inner_action_space() -> gym.spaces.Dict:
    """A touch or a pinch, normalised (planning.action_codec): ``kind`` 0 touch, 1 pinch."""
    return gym.spaces.Dict({
        "kind": gym.spaces.Discrete(2),
        "touch": gym.spaces.Box(-1.0, 1.0, (TOUCH_PARAMETERS,), dtype=np.float32),
        "pinch": gym.spaces.Box(-1.0, 1.0, (PINCH_PARAMETERS,), dtype=np.float32),
    })


def point_cloud_space(num_points: int) -> gym.spaces.Box:
    return gym.spaces.Box(np.broadcast_to(WORKSPACE_LOW_M, (num_points, 3)),
                          np.broadcast_to(WORKSPACE_HIGH_M, (num_points, 3)), dtype=np.float32)


def observation_space(config: TouchEnvConfig) -> gym.spaces.Dict:
    return gym.spaces.Dict({
        "tactile_points": point_cloud_space(config.max_tactile_points),
        "tactile_mask": gym.spaces.MultiBinary(config.max_tactile_points),
        "occupancy": gym.spaces.Box(0.0, 1.0, config.occupancy_cells, dtype=np.float32),
        # Position (W, m) and orientation (unit quaternion w, x, y, z) of the gripper base.
        "gripper_pose": gym.spaces.Box(np.array([-GRIPPER_REACH_M] * 3 + [-1.0] * 4, dtype=np.float32),
                                       np.array([GRIPPER_REACH_M] * 3 + [1.0] * 4, dtype=np.float32),
                                       dtype=np.float32),
        "num_actions": gym.spaces.Discrete(config.max_actions + 1),
    })


def padded_cloud(points_W: np.ndarray, num_rows: int) -> tuple[np.ndarray, np.ndarray, int]:
    """``(rows, mask, dropped)``: the first ``num_rows`` points as float32 rows (zeros
    after them), which rows hold a point, and how many points did not fit."""
    points = np.asarray(points_W, dtype=np.float64).reshape(-1, 3)
    kept = points[:num_rows]
    rows = np.zeros((num_rows, 3), dtype=np.float32)
    rows[:len(kept)] = np.clip(kept, WORKSPACE_LOW_M, WORKSPACE_HIGH_M)
    mask = np.zeros(num_rows, dtype=np.int8)
    mask[:len(kept)] = 1
    return rows, mask, len(points) - len(kept)


def occupancy_window(grid: OccupancyGrid, cells: tuple[int, int, int]) -> np.ndarray:
    """The grid's occupancy probabilities in a window of ``cells``, float32: centred on the
    grid horizontally, from the table up; cells outside the grid are the grid's "known free"
    (its lower clamp: outside the box nothing is), a grid larger than the window cropped."""
    probabilities = grid.probabilities()
    free = float(probability(grid.config.log_odds_limits[0]))
    window = np.full(cells, free, dtype=np.float32)
    source, target = [], []
    for axis in range(3):
        n_grid, n_window = grid.shape[axis], cells[axis]
        start = 0 if axis == 2 else (n_window - n_grid) // 2  # z from the table up, x and y centred
        lo_w, lo_g = max(start, 0), max(-start, 0)
        count = min(n_grid - lo_g, n_window - lo_w)
        source.append(slice(lo_g, lo_g + count))
        target.append(slice(lo_w, lo_w + count))
    window[tuple(target)] = probabilities[tuple(source)]
    return window


def gripper_pose_vector(X_WG) -> np.ndarray:
    """``(7,)`` float32: position and unit quaternion (w, x, y, z) of a RigidTransform."""
    q = X_WG.rotation().ToQuaternion()
    position = np.clip(X_WG.translation(), -GRIPPER_REACH_M, GRIPPER_REACH_M)
    return np.array([*position, q.w(), q.x(), q.y(), q.z()], dtype=np.float32)
