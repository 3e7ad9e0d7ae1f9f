"""The ``learned`` strategy: a policy trained on the touch environment (``actor-drake
train-policy``) chooses among the planner's candidates, as NBT chooses by their gain.

At each decision it draws the candidate set the policy was trained on (NBT's sampler, as many
candidates as in training), shows the policy their features (planning.candidate_features: the
same function as in training) and runs the one it picks, within NBT's mask. The policy file is
``ACTOR_DRAKE_POLICY`` if set, else the shipped one (:data:`SHIPPED_POLICY`), with its
settings beside it (the same name, ``.json``). None is shipped until a full training has been
run: without one, ``learned`` is a config error that says how to train it.
"""

from __future__ import annotations

import functools
import importlib.util
import json
import os
from pathlib import Path

import numpy as np

from actor_drake.actions.types import PinchAction, TouchAction
from actor_drake.errors import ConfigError
from actor_drake.planning.action_codec import ActionCodec
from actor_drake.planning.candidate_features import progress, view_candidates
from actor_drake.planning.nbt import sample_candidates
from actor_drake.planning.planner import GridTrackingStrategy, PlannerConfig

SHIPPED_POLICY = Path(__file__).resolve().parents[2] / "models" / "policy" / "touch_policy.zip"
#: What a policy's settings file must name (written by actor_drake.gym.training).
POLICY_SETTINGS = ("num_candidates", "max_actions", "features_per_candidate")


def policy_path() -> Path:
    """The policy the ``learned`` strategy loads: ACTOR_DRAKE_POLICY (read at each call), else the shipped one."""
    return Path(os.environ.get("ACTOR_DRAKE_POLICY") or SHIPPED_POLICY)


def settings_path(path: Path) -> Path:
    return Path(path).with_suffix(".json")


def check_policy_available(path: Path | None = None) -> Path:
    """``path`` (default :func:`policy_path`) if it and its settings exist and the policy's
    library is installed; else a ConfigError saying what to do."""
    path = Path(path) if path is not None else policy_path()
    if not path.is_file() or not settings_path(path).is_file():
        raise ConfigError(f"the learned strategy has no policy at {path} (none is shipped yet): train one with "
                          f"`actor-drake train-policy --out DIR` and set ACTOR_DRAKE_POLICY=DIR/policy.zip")
    if importlib.util.find_spec("sb3_contrib") is None:
        raise ConfigError("the learned strategy needs sb3-contrib: pip install 'actor-drake[learn]'")
    return path


@functools.lru_cache(maxsize=4)
def _load(path: str, mtime_ns: int):
    from sb3_contrib import MaskablePPO

    from actor_drake.planning.candidate_features import FEATURES_PER_CANDIDATE

    try:
        settings = json.loads(settings_path(Path(path)).read_text())
        missing = [key for key in POLICY_SETTINGS if key not in settings]
        if missing:
            raise ValueError(f"its settings name no {', '.join(missing)}")
        if settings["features_per_candidate"] != FEATURES_PER_CANDIDATE:
            raise ValueError(f"it was trained on {settings['features_per_candidate']} features per candidate, "
                             f"this version makes {FEATURES_PER_CANDIDATE}")
        model = MaskablePPO.load(path, device="cpu")
    except Exception as error:
        raise ConfigError(f"cannot load the learned policy {path}: {type(error).__name__}: "
                          f"{str(error).splitlines()[0] if str(error) else ''}") from error
    return model, settings


def load_policy(path: Path | None = None):
    """``(model, settings)`` of a policy file (once per file version)."""
    path = check_policy_available(path)
    return _load(str(path.resolve()), path.stat().st_mtime_ns)


class LearnedStrategy(GridTrackingStrategy):
    """See the module docstring. Holds the policy's path, not the policy: the planner copies
    its strategy at every update, and the loaded policy is shared (cached by file)."""

    def __init__(self, config: PlannerConfig, bbox):
        super().__init__(config, bbox)
        self.policy_file = check_policy_available()
        load_policy(self.policy_file)  # a bad file fails now, not at the first decision
        self.codec = ActionCodec.for_planner(config, self.bbox)

    def next_action(self, rng: np.random.Generator) -> TouchAction | PinchAction:
        model, settings = load_policy(self.policy_file)
        candidates = sample_candidates(rng, self.bbox, int(settings["num_candidates"]), self.config.grid_height_m,
                                       self.config.action_space)
        view = view_candidates(candidates, self.grid, self.codec, planner_config=self.config,
                               blocked=self.blocked_actions)
        observation = {"candidate_features": np.clip(view.features, -1.0, 1.0),
                       "progress": progress(self.num_results, int(settings["max_actions"]), self.num_tactile_points)}
        index, _ = model.predict(observation, action_masks=view.mask, deterministic=True)
        return candidates.action(int(index))


__all__ = ["LearnedStrategy", "POLICY_SETTINGS", "SHIPPED_POLICY", "check_policy_available", "load_policy",
           "policy_path"]
