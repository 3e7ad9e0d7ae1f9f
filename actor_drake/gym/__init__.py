"""ACTOR's touch exploration as a Gymnasium / ap_gym environment: bring your own touch
strategy, or learn one.

``import actor_drake.gym`` registers ``actor_drake/TouchReconstruction-v0``::

    import gymnasium, actor_drake.gym
    from actor_drake.gym.prediction import actor_prediction

    env = gymnasium.make("actor_drake/TouchReconstruction-v0", object="bottle_1", max_actions=20)
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(
        {"action": env.action_space["action"].sample(), "prediction": actor_prediction(env.unwrapped)})

Modules: ``env`` (the environment), ``config``, ``spaces``, ``loss`` (the Chamfer loss),
``objects`` (which object an episode explores), ``candidates`` (the planner's candidate set
as a masked Discrete action, NBT as one policy), ``prediction`` (ACTOR's network as the
predictor), ``training`` (the learned baseline). Needs the ``gym`` extra
(``pip install 'actor-drake[gym]'``: gymnasium and ap_gym).
"""

try:
    import ap_gym  # noqa: F401
    import gymnasium
except ImportError as error:  # one line naming the fix, not a traceback into gymnasium
    raise ImportError(f"actor_drake.gym needs gymnasium and ap_gym ({error.name} is missing): "
                      "pip install 'actor-drake[gym]'") from error

ENV_ID = "actor_drake/TouchReconstruction-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="actor_drake.gym.env:TouchReconstructionEnv")

from actor_drake.gym.config import TouchEnvConfig  # noqa: E402
from actor_drake.gym.env import TouchReconstructionEnv  # noqa: E402
from actor_drake.gym.loss import ChamferLossFn  # noqa: E402

__all__ = ["ENV_ID", "ChamferLossFn", "TouchEnvConfig", "TouchReconstructionEnv"]
