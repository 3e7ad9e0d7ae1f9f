"""ACTOR's network as the touch environment's predictor.

:func:`actor_prediction` fills a step's ``prediction`` with :func:`reconstruct`'s output on
the tactile cloud so far (the table at z = 0 as its floor, the episode's category). Before the
network can run (fewer than its minimum input points, or a degenerate cloud) the prediction
is a blind guess: points on the surface of the object's bounding box, which the planner knows
a priori. :class:`ActorPredictionWrapper` makes the environment a plain Gymnasium one whose
actions are the agent's alone, the prediction always ACTOR's: how the learned baseline is
trained.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from actor_drake.errors import PointCloudError


def box_surface_guess(lower_W, upper_W, num_points: int, seed: int = 0) -> np.ndarray:
    """``(num_points, 3)`` float32 points on the surface of the box ``lower_W``..``upper_W``."""
    import trimesh

    from actor_drake.pointcloud import sample_surface

    lower, upper = np.asarray(lower_W, float), np.asarray(upper_W, float)
    box = trimesh.creation.box(extents=np.maximum(upper - lower, 1e-4))
    box.apply_translation((lower + upper) / 2.0)
    return sample_surface(box, num_points, seed=seed).astype(np.float32)


def _resized(points: np.ndarray, num_points: int) -> np.ndarray:
    """``points`` as ``num_points`` rows: an evenly spread subset, or repeated in turn."""
    from actor_drake.pointcloud import farthest_point_indices

    if len(points) >= num_points:
        return points if len(points) == num_points else points[farthest_point_indices(points, num_points)]
    return points[np.arange(num_points) % len(points)]


def predict_surface(points_W, *, category: str | None, lower_W, upper_W, num_points: int = 2048,
                    weights=None) -> np.ndarray:
    """The network's reconstruction ``(num_points, 3)`` float32 of a tactile cloud in W (the
    table at z = 0), or the bounding box's surface where the cloud is too small for it."""
    from actor_drake.reconstruction.inference import MIN_INPUT_POINTS, reconstruct

    points = np.asarray(points_W, dtype=np.float64).reshape(-1, 3)
    if len(points) >= MIN_INPUT_POINTS:
        try:
            dense = reconstruct(points, category=category, weights=weights, floor_z_m=0.0)
        except PointCloudError:  # collinear or flat: no frame for the network yet
            dense = None
        if dense is not None:
            return _resized(dense, num_points).astype(np.float32)
    return box_surface_guess(lower_W, upper_W, num_points)


def actor_prediction(env, *, weights=None) -> np.ndarray:
    """The prediction for ``env``'s next step (a TouchReconstructionEnv, or any wrapper of
    it): ACTOR's reconstruction of its tactile cloud so far (see :func:`predict_surface`)."""
    env = env.unwrapped
    bounds = env.episode.obstacle
    return predict_surface(env.tactile_points_W, category=env.category, lower_W=bounds.lower, upper_W=bounds.upper,
                           num_points=env.config.target_points, weights=weights)


class ActorPredictionWrapper(gym.Wrapper):
    """The environment with ACTOR's network as its predictor: ``step(action)`` takes the
    inner action alone (a candidate index under a CandidateActionWrapper) and predicts with
    :func:`actor_prediction`. The reward stays ap_gym's (base reward minus the prediction's
    loss), so a policy is rewarded for actions that make the network's answer better."""

    def __init__(self, env: gym.Env, *, weights=None):
        super().__init__(env)
        self.weights = weights
        self.action_space = env.action_space["action"]

    def step(self, action):
        return self.env.step({"action": action, "prediction": actor_prediction(self.env, weights=self.weights)})

    def action_masks(self) -> np.ndarray:
        return self.env.action_masks()


__all__ = ["ActorPredictionWrapper", "actor_prediction", "box_surface_guess", "predict_surface"]
