"""The learned baseline: MaskablePPO (sb3-contrib) choosing among the planner's candidates.

The agent sees each candidate's features and the run's progress (planning.candidate_features,
through :class:`~actor_drake.gym.candidates.CandidateActionWrapper`), picks one within NBT's
mask, and ACTOR's network makes the prediction (:class:`~actor_drake.gym.prediction.ActorPredictionWrapper`):
its reward is ap_gym's, a small cost per action minus the Chamfer loss of the network's
answer, so it learns which touches make the reconstruction better. It trains on procedural
training objects only (every reset draws one from the categories' training families, never a
test object or a held-out family).

A run directory holds ``checkpoint.zip`` and ``progress.json`` (saved every
``checkpoint_every_steps``; a new run in the same directory resumes from them) and, at the
end, ``policy.zip`` with ``policy.json`` (what the ``learned`` strategy loads).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

from actor_drake.errors import ConfigError

CHECKPOINT = "checkpoint.zip"
PROGRESS = "progress.json"
POLICY = "policy.zip"


@dataclass(frozen=True)
class PolicyTrainingConfig:
    """A training run (the defaults: the full run; a smoke run sets a few hundred steps)."""

    #: Environment steps (actions) in all.
    total_steps: int = 200_000
    #: One category for every episode, or None: a category drawn at every reset.
    category: str | None = None
    contact: str = "quasi_static"
    max_actions: int = 20
    num_candidates: int = 100
    #: Environments stepped in parallel processes (one Drake diagram each); 1 runs in-process.
    num_envs: int = 1
    #: PPO's rollout per environment between updates, its minibatch and learning rate.
    n_steps: int = 256
    batch_size: int = 64
    learning_rate: float = 3e-4
    seed: int = 0
    checkpoint_every_steps: int = 2048

    def __post_init__(self):
        for name in ("total_steps", "max_actions", "num_candidates", "num_envs", "n_steps", "batch_size",
                     "checkpoint_every_steps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"{name} must be a positive integer, got {value!r}")
        if self.num_candidates < 2:
            raise ConfigError(f"num_candidates must be at least 2 (a touch and a pinch), got {self.num_candidates}")


#: The observation entries the policy sees (the rest of the environment's stays out of it).
POLICY_OBSERVATION = ("candidate_features", "progress")


def make_training_env(config: PolicyTrainingConfig, *, weights=None):
    """One environment as the agent trains on it (see the module docstring)."""
    import gymnasium
    from sb3_contrib.common.wrappers import ActionMasker

    from actor_drake.gym import ENV_ID
    from actor_drake.gym.candidates import CandidateActionWrapper
    from actor_drake.gym.prediction import ActorPredictionWrapper

    env = gymnasium.make(ENV_ID, object=None, category=config.category, contact=config.contact,
                         max_actions=config.max_actions)
    candidates = CandidateActionWrapper(env, num_candidates=config.num_candidates)
    env = ActorPredictionWrapper(candidates, weights=weights)
    env = gymnasium.wrappers.FilterObservation(env, list(POLICY_OBSERVATION))
    return ActionMasker(env, lambda _: candidates.action_masks())


def _vector_env(config: PolicyTrainingConfig, weights):
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    vec_cls = DummyVecEnv if config.num_envs == 1 else SubprocVecEnv
    return make_vec_env(lambda: make_training_env(config, weights=weights), n_envs=config.num_envs,
                        seed=config.seed, vec_env_cls=vec_cls)


def _write_json(path: Path, data: dict) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=1))
    tmp.replace(path)


def _save_model(model, path: Path) -> None:
    tmp = path.with_name(path.stem + ".tmp.zip")
    model.save(tmp)
    tmp.replace(path)  # atomic: an interrupted save keeps the last checkpoint


def policy_settings(config: PolicyTrainingConfig, steps_done: int) -> dict:
    """What the ``learned`` strategy needs to see the candidates as the policy was trained to."""
    from actor_drake.planning.candidate_features import FEATURES_PER_CANDIDATE

    return {"num_candidates": config.num_candidates, "max_actions": config.max_actions,
            "features_per_candidate": FEATURES_PER_CANDIDATE, "steps": steps_done,
            "training": asdict(config), "objects": "procedural training families (objects.families)"}


def train_policy(config: PolicyTrainingConfig, out_dir: str | Path, *, weights=None,
                 progress: Callable[[str], None] = print) -> Path:
    """Train (or resume) into ``out_dir``; returns the path of ``policy.zip``."""
    from sb3_contrib import MaskablePPO
    from stable_baselines3.common.callbacks import BaseCallback

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    checkpoint, state_file = out / CHECKPOINT, out / PROGRESS
    envs = _vector_env(config, weights)
    if checkpoint.is_file():
        model = MaskablePPO.load(checkpoint, env=envs, device="cpu")
        progress(f"resuming from {checkpoint} at {model.num_timesteps} steps")
    else:
        model = MaskablePPO("MultiInputPolicy", envs, n_steps=config.n_steps, batch_size=config.batch_size,
                            learning_rate=config.learning_rate, seed=config.seed, device="cpu", verbose=0)
    # SB3's own logger would make a folder in the system's temp directory: its CSV goes
    # beside the checkpoint instead.
    from stable_baselines3.common.logger import configure

    model.set_logger(configure(str(out / "sb3_log"), ["csv"]))
    start_steps, wall_start = model.num_timesteps, time.perf_counter()

    def save_checkpoint(steps: int) -> None:
        _save_model(model, checkpoint)
        _write_json(state_file, {"steps": steps, "total_steps": config.total_steps, "config": asdict(config),
                                 "wall_s_this_run": time.perf_counter() - wall_start})

    class Checkpoints(BaseCallback):
        def __init__(self):
            super().__init__()
            self.last_saved = start_steps
            self.episode_returns: list[float] = []

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", []):
                if "episode" in info:  # the Monitor's summary at an episode's end
                    self.episode_returns.append(float(info["episode"]["r"]))
            if self.num_timesteps - self.last_saved >= config.checkpoint_every_steps:
                save_checkpoint(self.num_timesteps)
                self.last_saved = self.num_timesteps
                recent = self.episode_returns[-10:]
                mean = f", mean return of the last {len(recent)} episodes {sum(recent) / len(recent):.3f}" if recent else ""
                progress(f"{self.num_timesteps} / {config.total_steps} steps{mean}")
            return True

    remaining = config.total_steps - start_steps
    if remaining > 0:
        model.learn(total_timesteps=remaining, callback=Checkpoints(), reset_num_timesteps=False)
    save_checkpoint(model.num_timesteps)
    policy = out / POLICY
    _save_model(model, policy)
    _write_json(policy.with_suffix(".json"), policy_settings(config, model.num_timesteps))
    envs.close()
    progress(f"wrote {policy} after {model.num_timesteps} steps ({time.perf_counter() - wall_start:.0f} s this run)")
    return policy


__all__ = ["POLICY_OBSERVATION", "PolicyTrainingConfig", "make_training_env", "policy_settings", "train_policy"]
