"""``actor-drake train``: train the reconstruction network (resumable; torchrun for many
processes), and optionally export the shipped fp16 weights file."""

from __future__ import annotations

import argparse

from actor_drake.cli._args import finite_float, positive_float, seed


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "train",
        help="train the reconstruction network on synthetic category-level objects",
        description="Train ACTOR's reconstruction autoencoder. Writes DIR/checkpoint.pt, DIR/best.pt, "
                    "DIR/metrics.jsonl and DIR/config.json. Launch with torchrun for data-parallel training.",
    )
    parser.add_argument("--out", required=True, metavar="DIR", help="run directory")
    parser.add_argument("--steps", type=int, default=None, help="total optimiser steps (default 20000)")
    parser.add_argument("--categories", nargs="+", default=None, metavar="CAT", help="default: all categories")
    parser.add_argument("--instances-per-category", type=int, default=None, metavar="K",
                        help="training instances per category (default 200)")
    parser.add_argument("--val-instances-per-category", type=int, default=None, metavar="K")
    parser.add_argument("--no-floor-normalization", action="store_true",
                        help="normalise inputs by their own box only, not down to the table (the default)")
    parser.add_argument("--tactile-reach-floor", type=finite_float, nargs=2, default=None, metavar=("LOW_M", "HIGH_M"),
                        help="tactile-like inputs start above a height drawn from this range "
                             "(default 0.004 0.045 m)")
    parser.add_argument("--tactile-top-only", type=finite_float, nargs=3, default=None,
                        metavar=("SHARE", "LOW", "HIGH"),
                        help="a SHARE of tactile-like inputs start above a height drawn from LOW to HIGH "
                             "times the object's height (default 0: none)")
    parser.add_argument("--tactile-patches", type=finite_float, default=None, metavar="SHARE",
                        help="a SHARE of tactile-like inputs are made of 3 to 8 contact patches of 10 to 25 mm "
                             "radius, as explored clouds are (default 0: none)")
    parser.add_argument("--scale-augmentation", type=float, nargs=2, default=None, metavar=("LOW", "HIGH"),
                        help="scale every sample along x, y, z by factors from this range (default 1 1: none)")
    parser.add_argument("--max-tilt", type=float, default=None, metavar="RAD",
                        help="tilt every sample by up to this angle about a horizontal axis (default 0)")
    parser.add_argument("--generator", choices=("families", "parametric"), default=None,
                        help="training shapes: every category's training families mixed (default) or the "
                             "parametric generator alone")
    parser.add_argument("--family-val-instances-per-category", type=int, default=None, metavar="K",
                        help="also validate on K instances per category of the held-out generator families")
    parser.add_argument("--sliced-wasserstein-weight", type=float, default=None, metavar="W",
                        help="add W x alpha x sliced 1-Wasserstein distance (even coverage; default 0: the paper's loss)")
    parser.add_argument("--repulsion-weight", type=float, default=None, metavar="W",
                        help="add W x PU-Net repulsion (default 0: the paper's loss)")
    parser.add_argument("--category-conditioning", action="store_true",
                        help="tell the network each sample's category (a learned vector per category; not the "
                             "paper's: it is not told)")
    parser.add_argument("--category-dropout", type=finite_float, default=None, metavar="SHARE",
                        help="with --category-conditioning, show this share of samples as of unknown category "
                             "(default 0.25)")
    parser.add_argument("--category-lr-factor", type=finite_float, default=None, metavar="F",
                        help="with --category-conditioning, the category vectors learn at F times the rate "
                             "(default 20: they start at zero)")
    parser.add_argument("--init-weights", default=None, metavar="PATH",
                        help="start a fresh run from this weights file instead of a random initialisation")
    parser.add_argument("--batch-size", type=int, default=None)
    parser.add_argument("--lr", type=positive_float, default=None, help="Adam learning rate (default 1e-4)")
    parser.add_argument("--lr-drop-at", type=int, nargs="+", default=None, metavar="STEP",
                        help="multiply the learning rate by --lr-drop-factor from each STEP on (default: constant)")
    parser.add_argument("--lr-drop-factor", type=positive_float, default=None, help="default 0.1")
    parser.add_argument("--bn-decay-steps", type=int, default=None,
                        help="steps over which BN decay goes from 0.5 to 0.99 (default 2e5)")
    parser.add_argument("--resume", action="store_true", help="continue from DIR/checkpoint.pt")
    parser.add_argument("--seed", type=seed, default=None)
    parser.add_argument("--device", choices=("cpu", "cuda"), default="cpu")
    parser.add_argument("--threads", type=int, default=None, help="torch threads per process (default 1)")
    parser.add_argument("--cache-dir", default=None, help="where sampled clouds are cached")
    parser.add_argument("--export", metavar="PATH", default=None,
                        help="after training, write fp16 weights (BN recalibrated) to PATH")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


def _config_from_args(args: argparse.Namespace):
    from dataclasses import replace

    from actor_drake.errors import ConfigError, UnknownCategoryError
    from actor_drake.reconstruction.train import TrainConfig

    config = TrainConfig()
    dataset = config.dataset
    if args.categories:
        from actor_drake.objects import CATEGORIES

        unknown = [c for c in args.categories if c not in CATEGORIES]
        if unknown:
            raise UnknownCategoryError(f"unknown categories {unknown}; known: {list(CATEGORIES)}")
        dataset = replace(dataset, categories=tuple(args.categories))
    if args.instances_per_category is not None:
        dataset = replace(dataset, train_instances_per_category=args.instances_per_category)
    if args.no_floor_normalization:
        dataset = replace(dataset, floor_normalization=False)
    if args.tactile_reach_floor is not None:
        low, high = args.tactile_reach_floor
        if not 0 <= low <= high:
            raise ConfigError(f"--tactile-reach-floor needs 0 <= LOW <= HIGH, got {low} {high}")
        dataset = replace(dataset, tactile_reach_floor_range_m=(low, high))
    if args.tactile_top_only is not None:
        share, low, high = args.tactile_top_only
        if not (0 <= share <= 1 and 0 <= low <= high < 1):
            raise ConfigError(f"--tactile-top-only needs 0 <= SHARE <= 1 and 0 <= LOW <= HIGH < 1, "
                              f"got {share} {low} {high}")
        dataset = replace(dataset, tactile_top_only_fraction=share, tactile_top_only_floor_range=(low, high))
    if args.tactile_patches is not None:
        if not 0 <= args.tactile_patches <= 1:
            raise ConfigError(f"--tactile-patches needs 0 <= SHARE <= 1, got {args.tactile_patches}")
        dataset = replace(dataset, tactile_patch_fraction=args.tactile_patches)
    if args.val_instances_per_category is not None:
        dataset = replace(dataset, val_instances_per_category=args.val_instances_per_category)
    if args.generator is not None:
        dataset = replace(dataset, generator=args.generator)
    if args.family_val_instances_per_category is not None:
        if args.family_val_instances_per_category < 0:
            raise ConfigError("--family-val-instances-per-category must not be negative")
        dataset = replace(dataset, family_val_instances_per_category=args.family_val_instances_per_category)
    if args.scale_augmentation is not None:
        low, high = args.scale_augmentation
        if not 0 < low <= high:
            raise ConfigError(f"--scale-augmentation needs 0 < LOW <= HIGH, got {low} {high}")
        dataset = replace(dataset, anisotropic_scale_range=(low, high))
    if args.max_tilt is not None:
        if not 0 <= args.max_tilt < 0.5:
            raise ConfigError(f"--max-tilt must be in [0, 0.5) rad, got {args.max_tilt}")
        dataset = replace(dataset, max_tilt_rad=args.max_tilt)
    for name in ("sliced_wasserstein_weight", "repulsion_weight"):
        if getattr(args, name) is not None and not getattr(args, name) >= 0:
            raise ConfigError(f"--{name.replace('_', '-')} must be non-negative, got {getattr(args, name)}")
    overrides = {"steps": args.steps, "batch_size": args.batch_size, "learning_rate": args.lr,
                 "bn_decay_steps": args.bn_decay_steps, "seed": args.seed, "num_threads": args.threads,
                 "lr_drop_steps": tuple(args.lr_drop_at) if args.lr_drop_at else None,
                 "lr_drop_factor": args.lr_drop_factor, "sliced_wasserstein_weight": args.sliced_wasserstein_weight,
                 "repulsion_weight": args.repulsion_weight, "init_weights": args.init_weights}
    config = replace(config, dataset=dataset, device=args.device,
                     **{k: v for k, v in overrides.items() if v is not None})
    if args.category_dropout is not None:
        if not args.category_conditioning:
            raise ConfigError("--category-dropout needs --category-conditioning")
        if not 0 <= args.category_dropout <= 1:
            raise ConfigError(f"--category-dropout needs 0 <= SHARE <= 1, got {args.category_dropout}")
        config = replace(config, category_dropout=args.category_dropout)
    if args.category_lr_factor is not None:
        if not args.category_conditioning:
            raise ConfigError("--category-lr-factor needs --category-conditioning")
        if not args.category_lr_factor > 0:
            raise ConfigError(f"--category-lr-factor must be positive, got {args.category_lr_factor}")
        config = replace(config, category_lr_factor=args.category_lr_factor)
    if args.category_conditioning:
        config = replace(config, network=replace(config.network,
                                                 category_count=len(config.dataset.resolved_categories())))
    for name in ("steps", "batch_size", "bn_decay_steps", "num_threads"):
        if getattr(config, name) < 1:
            raise ConfigError(f"--{name.replace('_', '-')} must be positive, got {getattr(config, name)}")
    if any(s < 1 for s in config.lr_drop_steps):
        raise ConfigError(f"--lr-drop-at steps must be positive, got {list(config.lr_drop_steps)}")
    if not 0 < config.lr_drop_factor <= 1:
        raise ConfigError(f"--lr-drop-factor must be in (0, 1], got {config.lr_drop_factor}")
    if config.dataset.train_instances_per_category < 1 or config.dataset.val_instances_per_category < 1:
        raise ConfigError("instances per category must be positive")
    return config


def run(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from actor_drake.errors import ConfigError
    from actor_drake.files import check_output_dir, check_output_file
    from actor_drake.reconstruction.dataset import DEFAULT_CACHE_DIR
    from actor_drake.reconstruction.train import CHECKPOINT_NAME, export_weights, train

    config = _config_from_args(args)  # every argument and path is checked before the dataset is built
    check_output_dir(args.out, "--out")
    if args.cache_dir:
        check_output_dir(args.cache_dir, "--cache-dir")
    if args.export:
        check_output_file(args.export, "--export")
    if args.device == "cuda":
        import torch

        if not torch.cuda.is_available():
            raise ConfigError("--device cuda was asked for but no CUDA device is available")
    cache_dir = Path(args.cache_dir) if args.cache_dir else DEFAULT_CACHE_DIR
    try:
        result = train(config, args.out, resume=args.resume, cache_dir=cache_dir, progress=not args.no_progress)
    except KeyboardInterrupt:
        import sys

        print(f"actor-drake train: interrupted; {_kept_checkpoint(Path(args.out) / CHECKPOINT_NAME)}", file=sys.stderr)
        return 130
    if result.rank == 0:
        summary = result.summary()
        if args.export:
            export_weights(Path(args.out) / CHECKPOINT_NAME, args.export, cache_dir=cache_dir)
            summary["exported"] = args.export
        print(json.dumps(summary, indent=2))
    return 0


def _kept_checkpoint(path) -> str:
    """What an interrupted run left to resume from."""
    import torch

    try:
        step = torch.load(path, map_location="cpu", weights_only=False)["step"]
    except Exception:  # none written yet, or cut short by a second signal
        return f"no checkpoint in {path.parent}/"
    return f"kept step {step} in {path} (continue with --resume)"

