"""``actor-drake diagram``: draw the ACTOR Diagram of a scenario as SVG (or Graphviz DOT)."""

from __future__ import annotations


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "diagram", help="draw the ACTOR diagram of a scenario",
        description="Build the full ACTOR diagram (plant, sensor, executor, planner, reconstruction, "
                    "pose estimator) for a scenario file and draw its systems and named ports.")
    parser.add_argument("--scenario", required=True, metavar="S.yaml",
                        help="an ACTOR scenario (diagrams/actor_*.yaml) or a world scenario")
    parser.add_argument("--out", required=True, metavar="F.svg", help="output file")
    parser.add_argument("--depth", type=int, default=2,
                        help="levels of sub-diagrams to expand (default 2: the action stack's systems)")
    parser.add_argument("--dot", action="store_true", help="write Graphviz DOT source instead of SVG")
    parser.set_defaults(func=run)


def run(args) -> int:
    from actor_drake.errors import ConfigError
    from actor_drake.files import check_output_file, write_text
    from actor_drake.pipeline.diagram import build_from_scenario, render_svg
    from actor_drake.pipeline.scenario import load_actor_scenario

    if args.depth < 0:
        raise ConfigError(f"--depth must be non-negative, got {args.depth}")
    out = check_output_file(args.out, "--out")
    actor = build_from_scenario(load_actor_scenario(args.scenario))
    text = (actor.diagram.GetGraphvizString(max_depth=args.depth) if args.dot
            else render_svg(actor.diagram, args.depth))
    write_text(out, text)
    systems = [s.get_name() for s in actor.diagram.GetSystems()]
    print(f"wrote {out}: {len(systems)} systems ({', '.join(systems)})")
    return 0
