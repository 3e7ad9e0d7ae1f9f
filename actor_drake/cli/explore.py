"""``actor-drake explore``: the main job. Explore an object by touch on the simulated UR5,
reconstruct it, estimate its pose and scale, and write the results and a Meshcat replay."""

from __future__ import annotations

from actor_drake.cli._args import add_test_time_options, positive_int, seed


def register(subparsers) -> None:
    from actor_drake.names import BUILTIN_STRATEGIES, CONTACT_MODES, POSE_METHODS, RECONSTRUCTION_METHODS, contact_mode

    parser = subparsers.add_parser(
        "explore", help="explore an object by touch, reconstruct it and estimate its pose",
        description="Place the object on the table at the origin, run the ACTOR diagram (planner, "
                    "UR5 with the sensorised 2F-140, tactile sensor, reconstruction network, TIQF) "
                    "until the action budget is spent, and write tactile_points.ply, actions.json, "
                    "reconstruction.ply, surface.ply, pose.json, metrics.json and replay.html.")
    parser.add_argument("--object", metavar="NAME_OR_MESH",
                        help="a test object (bottle_1, can, ...), CATEGORY:SEED, or a mesh file "
                             "in metres with z up")
    parser.add_argument("--scenario", metavar="S.yaml",
                        help="an ACTOR scenario file (diagrams/actor_*.yaml: the world, the object's "
                             "pose and the explore settings) instead of --object; options given on "
                             "the command line override its settings")
    parser.add_argument("--category", default=None, help="category of a user mesh")
    parser.add_argument("--strategy", default=None, metavar="NAME_OR_CLASS",
                        help=f"how the next action is chosen: {', '.join(BUILTIN_STRATEGIES)} (default: nbt), "
                             "or your own class as path/to/file.py:ClassName or module.name:ClassName "
                             "(see examples/strategies/)")
    parser.add_argument("--random-with-replacement", action="store_true", default=None,
                        help="the random strategy draws patches with replacement (default: each "
                             "patch once before any repeats)")
    parser.add_argument("--actions", type=positive_int, default=None, metavar="N",
                        help="number of executed actions (default: 20)")
    parser.add_argument("--seed", type=seed, default=None, help="random seed (default: 0)")
    parser.add_argument("--reconstruction", choices=RECONSTRUCTION_METHODS, default=None,
                        help="reconstruction method (default: actor, the network)")
    parser.add_argument("--pose-method", choices=POSE_METHODS, default=None,
                        help="pose estimator (default: tiqf)")
    parser.add_argument("--weights", default=None, metavar="PATH",
                        help="network weights (default: the shipped ones)")
    add_test_time_options(parser)
    parser.add_argument("--contact", type=contact_mode, choices=CONTACT_MODES, default=None,
                        help="dynamic: every touch on the 1 ms hydroelastic step (default); quasi-static "
                             "(or quasi_static): the robot placed kinematically, each stop found by a search "
                             "on the contact reading, the object held still (much faster; see the README)")
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory")
    parser.add_argument("--no-html", action="store_true", help="skip the Meshcat replay")
    parser.set_defaults(func=run)


def run(args) -> int:
    from actor_drake.errors import ConfigError
    from actor_drake.files import check_output_dir
    from actor_drake.interrupts import StopRequest
    from actor_drake.pipeline.config import explore_config, with_settings
    from actor_drake.pipeline.explore import format_record, format_summary, run_explore

    check_output_dir(args.out, "--out")  # now, not after the whole simulation
    if (args.object is None) == (args.scenario is None):
        raise ConfigError("give either --object NAME_OR_MESH or --scenario S.yaml")
    world = None
    if args.scenario is not None:
        from actor_drake.pipeline.scenario import load_actor_scenario

        scenario = load_actor_scenario(args.scenario)
        config, world = scenario.explore, scenario.world
    else:
        config = explore_config(object=args.object)
    # The flags given override the scenario's settings.
    config = with_settings(config, category=args.category, strategy=args.strategy, actions=args.actions,
                           seed=args.seed, reconstruction=args.reconstruction, pose_method=args.pose_method,
                           weights=args.weights, random_with_replacement=args.random_with_replacement,
                           canonical_aspect=args.canonical_aspect, yaw_hypotheses=args.yaw_hypotheses,
                           contact=args.contact, html=False if args.no_html else None)
    try:
        # A signal only raises a flag, taken between the run loop's polls (never inside a
        # Drake call) or, in the last stages, once the results are written.
        with StopRequest() as stop:
            result = run_explore(config, args.out, scenario=world,
                                 progress=lambda record: print(format_record(record, config.actions), flush=True))
        stop.check()
    except KeyboardInterrupt:
        import sys

        print(f"actor-drake explore: interrupted; kept {_kept_actions(args.out)} finished actions in "
              f"{args.out}/ (actions.json, tactile_points.ply)", file=sys.stderr)
        return 130
    print(format_summary(result, args.out))
    return 0


def _kept_actions(out_dir) -> int:
    """How many actions an interrupted run left in its actions.json."""
    import json
    from pathlib import Path

    try:
        return len(json.loads((Path(out_dir) / "actions.json").read_text())["actions"])
    except (OSError, ValueError, KeyError, TypeError):
        return 0
