"""``actor-drake objects list | make | check``: category-level objects as OBJ files."""

from __future__ import annotations

import json
import sys
import warnings

from actor_drake.cli._args import positive_float, seed


def register(subparsers) -> None:
    parser = subparsers.add_parser("objects", help="category-level objects: list, make, check")
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)

    listing = actions.add_parser("list", help="the nine test objects: category, size, faces, watertight")
    listing.set_defaults(func=run_list)

    make = actions.add_parser(
        "make", help="write a training instance (--category), a test object (--name) or a repaired user mesh (--mesh) as OBJ")
    which = make.add_mutually_exclusive_group(required=True)
    which.add_argument("--category", help="a category: bottle, can, cup, wineglass, spray, detergent")
    which.add_argument("--name", help="a test object, e.g. bottle_1 (see 'objects list')")
    which.add_argument("--mesh", help="a mesh file (OBJ, STL, PLY, GLB/glTF): repaired and placed on the table")
    make.add_argument("--seed", type=seed, help="instance of the category (default 0)")
    make.add_argument("--y-up", action="store_true", help="--mesh is y-up (ShapeNet): turn it z-up")
    make.add_argument("--height-m", type=positive_float, help="scale --mesh uniformly to this height in metres")
    make.add_argument("--out", required=True, help="output .obj path")
    make.set_defaults(func=run_make)

    check = actions.add_parser(
        "check", help="make the nine test objects, write them as OBJ and compare two samplings of each")
    check.add_argument("--out", default="out/objects", help="output folder (default out/objects)")
    check.add_argument("--points", type=int, default=2048, help="points per sampling (default 2048, the paper's N_in)")
    check.set_defaults(func=run_check)


def _describe(mesh) -> dict:
    """Size and validity of a mesh on the table, in the units the table prints."""
    return {
        "height_cm": round(100 * float(mesh.extents[2]), 2),
        "width_cm": round(100 * float(max(mesh.extents[:2])), 2),
        "faces": int(len(mesh.faces)),
        "watertight": bool(mesh.is_watertight),
    }


def _print_table(header: list[str], rows: list[list]) -> None:
    cells = [header] + [[f"{v:.2f}" if isinstance(v, float) else str(v) for v in row] for row in rows]
    widths = [max(len(row[i]) for row in cells) for i in range(len(header))]
    for row in cells:
        print("  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(row, widths))))


def run_list(args) -> int:
    from actor_drake.objects import CATEGORIES, PARAMETER_TYPES, TEST_OBJECTS, make_test_object
    from actor_drake.objects.sampling import training_range

    rows = []
    for name, category in TEST_OBJECTS.items():
        d = _describe(make_test_object(name))
        rows.append([name, category, d["height_cm"], d["width_cm"], d["faces"], "yes" if d["watertight"] else "no"])
    _print_table(["name", "category", "height_cm", "width_cm", "faces", "watertight"], rows)
    print("\ntraining categories (objects make --category CAT --seed N):")
    for category in CATEGORIES:
        cls = PARAMETER_TYPES[category]
        (h0, h1), (r0, r1) = training_range(cls, "height_m"), training_range(cls, "radius_m")
        print(f"  {category:10s} height {100 * h0:.1f}-{100 * h1:.1f} cm, body diameter {200 * r0:.1f}-{200 * r1:.1f} cm")
    return 0


def run_make(args) -> int:
    from actor_drake.errors import ConfigError
    from actor_drake.files import check_output_file
    from actor_drake.objects import make_object, make_test_object, write_obj

    if not args.out.lower().endswith(".obj"):
        raise ConfigError(f"--out must name an .obj file, got {args.out!r}")
    check_output_file(args.out, "--out")
    if args.seed is not None and args.category is None:
        raise ConfigError("--seed applies to --category only")
    if (args.y_up or args.height_m is not None) and args.mesh is None:
        raise ConfigError("--y-up and --height-m apply to --mesh only")
    if args.name is not None:
        mesh, label = make_test_object(args.name), f"test object {args.name}"
    elif args.mesh is not None:
        mesh, label = _user_mesh(args), f"mesh {args.mesh}"
    else:
        seed = 0 if args.seed is None else args.seed
        mesh, label = make_object(args.category, seed), f"{args.category} seed {seed}"
    path = write_obj(mesh, args.out)
    d = _describe(mesh)
    print(f"wrote {path}: {label}, {d['height_cm']:.1f} cm high, {d['width_cm']:.1f} cm wide, "
          f"{d['faces']} faces, {'watertight' if d['watertight'] else 'NOT watertight'}")
    return 0


def _user_mesh(args):
    """Load, repair and place a user mesh; repair warnings are printed as single lines."""
    from actor_drake.objects import load_mesh, place_on_table, shapenet_to_table

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mesh = load_mesh(args.mesh, metres=args.height_m is None)
    for warning in caught:
        print(f"actor-drake objects: warning: {warning.message}", file=sys.stderr)
    if args.y_up:
        return shapenet_to_table(mesh, args.height_m or float(mesh.extents[1]))
    if args.height_m is not None:
        mesh = mesh.copy()
        mesh.apply_scale(args.height_m / float(mesh.extents[2]))
    return place_on_table(mesh)


def run_check(args) -> int:
    """The interim main job: every test object made, written and sampled twice; the
    metrics between the two samplings measure the sampling noise floor at ``--points``."""
    from actor_drake.errors import ConfigError
    from actor_drake.files import check_output_dir, write_text
    from actor_drake.metrics import reconstruction_metrics
    from actor_drake.objects import TEST_OBJECTS, load_mesh, make_test_object, write_obj
    from actor_drake.pointcloud import sample_surface, write_ply

    if args.points < 2:
        raise ConfigError(f"--points must be at least 2, got {args.points}")
    out = check_output_dir(args.out, "--out")
    rows, summary = [], {}
    for name, category in TEST_OBJECTS.items():
        mesh = make_test_object(name)
        path = write_obj(mesh, out / f"{name}.obj")
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            reread = load_mesh(path)  # the file Drake will read, not the mesh in memory
        for warning in caught:  # a written test object should read back clean: say if not
            print(f"actor-drake objects: warning: {warning.message}", file=sys.stderr)
        first = sample_surface(reread, args.points, seed=0)
        second = sample_surface(reread, args.points, seed=1)
        write_ply(out / f"{name}_samples.ply", first)
        metrics = reconstruction_metrics(first, second)
        d = _describe(reread)
        summary[name] = {"category": category, **d, "volume_cm3": round(1e6 * float(reread.volume), 2),
                         **{key: float(value) for key, value in metrics.items()}}
        rows.append([name, category, d["height_cm"], d["width_cm"], d["faces"],
                     "yes" if d["watertight"] else "no", 1e3 * metrics["chamfer"],
                     1e3 * metrics["hausdorff"], 1e3 * metrics["emd"]])
    print(f"nine test objects, two samplings of {args.points} points each (seeds 0 and 1); distances in mm")
    _print_table(["name", "category", "height_cm", "width_cm", "faces", "watertight",
                  "chamfer_mm", "hausdorff_mm", "emd_mm"], rows)
    write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    print(f"wrote {len(rows)} OBJ files, sample PLYs and summary.json to {out}")
    return 0
