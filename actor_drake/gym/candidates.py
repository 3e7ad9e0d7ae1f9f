"""The planner's candidate set as the action: a Discrete choice among ``n`` sampled touches
and pinches (NBT's own sampler), with an action mask, so that NBT is one policy among others.

:class:`CandidateActionWrapper` draws a fresh candidate set after every reset and step, and
adds to the observation what a policy needs to choose (planning.candidate_features): each
candidate's normalised numbers and NBT's expected information gain for it
(``candidate_features``), the mask (``action_mask``: False for candidates that repeat a
blocked action, as NBT leaves them out) and the run's ``progress``. ``action_masks()`` gives
the mask to sb3-contrib's MaskablePPO. A masked-out choice runs NBT's pick instead, and
``info["invalid_action"]`` says so.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from ap_gym import ActivePerceptionActionSpace, ActivePerceptionWrapper

from actor_drake.planning.candidate_features import FEATURES_PER_CANDIDATE, CandidateView, progress, view_candidates
from actor_drake.planning.nbt import sample_candidates


def candidate_spaces(num_candidates: int) -> dict:
    """The observation entries the wrapper adds."""
    return {"candidate_features": gym.spaces.Box(-1.0, 1.0, (num_candidates, FEATURES_PER_CANDIDATE), dtype=np.float32),
            "action_mask": gym.spaces.MultiBinary(num_candidates),
            "progress": gym.spaces.Box(0.0, 1.0, (2,), dtype=np.float32)}


class CandidateActionWrapper(ActivePerceptionWrapper):
    """See the module docstring. ``num_candidates`` defaults to the planner's ``n_nbt``."""

    def __init__(self, env: gym.Env, num_candidates: int | None = None):
        super().__init__(env)
        self.num_candidates = int(num_candidates or env.unwrapped.planner_base.n_nbt)
        if self.num_candidates < 2:
            raise gym.error.Error(f"num_candidates must be at least 2 (a touch and a pinch), got {num_candidates!r}")
        self.action_space = ActivePerceptionActionSpace(gym.spaces.Discrete(self.num_candidates),
                                                        env.action_space["prediction"])
        self.observation_space = gym.spaces.Dict({**env.observation_space.spaces,
                                                  **candidate_spaces(self.num_candidates)})
        self.view: CandidateView | None = None
        self._rng = np.random.default_rng(0)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        observation, info = self.env.reset(seed=seed, options=options)
        # The candidates' draws follow the episode's seed, apart from the environment's own.
        self._rng = np.random.default_rng(self.env.unwrapped.np_random.integers(2**63 - 1))
        return self._with_candidates(observation), info

    def step(self, action):
        index = int(action["action"])
        invalid = not (0 <= index < self.num_candidates and self.view.mask[index])
        if invalid:
            index = self.view.nbt_choice()
        inner = self.env.unwrapped.codec.encode(self.view.candidates.action(index))
        observation, reward, terminated, truncated, info = self.env.step({"action": inner,
                                                                         "prediction": action["prediction"]})
        info = {**info, "candidate": index, "invalid_action": invalid}
        return self._with_candidates(observation), reward, terminated, truncated, info

    def action_masks(self) -> np.ndarray:
        return self.view.mask.copy()

    def _with_candidates(self, observation: dict) -> dict:
        env = self.env.unwrapped
        config = env.planner_config
        candidates = sample_candidates(self._rng, env.bbox, self.num_candidates, config.grid_height_m,
                                       config.action_space)
        self.view = view_candidates(candidates, env.grid, env.codec, planner_config=config,
                                    blocked=env.tracker.blocked_actions)
        return {**observation, "candidate_features": np.clip(self.view.features, -1.0, 1.0),
                "action_mask": self.view.mask.astype(np.int8),
                "progress": progress(env.num_actions, env.config.max_actions, len(env.tactile_points_W))}


def nbt_policy(wrapper: CandidateActionWrapper, *, n_init_points: int | None = None) -> int:
    """NBT as a policy over the wrapper's candidates: a random touch among them until
    ``n_init_points`` tactile points exist (the planner's, by default; NBT's random start),
    then the largest expected gain among the allowed ones. Draws from the wrapper's
    generator, so a seeded episode repeats."""
    env = wrapper.env.unwrapped
    n_init = env.planner_config.n_init_points if n_init_points is None else n_init_points
    if len(env.tactile_points_W) < n_init:
        return int(wrapper._rng.integers(wrapper.view.candidates.num_touches))
    return wrapper.view.nbt_choice()


__all__ = ["CandidateActionWrapper", "candidate_spaces", "nbt_policy"]
