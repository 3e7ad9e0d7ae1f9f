"""``actor-drake evaluate``: the paper's three experiments in simulation (plots, CSV, summary)."""

from __future__ import annotations

from actor_drake.cli._args import add_test_time_options, seed


def _names(text: str) -> tuple[str, ...]:
    return tuple(name.strip() for name in text.split(",") if name.strip())


def register(subparsers) -> None:
    from actor_drake.names import CONTACT_MODES, contact_mode

    parser = subparsers.add_parser(
        "evaluate", help="reproduce the paper's experiments on the nine test objects",
        description="Run exploration episodes (NBT, uniform, random) on the test objects in parallel worker "
                    "processes and evaluate reconstruction (ACTOR vs GPIS), active exploration (Chamfer vs "
                    "actions) and pose estimation (TIQF vs ICP vs Sparse ICP). Writes CSV tables, PNG plots, "
                    "summary.md and summary.json into --out, and each finished episode into --out/episodes/ "
                    "as it completes: a re-run with the same --out reuses them. --ray runs the episodes on "
                    "Ray (this machine, or a cluster with --ray-address).")
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory")
    parser.add_argument("--scenario", metavar="E.yaml", default=None,
                        help="an evaluation scenario: an 'evaluation' section with the settings that differ "
                             "from the defaults (of --quick when given), any explore setting under "
                             "evaluation.explore (docs/scenario.md); the options below override it. Every run "
                             "writes its resolved one to --out/evaluation.yaml")
    parser.add_argument("--quick", action="store_true",
                        help="CI protocol: objects can and bottle_1, 1 seed, 10 actions, 2 pose trials at 20 and 40 points "
                             "(the options below still override it)")
    parser.add_argument("--objects", type=_names, default=None, metavar="A,B,...",
                        help="test objects (default: all nine)")
    parser.add_argument("--strategies", type=_names, default=None, metavar="A,B,...",
                        help="exploration strategies, nbt among them (default: nbt,uniform,random); also learned, "
                             "and your own classes as path/to/file.py:ClassName or module.name:ClassName")
    parser.add_argument("--seeds", type=int, default=None, metavar="N",
                        help="episodes per object and strategy (default: 10)")
    parser.add_argument("--actions", type=int, default=None, metavar="N",
                        help="executed actions per episode (default: 20)")
    parser.add_argument("--pose-trials", type=int, default=None, metavar="N",
                        help="scene subsets and initial poses per episode and point count (default: 5)")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="worker processes, or the local Ray's CPUs (default: the number of CPUs, "
                             "at most one per episode)")
    parser.add_argument("--ray", action="store_true",
                        help="run the episodes as tasks on a local Ray started on this machine's cores "
                             "(pip install 'actor-drake[ray]')")
    parser.add_argument("--ray-address", default=None, metavar="ADDR",
                        help="run them on the running Ray cluster at ADDR (HOST:PORT, or 'auto'); "
                             "every node needs actor-drake installed")
    parser.add_argument("--weights", default=None, metavar="FILE", help="network weights (default: the shipped ones)")
    add_test_time_options(parser)
    parser.add_argument("--contact", type=contact_mode, choices=CONTACT_MODES, default=None,
                        help="how the episodes execute contact: quasi-static (default; it agrees with the "
                             "dynamic mode, see the README's contact modes) or dynamic (the full physics, "
                             "the object's motion included)")
    parser.add_argument("--seed", type=seed, default=None, help="seed of the analysis draws (default: 0)")
    parser.set_defaults(func=run)


def run(args) -> int:
    import sys
    from pathlib import Path

    from actor_drake.files import check_output_dir, make_dir
    from actor_drake.pipeline.evaluate import (EVALUATION_SCENARIO_FILE, EvaluationConfig, evaluation_config,
                                               load_evaluation_scenario, run_evaluation, write_evaluation_scenario)
    from actor_drake.pipeline.evaluation_report import short_table, write_report

    config = EvaluationConfig.quick_mode() if args.quick else EvaluationConfig()
    if args.scenario is not None:
        config = load_evaluation_scenario(args.scenario, config)
    # The flags given override the scenario's settings (the template's by their flat names).
    config = evaluation_config(
        config, objects=args.objects, strategies=args.strategies, seeds=args.seeds, actions=args.actions,
        pose_trials=args.pose_trials, workers=args.workers, weights=args.weights, seed=args.seed,
        canonical_aspect=args.canonical_aspect, yaw_hypotheses=args.yaw_hypotheses, contact=args.contact)
    check_output_dir(args.out, "--out")  # now, not after hours of episodes
    from actor_drake.reconstruction.inference import load_model

    load_model(config.explore.reconstruction.weights)  # fail now on missing weights, not in every worker after its simulation
    make_dir(args.out, "--out")
    write_evaluation_scenario(Path(args.out) / EVALUATION_SCENARIO_FILE, config)  # what a re-run gives --scenario
    backend = "ray" if (args.ray or args.ray_address) else "pool"
    # Each finished episode is kept in --out/episodes/ (a re-run reuses it); a bar on stderr.
    evaluation = run_evaluation(config, progress=lambda line: print(line, flush=True), out_dir=args.out,
                                backend=backend, ray_address=args.ray_address, bar=True)
    paths, summary = write_report(evaluation, args.out)
    print(short_table(summary["headline"], evaluation.wall_time_s))
    print(f"wrote {len(paths)} files to {args.out} (see {paths['summary_md'].name})")
    if evaluation.failures:
        print(f"actor-drake evaluate: {len(evaluation.failures)} of {len(evaluation.outcomes)} episodes failed "
              f"(listed in {paths['summary_md'].name})", file=sys.stderr)
        return 1
    return 0
