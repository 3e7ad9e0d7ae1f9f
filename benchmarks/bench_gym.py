"""The touch environment's speed: environment steps per second, quasi-static and dynamic.

    .venv/bin/python -m benchmarks gym                       # can, 20 quasi-static steps, 2 dynamic
    .venv/bin/python -m benchmarks gym --object bottle_1 --steps 40 --dynamic-steps 1

Rows: a plain step (a random touch or pinch from the inner action space, a fixed
prediction: the action and the Chamfer loss), the same in the dynamic mode (1-2 steps only:
about 2 s each), and a training step (the candidate wrapper's 100 candidates scored for NBT's
gain, ACTOR's network as the predictor, NBT's pick) in the quasi-static mode; each after
its own reset, whose time is its own column. Each action is drawn from a seeded generator, so
a rerun runs the same actions.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np


def _timed_steps(env, steps: int, choose, predict) -> tuple[float, float, int]:
    """``(reset_s, step_s, contacts)``: the wall time of one reset and of ``steps`` steps."""
    t0 = time.perf_counter()
    env.reset(seed=0)
    reset_s = time.perf_counter() - t0
    contacts, t0 = 0, time.perf_counter()
    for _ in range(steps):
        info = env.step({"action": choose(), "prediction": predict()})[-1]
        contacts += info["outcome"] == "contact"
    return reset_s, time.perf_counter() - t0, contacts


def measure(*, object_name: str, contact: str, steps: int, training_step: bool) -> dict:
    import gymnasium

    import actor_drake.gym
    from actor_drake.gym.candidates import CandidateActionWrapper, nbt_policy
    from actor_drake.gym.prediction import actor_prediction

    env = gymnasium.make(actor_drake.gym.ENV_ID, object=object_name, contact=contact, max_actions=steps)
    if training_step:
        env = CandidateActionWrapper(env)
        choose, predict = (lambda: nbt_policy(env)), (lambda: actor_prediction(env))
    else:
        env.action_space.seed(0)
        fixed = np.zeros((2048, 3), np.float32)
        choose, predict = (lambda: env.action_space["action"].sample()), (lambda: fixed)
    reset_s, step_s, contacts = _timed_steps(env, steps, choose, predict)
    env.close()
    return {"row": f"{'training step' if training_step else 'plain step'}, {contact}", "steps": steps,
            "contacts": contacts, "reset_s": reset_s, "step_s": step_s, "steps_per_s": steps / step_s}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks gym", description=__doc__.split("\n")[0])
    parser.add_argument("--object", default="can")
    parser.add_argument("--steps", type=int, default=20, help="quasi-static steps per row")
    parser.add_argument("--dynamic-steps", type=int, default=2, help="dynamic steps (about 2 s each)")
    args = parser.parse_args(argv or [])
    print(f"touch environment on {args.object}: {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs", flush=True)
    rows = [measure(object_name=args.object, contact="quasi_static", steps=args.steps, training_step=False),
            measure(object_name=args.object, contact="dynamic", steps=args.dynamic_steps, training_step=False),
            measure(object_name=args.object, contact="quasi_static", steps=args.steps, training_step=True)]
    print(f"{'':30s} {'steps':>5s} {'contacts':>8s} {'reset s':>8s} {'s/step':>7s} {'steps/s':>8s}")
    for row in rows:
        print(f"{row['row']:30s} {row['steps']:5d} {row['contacts']:8d} {row['reset_s']:8.2f} "
              f"{row['step_s'] / row['steps']:7.3f} {row['steps_per_s']:8.2f}")


if __name__ == "__main__":
    main()
