"""``actor-drake train-policy``: train the ``learned`` strategy on the touch environment
(MaskablePPO over the planner's candidates, on procedural training objects; resumable)."""

from __future__ import annotations

from actor_drake.cli._args import positive_float, positive_int, seed


def register(subparsers) -> None:
    from actor_drake.names import CONTACT_MODES, contact_mode

    parser = subparsers.add_parser(
        "train-policy", help="train the learned exploration strategy on the touch environment",
        description="Train a MaskablePPO policy that chooses among the planner's sampled candidates, rewarded by "
                    "how much each action improves ACTOR's reconstruction (the actor_drake/TouchReconstruction-v0 "
                    "environment), on procedural training objects only. Writes DIR/checkpoint.zip and "
                    "DIR/progress.json as it goes (a re-run with the same --out resumes) and DIR/policy.zip with "
                    "DIR/policy.json at the end: set ACTOR_DRAKE_POLICY=DIR/policy.zip for --strategy learned. "
                    "Needs pip install 'actor-drake[learn]'.")
    parser.add_argument("--out", required=True, metavar="DIR", help="run directory")
    parser.add_argument("--steps", type=positive_int, default=None, metavar="N",
                        help="environment steps (actions) in all (default 200000)")
    parser.add_argument("--category", default=None, help="one category for every episode (default: drawn per episode)")
    parser.add_argument("--contact", type=contact_mode, choices=CONTACT_MODES, default=None,
                        help="quasi-static (default) or dynamic")
    parser.add_argument("--max-actions", type=positive_int, default=None, metavar="N",
                        help="actions per episode (default 20)")
    parser.add_argument("--candidates", type=positive_int, default=None, metavar="N",
                        help="candidates per decision (default 100, as NBT's n_nbt)")
    parser.add_argument("--envs", type=positive_int, default=None, metavar="N",
                        help="environments in parallel processes (default 1)")
    parser.add_argument("--n-steps", type=positive_int, default=None, metavar="N",
                        help="PPO's rollout per environment between updates (default 256)")
    parser.add_argument("--batch-size", type=positive_int, default=None, metavar="N", help="default 64")
    parser.add_argument("--learning-rate", type=positive_float, default=None, metavar="LR", help="default 3e-4")
    parser.add_argument("--checkpoint-every", type=positive_int, default=None, metavar="N",
                        help="save a checkpoint every N steps (default 2048)")
    parser.add_argument("--weights", default=None, metavar="FILE",
                        help="the reconstruction network that makes the predictions (default: the shipped one)")
    parser.add_argument("--seed", type=seed, default=None, help="default 0")
    parser.set_defaults(func=run)


def run(args) -> int:
    import importlib.util

    from actor_drake.errors import ConfigError

    for module, extra in (("gymnasium", "gym"), ("ap_gym", "gym"), ("sb3_contrib", "learn")):
        if importlib.util.find_spec(module) is None:
            raise ConfigError(f"train-policy needs {module}: pip install 'actor-drake[{extra}]'")
    from actor_drake.gym.training import PolicyTrainingConfig, train_policy
    from actor_drake.reconstruction.inference import load_model

    settings = {key: value for key, value in (
        ("total_steps", args.steps), ("category", args.category), ("contact", args.contact),
        ("max_actions", args.max_actions), ("num_candidates", args.candidates), ("num_envs", args.envs),
        ("n_steps", args.n_steps), ("batch_size", args.batch_size), ("learning_rate", args.learning_rate),
        ("checkpoint_every_steps", args.checkpoint_every), ("seed", args.seed)) if value is not None}
    config = PolicyTrainingConfig(**settings)
    if config.category is not None:
        from actor_drake.objects import check_category

        check_category(config.category)
    load_model(args.weights)  # fail now on missing weights, not in the first episode
    train_policy(config, args.out, weights=args.weights, progress=lambda line: print(line, flush=True))
    return 0
