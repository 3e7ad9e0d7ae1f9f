"""``actor-drake estimate-pose``: pose (and scale) of a model cloud in a tactile cloud."""

from __future__ import annotations

import argparse

from actor_drake.names import POSE_METHODS

SEARCH_MODES = ("auto", "global", "local")


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "estimate-pose",
        help="estimate the pose (and per-axis scale) of a model in a tactile point cloud",
        description="Register a dense model cloud to a sparse tactile (scene) cloud. Prints JSON with "
                    "rotation (3x3), translation (3, metres) and scale (3), mapping model points o into "
                    "the scene as s = R (S * o) + t, plus iterations, residual (metres), converged, the "
                    "number of hypotheses tried and a confidence (residual, inlier fraction). Without "
                    "--init a global search over turns about the vertical (and tilts) finds the start.",
    )
    parser.add_argument("--scene", required=True, help="tactile point cloud, PLY")
    parser.add_argument("--model", required=True, help="object point cloud in its own frame, PLY")
    parser.add_argument("--method", choices=POSE_METHODS, default="tiqf", help="estimator (default: tiqf)")
    parser.add_argument("--scale", action="store_true", help="also estimate per-axis scale (category level)")
    parser.add_argument("--init", metavar="POSE.json",
                        help="initial pose: JSON with rotation (3x3), translation (3) and optional scale (3)")
    parser.add_argument("--search", choices=SEARCH_MODES, default="auto",
                        help="global initialisation: auto (default: on without --init, off with it), "
                             "global (search around --init too) or local (refine from the start only)")
    parser.add_argument("--support-z", type=float, metavar="Z_M",
                        help="height (metres, scene z up) of the table the object stands on: the global "
                             "search rests its starts on it")
    parser.set_defaults(func=run)


def read_initial_pose(path: str) -> dict:
    """Keyword arguments ``initial_rotation``/``_translation``/``_scale`` from a JSON file."""
    import json

    from actor_drake.errors import EstimationError
    from actor_drake.files import read_text

    text = read_text(path, "--init")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise EstimationError(f"{path} is not valid JSON ({error.msg} at line {error.lineno})") from None
    if not isinstance(data, dict) or "rotation" not in data or "translation" not in data:
        raise EstimationError(f"{path} must be a JSON object with 'rotation' and 'translation'")
    initial = {}
    for key in ("rotation", "translation", "scale"):
        if key in data:
            try:
                initial[f"initial_{key}"] = [[float(v) for v in row] for row in data[key]] if key == "rotation" \
                    else [float(v) for v in data[key]]
            except (TypeError, ValueError):
                raise EstimationError(f"{path}: '{key}' must hold numbers") from None
    return initial


def run(args: argparse.Namespace) -> int:
    import json

    from actor_drake.estimation import GlobalInitConfig, estimate_pose
    from actor_drake.pointcloud import read_ply

    initial = read_initial_pose(args.init) if args.init else {}
    scene = read_ply(args.scene)
    model = read_ply(args.model)
    search = args.search == "global" or (args.search == "auto" and not args.init)
    estimate = estimate_pose(scene, model, args.method, args.scale, **initial,
                             initialization=GlobalInitConfig() if search else None, support_z_m=args.support_z)
    print(json.dumps({"method": args.method, **estimate.to_dict()}, indent=2))
    return 0
