"""``actor-drake metrics A.ply B.ply``: Chamfer, Hausdorff and EMD (metres) and the F-score at
5 and 10 mm (``fscore_5mm``, ``fscore_10mm``: fractions 0..1) as JSON."""

import json


def register(subparsers) -> None:
    parser = subparsers.add_parser("metrics", help="Chamfer, Hausdorff and EMD (metres) and F-score at 5 and 10 mm (fractions) "
                                                 "between two point clouds (JSON)")
    parser.add_argument("a", help="first point cloud (PLY)")
    parser.add_argument("b", help="second point cloud (PLY)")
    parser.add_argument("--approx-emd", action="store_true",
                        help="use the fast entropic approximation of EMD instead of the exact assignment")
    parser.set_defaults(func=run)


def run(args) -> int:
    from actor_drake.metrics import reconstruction_metrics
    from actor_drake.pointcloud import as_points, read_ply

    a = as_points(read_ply(args.a), f"point cloud {args.a}")
    b = as_points(read_ply(args.b), f"point cloud {args.b}")
    result = reconstruction_metrics(a, b, exact_emd=False if args.approx_emd else None)
    result.update({"num_points_a": len(a), "num_points_b": len(b)})
    print(json.dumps(result, indent=2))
    return 0
