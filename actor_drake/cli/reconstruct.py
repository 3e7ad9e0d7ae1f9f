"""``actor-drake reconstruct``: a dense cloud (and optionally a surface) from sparse points."""

from __future__ import annotations

import argparse

from actor_drake.cli._args import finite_float, positive_int
from actor_drake.names import RECONSTRUCTION_METHODS


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "reconstruct",
        help="dense 2048-point reconstruction from a sparse (tactile) point cloud",
        description="Reconstruct an object from a sparse PLY point cloud with the ACTOR network or the GPIS "
                    "baseline; write the dense cloud and optionally a ball-pivoting (actor) or marching-cubes "
                    "(gpis) surface.",
    )
    parser.add_argument("input", metavar="IN.ply", help="sparse point cloud (metres)")
    parser.add_argument("--out", required=True, metavar="OUT.ply", help="dense reconstruction (PLY)")
    parser.add_argument("--surface", metavar="MESH.ply", default=None, help="also write a surface mesh")
    parser.add_argument("--method", choices=RECONSTRUCTION_METHODS, default="actor")
    parser.add_argument("--category", default=None,
                        help="object category, if known (the shipped weights are told it; without one they run "
                             "as 'unknown', a few per cent worse)")
    parser.add_argument("--weights", default=None, metavar="PATH", help="network weights (default: shipped)")
    parser.add_argument("--floor-z", type=finite_float, default=None, metavar="Z",
                        help="height (m) of the table the object rests on, in the cloud's frame; give it "
                             "for tactile clouds that do not reach the object's bottom (default: the "
                             "lowest input point)")
    parser.add_argument("--canonical-aspect", action=argparse.BooleanOptionalAction, default=None,
                        help="stretch the cloud into its category's trained proportions before the network and "
                             "back after (default: on; the stretch needs --category, without one the cloud is "
                             "only turned to its principal axes)")
    parser.add_argument("--yaw-hypotheses", type=positive_int, default=None, metavar="K",
                        help="ask the network about K turns of the cloud about z and keep the answer closest "
                             "to the input (default 1)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from actor_drake.errors import ConfigError
    from actor_drake.files import atomic_paths, check_output_file
    from actor_drake.pointcloud import check_spread, read_ply, write_ply

    outputs = [check_output_file(args.out, "--out")]
    if args.surface:
        outputs.append(check_output_file(args.surface, "--surface"))
        if outputs[0].resolve() == outputs[1].resolve():
            raise ConfigError("--out and --surface name the same file")
    points, normals = read_ply(args.input, with_normals=True)
    check_spread(points, f"input point cloud {args.input}")
    if args.method == "gpis":
        from actor_drake.pointcloud import N_IN, sample_surface
        from actor_drake.reconstruction.gpis import gpis_surface

        ignored = [name for name, value in (("--floor-z", args.floor_z), ("--category", args.category),
                                            ("--weights", args.weights), ("--yaw-hypotheses", args.yaw_hypotheses),
                                            ("--canonical-aspect" if args.canonical_aspect else "--no-canonical-aspect",
                                             args.canonical_aspect))
                   if value is not None]
        if ignored:
            raise ConfigError(f"{', '.join(ignored)} apply to --method actor only")
        mesh = gpis_surface(points, normals)  # normals from the file where it has them
        dense = sample_surface(mesh, N_IN, seed=0)
    else:
        from actor_drake.reconstruction.inference import check_floor_height, reconstruct, surface_from_points

        if args.floor_z is not None:
            check_floor_height(points, args.floor_z)
        dense = reconstruct(points, category=args.category, weights=args.weights, floor_z_m=args.floor_z,
                            canonical_aspect=args.canonical_aspect, yaw_hypotheses=args.yaw_hypotheses)
        mesh = surface_from_points(dense) if args.surface else None
    with atomic_paths(*outputs) as temporaries:  # both files or neither
        write_ply(temporaries[0], dense)
        if args.surface:
            write_ply(temporaries[1], np.asarray(mesh.vertices), faces=np.asarray(mesh.faces))
    return 0
