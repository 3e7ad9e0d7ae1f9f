"""``actor_drake/TouchReconstruction-v0``: explore an object by touch and predict its shape,
as an ap_gym active-perception (regression) environment.

Each step takes ``{"action": ..., "prediction": ...}`` (ap_gym's convention):

- ``action`` (``inner_action_space``): a touch or a pinch around the object's bounding box,
  normalised (planning.action_codec): ``kind`` (0 touch, 1 pinch), ``touch`` (3 numbers:
  where on the planner's candidate ring, at which height, heading off the box's centre),
  ``pinch`` (4 numbers: centre over the footprint, yaw, depth). The action runs on the UR5
  in its own Drake diagram (the action stack of actor_drake.actions.episode), quasi-static
  by default;
- ``prediction`` (``prediction_space``): the object's surface as 2048 points in W, metres
  (:func:`actor_drake.gym.prediction.actor_prediction` fills it with ACTOR's network).

The reward is the base reward, minus ``cost_per_action``, minus ``loss_fn`` of the
prediction against the true surface (:class:`~actor_drake.gym.loss.ChamferLossFn`: the
package's Chamfer, differentiable in torch). The observation: the tactile cloud so far (a
fixed-size array with a mask), the planner's occupancy grid (a fixed window of it), the
gripper's pose and the number of actions taken. ``info`` carries the ground truth
(``info["prediction"]["target"]``), the loss's metrics, and the action's outcome.

An episode is ``max_actions`` steps (every step is an action; a rejected one too, at no
robot time); it then ends (``terminated``: the budget is the task's). Each reset builds a
fresh diagram for the episode's object, so an episode depends on its seed only.
"""

from __future__ import annotations

from dataclasses import asdict, replace
from typing import Any

import gymnasium as gym
import numpy as np
from ap_gym import ActivePerceptionActionSpace, ActivePerceptionEnv

from actor_drake.actions.types import Outcome
from actor_drake.gym.config import TouchEnvConfig
from actor_drake.gym.loss import ChamferLossFn
from actor_drake.gym.objects import episode_scenario
from actor_drake.gym.spaces import (gripper_pose_vector, inner_action_space, observation_space, occupancy_window,
                                    padded_cloud, point_cloud_space)
from actor_drake.planning.action_codec import ActionCodec
from actor_drake.planning.occupancy import BoundingBox2D
from actor_drake.planning.planner import GridTrackingStrategy, PlannerConfig


class TouchReconstructionEnv(ActivePerceptionEnv):
    """See the module docstring. Keyword arguments are :class:`TouchEnvConfig`'s fields
    (``object``, ``category``, ``contact``, ``max_actions``, ...), or ``config`` one whole;
    ``planner`` (a PlannerConfig) sets the grid and the action space's limits."""

    metadata = {"render_modes": []}

    def __init__(self, config: TouchEnvConfig | None = None, *, planner: PlannerConfig | None = None,
                 render_mode: str | None = None, **settings):
        if render_mode is not None:
            raise gym.error.Error(f"TouchReconstruction has no render modes, got {render_mode!r}")
        self.config = replace(config or TouchEnvConfig(), **settings)
        self.planner_base = planner or PlannerConfig()
        self.render_mode = None
        self.action_space = ActivePerceptionActionSpace(inner_action_space(),
                                                        point_cloud_space(self.config.target_points))
        self.prediction_target_space = point_cloud_space(self.config.target_points)
        self.observation_space = observation_space(self.config)
        self.loss_fn = ChamferLossFn()
        self.episode = None
        self._step_info: dict[str, Any] = {}
        self._dropped = 0  # tactile points that did not fit the observation's rows

    # --- the episode ------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        from actor_drake.actions.episode import Episode, EpisodeConfig
        from actor_drake.planning.planner import fitted_to_box
        from actor_drake.pointcloud import sample_surface

        super().reset(seed=seed)
        scenario, self.category, self.object_label = episode_scenario(self.config, self.np_random)
        self.close()
        self.episode = Episode(scenario, EpisodeConfig(contact=self.config.contact))
        bounds = self.episode.obstacle
        self.bbox = BoundingBox2D(bounds.lower[:2], bounds.upper[:2])
        self.planner_config = fitted_to_box(self.planner_base, box_height_m=float(bounds.upper[2]))
        self.codec = ActionCodec.for_planner(self.planner_config, self.bbox)
        self.tracker = GridTrackingStrategy(self.planner_config, self.bbox)
        world = self.episode.world
        X_WO = world.X_WO(self.episode.plant_context)
        surface_O = sample_surface(world.scene_object.mesh, self.config.target_points,
                                   seed=int(self.np_random.integers(2**31 - 1)))
        self.truth_points_W = (surface_O @ X_WO.rotation().matrix().T + X_WO.translation()).astype(np.float32)
        self.tactile_points_W = np.zeros((0, 3))
        self.tactile_normals_W = np.zeros((0, 3))
        self.num_actions = 0
        self.last_result = None
        return self._observation(), {**self._episode_info(), "prediction": {"target": self.truth_points_W.copy()}}

    def _step(self, action, prediction):
        if self.episode is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        touch_or_pinch = self.codec.decode(int(action["kind"]), action["touch"], action["pinch"])
        result = self.episode.run(touch_or_pinch)
        self.tracker.update(result)
        self.last_result = result
        self.num_actions += 1
        if result.outcome == Outcome.CONTACT and len(result.contact_points_W):
            self.tactile_points_W = np.concatenate([self.tactile_points_W, result.contact_points_W])
            self.tactile_normals_W = np.concatenate([self.tactile_normals_W, result.contact_normals_W])
        observation = self._observation()
        self._step_info = {**self._episode_info(), "action": result.action.to_dict(),
                           "outcome": result.outcome.value, "reason": result.reason,
                           "new_points": int(len(result.contact_points_W)) if result.outcome == Outcome.CONTACT else 0,
                           # Robot time; no wall time, so that a seed repeats its info too.
                           "sim_duration_s": float(result.sim_duration_s)}
        done = self.num_actions >= self.config.max_actions
        # A copy each time: the caller keeps what it is given (and may change it).
        return observation, -self.config.cost_per_action, done, False, self._step_info, self.truth_points_W.copy()

    def step(self, action):
        # ap_gym's step keeps only its own info (the target, the loss, the base reward):
        # the action's outcome and the episode's state are put back beside it.
        observation, reward, terminated, truncated, info = super().step(action)
        return observation, float(reward), terminated, truncated, {**self._step_info, **info}

    def close(self):
        self.episode = None  # the diagram and its simulator go with it

    # --- what the agent sees ----------------------------------------------------------------

    def _observation(self) -> dict:
        rows, mask, self._dropped = padded_cloud(self.tactile_points_W, self.config.max_tactile_points)
        return {"tactile_points": rows, "tactile_mask": mask,
                "occupancy": occupancy_window(self.tracker.grid, self.config.occupancy_cells),
                "gripper_pose": gripper_pose_vector(self.gripper_pose()),
                "num_actions": int(self.num_actions)}

    def gripper_pose(self):
        """X_WG of the gripper base now (a RigidTransform)."""
        episode = self.episode
        poses = episode.diagram.GetOutputPort("body_poses").Eval(episode.simulator.get_context())
        return poses[int(episode.world.gripper_body_index)]

    def _episode_info(self) -> dict:
        return {"object": self.object_label, "category": self.category, "contact": self.config.contact,
                "num_actions": self.num_actions, "num_tactile_points": int(len(self.tactile_points_W)),
                "tactile_points_dropped": int(self._dropped),
                "entropy_bits": self.tracker.grid.entropy_bits()}

    @property
    def grid(self):
        """The planner's occupancy grid (the episode's, updated by every result)."""
        return self.tracker.grid

    def settings(self) -> dict:
        return asdict(self.config)
