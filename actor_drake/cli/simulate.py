"""``actor-drake simulate``: run a scenario (gripper closing on an object, a pad pressed on it)."""

from __future__ import annotations


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "simulate", help="run a scenario in the Drake simulator",
        description="Build the scenario's world (gripper, tactile pads, table, transparent object), "
                    "drive it through the scenario's keyframes and print a tactile summary.")
    parser.add_argument("--scenario", required=True, help="scenario YAML file (see diagrams/)")
    parser.add_argument("--duration", type=float, default=None, metavar="S",
                        help="simulated seconds (default: the scenario's)")
    parser.add_argument("--html", default=None, metavar="FILE",
                        help="save a self-contained Meshcat replay of the run")
    parser.set_defaults(func=run)


def run(args) -> int:
    from actor_drake.errors import ConfigError
    from actor_drake.files import check_output_file
    from actor_drake.world.scenario import load_scenario
    from actor_drake.world.simulation import run_scenario

    if args.duration is not None and not args.duration > 0:
        raise ConfigError(f"--duration must be positive, got {args.duration}")
    if args.html:
        check_output_file(args.html, "--html")
    scenario = load_scenario(args.scenario)
    meshcat = None
    if args.html:
        from pydrake.geometry import Meshcat

        meshcat = Meshcat()
    summary = run_scenario(scenario, duration_s=args.duration, meshcat=meshcat, html_path=args.html)
    for line in summary.lines():
        print(line)
    if args.html:
        print(f"replay: {args.html}")
    return 0
