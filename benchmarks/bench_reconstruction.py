"""Reconstruction benchmark: ACTOR against GPIS, the convex hull of the input points and the
raw input, on the nine test objects and on instances of the generator families held out of
training; Chamfer, Hausdorff and EMD against 2048 surface points; plus CPU inference latency
and training throughput.

    python -m benchmarks reconstruction            # full protocol (exact EMD, 5 clouds; 3 clouds
                                                   # took 33 min on the busy 2-core machine)
    python -m benchmarks.bench_reconstruction --quick [--json out.json] [--weights PATH]
    python -m benchmarks.bench_reconstruction --latency     # the inference time alone, against 20 and 10 ms
    python -m benchmarks.bench_reconstruction --training    # the training throughput alone (steps/s)
    python -m benchmarks.bench_reconstruction --aspect-ab [--yaw-hypotheses N] [--explored DIR]
        # ACTOR without and with the aspect canonicalisation (as shipped), beside the hull (no GPIS)
    python -m benchmarks.bench_reconstruction --weights-ab CANDIDATE.pt [--family-instances 4] [--explored DIR]
        # the shipped weights against a candidate file on the same clouds, beside the hull; with
        # --explored also the category-level pose error each file's reconstruction leads to
    python -m benchmarks.bench_reconstruction --snap-ab [--family-instances 4] [--explored DIR]
        # reconstruct without and with its snap onto the measured points, beside the hull
    python -m benchmarks.bench_reconstruction --spread-ab [--family-instances 4] [--explored DIR]
        # reconstruct without and with its even spread of the network's points, beside the hull
    python -m benchmarks.bench_reconstruction --category-ab [--family-instances 4] [--explored DIR]
        # a category-conditioned file not told the category (None) against told it, beside the hull
    python -m benchmarks.bench_reconstruction --quick --no-canonical-aspect | --yaw-hypotheses N
        # every table with ACTOR run without the canonicalisation, or with N yaw hypotheses

Clouds (100 to 120 points, at a random yaw each) are tactile-like: voxel-grid subsampling of
the surface a gripper reaches (not facing down, visible from outside) above a height:
``robot`` reach starts at ``REACH_FLOOR_M`` (35 mm, the simulated UR5's lowest contacts),
``base`` reach at 5 mm (clouds that reach the base, as a robot with other fingers could);
``top`` reach (not run by default: ``--reaches robot base top``) from half the object's
height up, as NBT's clouds of the wine glass are (its stem is out of the gripper's reach).
``patches`` reach (not run by default) takes the robot's reach but only 3 to 8 contact
patches of 10 to 25 mm radius of it (``dataset.patch_input``), clustered as the explore
job's clouds are, where the others spread their points over the whole reachable surface.
ACTOR is told the table's height (z = 0, as in a scene); GPIS gets the points (and estimates
normals), as in the paper; the hull is sampled uniformly on its surface (2048 points); the
input is scored as it is. ``actor`` is the network's output alone, ``actor+input`` what
``reconstruct`` returns by default: the same output spread more evenly within its tangent
planes (``inference.SPREAD_EVENLY``), its points near the measured ones snapped onto their
planes (``inference.SNAP_TO_MEASURED``) and the input points swapped in for the output points
they are matched to (``inference.MERGE_INPUT``).
The paper reports 45 %, 23.5 % and 28 % lower CD, HD and EMD for ACTOR than for GPIS.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from actor_drake.reconstruction.dataset import ROBOT_REACH_FLOOR_M as REACH_FLOOR_M

PAPER_IMPROVEMENT_PERCENT = {"chamfer": 45.0, "hausdorff": 23.5, "emd": 28.0}
METRICS = ("chamfer", "hausdorff", "emd")
METHODS = ("actor", "actor+input", "gpis", "hull", "input")
#: Lowest contact height (m above the table) of each kind of cloud.
REACH_FLOORS_M = {"robot": REACH_FLOOR_M, "base": 0.005}
#: The ``top`` reach starts at this share of the object's height.
TOP_REACH_HEIGHT_FRACTION = 0.5
REACHES = (*REACH_FLOORS_M, "top", "patches")


def reach_floor_m(reach: str, mesh) -> float:
    """Lowest contact height (m above the table) of a cloud of ``reach`` on ``mesh``."""
    if reach == "top":
        return TOP_REACH_HEIGHT_FRACTION * float(np.ptp(np.asarray(mesh.vertices)[:, 2]))
    return REACH_FLOORS_M["robot" if reach == "patches" else reach]
#: Seeds of the held-out family instances benchmarked (apart from the training run's
#: validation seeds, though neither is ever trained on).
FAMILY_SEED_START = 3_000_000


def benchmark_objects(sets=("test", "families"), family_instances: int = 1) -> list[tuple[str, str, str, object]]:
    """``(name, category, set, mesh)``: the nine test objects and ``family_instances``
    instances of each category's held-out family."""
    from actor_drake.objects import CATEGORIES, TEST_OBJECTS, make_test_object
    from actor_drake.objects.families import HELD_OUT_FAMILIES, make_family_object

    objects = []
    if "test" in sets:
        objects += [(name, category, "test", make_test_object(name)) for name, category in TEST_OBJECTS.items()]
    if "families" in sets:
        for category in CATEGORIES:
            family = HELD_OUT_FAMILIES[category]
            for k in range(family_instances):
                objects.append((f"{category}/{family}#{k}", category, "families",
                                make_family_object(category, FAMILY_SEED_START + k, family)))
    return objects


def tactile_clouds(mesh, key: str, n_clouds: int, seed: int, reach_floor_m: float = REACH_FLOOR_M,
                   patches: bool = False):
    """Ground truth (2048 points) of ``mesh`` and ``n_clouds`` tactile-like clouds of 100 to
    120 points from ``reach_floor_m`` up, each pair at its own random yaw; with ``patches``
    from a few contact patches (the training data's patch ranges) rather than all over."""
    from actor_drake.pointcloud import sample_surface
    from actor_drake.reconstruction.dataset import (DatasetConfig, patch_input, reachable_mask, tactile_like_input,
                                                    yaw_rotation)

    if isinstance(mesh, str):
        from actor_drake.objects import make_test_object

        key, mesh = mesh, make_test_object(mesh)
    points, normals = sample_surface(mesh, 2048, seed=seed, return_normals=True)
    mask = reachable_mask(mesh, points, normals, reach_floor_m, -0.5)
    rng = np.random.default_rng([seed, sum(map(ord, key)), int(round(1e4 * reach_floor_m))] + [1] * patches)
    ranges = DatasetConfig()
    for _ in range(n_clouds):
        rotation = yaw_rotation(rng.uniform(0, 2 * np.pi))
        n = int(rng.integers(100, 121))
        if patches:
            count = int(rng.integers(ranges.tactile_patch_count_range[0], ranges.tactile_patch_count_range[1] + 1))
            sparse = patch_input(points, mask, n, count, rng.uniform(*ranges.tactile_patch_radius_range_m), rng)
        else:
            sparse = tactile_like_input(points, mask, n, rng)
        yield points @ rotation.T, sparse @ rotation.T


def reconstructions(sparse: np.ndarray, category: str, weights, index: int,
                    canonical_aspect: bool | None = None,
                    yaw_hypotheses: int | None = None) -> dict[str, np.ndarray]:
    """Every method's dense cloud of one sparse cloud (metres); ACTOR runs with
    ``canonical_aspect`` and ``yaw_hypotheses`` (None: ``reconstruct``'s defaults), the
    ``actor`` column without the refinements after the network (spread, snap, merge)."""
    from actor_drake.reconstruction.baselines import hull_reconstruct, input_reconstruct
    from actor_drake.reconstruction.gpis import gpis_reconstruct
    from actor_drake.reconstruction.inference import reconstruct

    options = dict(canonical_aspect=canonical_aspect, yaw_hypotheses=yaw_hypotheses)
    actor = reconstruct(sparse, category=category, weights=weights, floor_z_m=0.0, merge=False, snap=False,
                        spread=False, **options)
    shipped = reconstruct(sparse, category=category, weights=weights, floor_z_m=0.0, **options)
    return {"actor": actor, "actor+input": shipped, "gpis": gpis_reconstruct(sparse, seed=index),
            "hull": hull_reconstruct(sparse, seed=index), "input": input_reconstruct(sparse)}


def explored_clouds(directory, seed: int = 0):
    """``(name, category, truth, sparse)`` of the episodes recorded by
    :mod:`benchmarks.explored_clouds`, each cloud cut to a random 100 to 120 points when
    larger (as ``evaluate`` cuts them)."""
    from actor_drake.pipeline.evaluate import reconstruction_cloud
    from benchmarks.explored_clouds import load

    for name, category, points, truth in load(directory):
        rng = np.random.default_rng([seed, sum(map(ord, name))])
        sparse, _, _ = reconstruction_cloud(points, np.zeros_like(points), rng)
        yield name, category, truth, sparse


def _score(records: list, base: dict, sparse, truth, category, weights, index, exact_emd,
           canonical_aspect: bool | None = None, yaw_hypotheses: int | None = None) -> None:
    from actor_drake.metrics import chamfer, emd, hausdorff

    for method, dense in reconstructions(sparse, category, weights, index, canonical_aspect, yaw_hypotheses).items():
        records.append({**base, "category": category, "cloud": index, "method": method, "n_points": len(sparse),
                        "chamfer": chamfer(dense, truth), "hausdorff": hausdorff(dense, truth),
                        "emd": emd(dense, truth, exact=exact_emd)})


def evaluate(n_clouds: int = 5, exact_emd: bool = True, weights=None, seed: int = 0, sets=("test", "families"),
             reaches=tuple(REACH_FLOORS_M), family_instances: int = 1, explored=None,
             canonical_aspect: bool | None = None, yaw_hypotheses: int | None = None) -> list[dict]:
    """One record per (object, reach, cloud, method) with the three metrics in metres; with
    ``explored`` (a directory of recorded episodes) also set ``explored``, reach ``robot``."""
    records = []
    for name, category, subset, reach, index, truth, sparse in benchmark_clouds(n_clouds, seed, sets, reaches,
                                                                                family_instances, explored):
        _score(records, {"object": name, "set": subset, "reach": reach}, sparse, truth, category, weights, index,
               exact_emd, canonical_aspect, yaw_hypotheses)
    return records


#: Explored clouds of fewer points are too few for any method and are left out.
MIN_EXPLORED_POINTS = 10


def benchmark_clouds(n_clouds: int, seed: int, sets, reaches, family_instances: int, explored=None):
    """``(name, category, set, reach, index, truth, sparse)`` of every cloud scored: each
    object's tactile clouds per reach, then the explore job's recorded clouds (set
    ``explored``, reach ``robot``) with ``explored``, those of fewer than
    :data:`MIN_EXPLORED_POINTS` left out."""
    for name, category, subset, mesh in benchmark_objects(sets, family_instances):
        for reach in reaches:
            for index, (truth, sparse) in enumerate(tactile_clouds(mesh, name, n_clouds, seed, reach_floor_m(reach, mesh),
                                                                   patches=reach == "patches")):
                yield name, category, subset, reach, index, truth, sparse
    if explored is not None:
        for name, category, truth, sparse in explored_clouds(explored, seed):
            if len(sparse) >= MIN_EXPLORED_POINTS:
                yield name, category, "explored", "robot", 0, truth, sparse


#: The A/B tables: two runs of ACTOR (as ``reconstruct`` returns, the input merged) on the same
#: clouds beside the hull. ``--aspect-ab``: without the aspect canonicalisation against with it
#: (``reconstruct``'s default turns unless told); ``--snap-ab``: without and with the snap;
#: ``--weights-ab FILE``: the weights against FILE's; ``--category-ab``: not told the category
#: against told it.
def aspect_runs(weights=None, yaw_hypotheses: int | None = None) -> dict:
    """The runs of ``--aspect-ab``: ``no canonical`` (one turn) and ``canonical`` (with
    ``yaw_hypotheses`` turns, None: ``reconstruct``'s default), functions of (sparse, category)."""
    from actor_drake.reconstruction.inference import reconstruct

    def run(**options):
        return lambda sparse, category: reconstruct(sparse, category, weights=weights, floor_z_m=0.0, merge=True,
                                                    **options)

    return {"no canonical": run(canonical_aspect=False, yaw_hypotheses=1),
            "canonical": run(canonical_aspect=True, yaw_hypotheses=yaw_hypotheses)}


def snap_runs(weights=None) -> dict:
    """The runs of ``--snap-ab``: ``no snap`` and ``snap`` (as shipped), both merging the input."""
    from actor_drake.reconstruction.inference import reconstruct

    def run(snap):
        return lambda sparse, category: reconstruct(sparse, category, weights=weights, floor_z_m=0.0, snap=snap)

    return {"no snap": run(False), "snap": run(True)}


def spread_runs(weights=None) -> dict:
    """The runs of ``--spread-ab``: ``no spread`` and ``spread`` (as shipped), both snapping and
    merging the input."""
    from actor_drake.reconstruction.inference import reconstruct

    def run(spread):
        return lambda sparse, category: reconstruct(sparse, category, weights=weights, floor_z_m=0.0, spread=spread)

    return {"no spread": run(False), "spread": run(True)}


def category_runs(weights=None) -> dict:
    """The runs of ``--category-ab``: ``unknown`` (``reconstruct(points, None)``, as the CLI runs
    without ``--category``) and ``told`` (the object's category), both as ``reconstruct`` runs
    by default."""
    from actor_drake.reconstruction.inference import reconstruct

    return {"unknown": lambda sparse, category: reconstruct(sparse, None, weights=weights, floor_z_m=0.0),
            "told": lambda sparse, category: reconstruct(sparse, category, weights=weights, floor_z_m=0.0)}


def weights_runs(weights, candidate) -> dict:
    """The runs of ``--weights-ab``: ``weights`` (None: the shipped file) and ``candidate``,
    both as ``reconstruct`` runs by default."""
    from actor_drake.reconstruction.inference import reconstruct

    def run(path):
        return lambda sparse, category: reconstruct(sparse, category, weights=path, floor_z_m=0.0)

    return {"reference": run(weights), "candidate": run(candidate)}


def ab_records(n_clouds: int, runs: dict, seed: int = 0, sets=("test", "families"), reaches=tuple(REACH_FLOORS_M),
               family_instances: int = 1, exact_emd: bool = False, explored=None) -> list[dict]:
    """One record per (object, reach, cloud, method: each of ``runs``, then ``hull``), on the
    same clouds as :func:`evaluate` (and the explore job's, with ``explored``)."""
    from actor_drake.metrics import chamfer, emd
    from actor_drake.reconstruction.baselines import hull_reconstruct

    records = []
    for name, category, subset, reach, index, truth, sparse in benchmark_clouds(n_clouds, seed, sets, reaches,
                                                                                family_instances, explored):
        methods = {**{m: (lambda run=run: run(sparse, category)) for m, run in runs.items()},
                   "hull": lambda: hull_reconstruct(sparse, seed=index)}
        for method, run in methods.items():
            start = time.perf_counter()
            cloud = run()
            seconds = time.perf_counter() - start
            records.append({"object": name, "set": subset, "reach": reach, "cloud": index,
                            "method": method, "chamfer": chamfer(cloud, truth),
                            "emd": emd(cloud, truth, exact=exact_emd), "seconds": seconds})
    return records


def explored_pose_errors(directory, weights_by_name: dict) -> list[dict]:
    """Per explore-job cloud and weights file (``{name: path or None}``): the Chamfer of the
    reconstruction of the whole cloud and its category-level pose error as ``explore``
    measures it: the reconstruction in its footprint frame, placed on the touches by TIQF
    with scale behind the global initialisation resting its starts on the table (z = 0), as
    explore's estimator does, scored by the mean distance from the true surface to it
    (``metrics.pose.placement_error``). The recorded clouds carry no occupancy grid, so the
    initialisation's free-space term is off (explore's own numbers may differ a little; for
    the can's seed-0 cloud they agree). ``in_place``: the same error of the reconstruction
    where ``reconstruct`` put it (it is made in the scene's frame): what the pose estimate
    should not make worse. Clouds of fewer than :data:`MIN_EXPLORED_POINTS` are left out; an
    estimate that fails scores NaN."""
    from actor_drake.errors import ActorError
    from actor_drake.estimation.initialization import GlobalInitConfig
    from actor_drake.estimation.methods import estimate_pose
    from actor_drake.metrics import chamfer
    from actor_drake.metrics.pose import placement_error
    from actor_drake.pipeline.diagram import ReconstructionFrame
    from actor_drake.reconstruction.inference import reconstruct
    from benchmarks.explored_clouds import load

    records = []
    for name, category, points, truth in load(directory):
        if len(points) < MIN_EXPLORED_POINTS:
            continue
        for method, weights in weights_by_name.items():
            dense = reconstruct(points, category, weights=weights, floor_z_m=0.0)
            dense_R = dense - ReconstructionFrame.frame_origin_W(dense)
            try:
                placed = estimate_pose(points, dense_R, "tiqf", estimate_scale=True, initialization=GlobalInitConfig(),
                                       support_z_m=0.0).transform(dense_R)
                error = placement_error(truth, placed)
            except ActorError:
                error = float("nan")
            records.append({"object": name, "method": method, "chamfer": chamfer(dense, truth), "adi": error,
                            "in_place": placement_error(truth, dense)})
    return records


def print_pose_table(records: list[dict]) -> dict:
    """Each cloud's Chamfer, category-level pose error and in-place error per weights file,
    their means and medians, and on how many clouds the second file's pose error is lower;
    returns the means and medians."""
    methods = list(dict.fromkeys(r["method"] for r in records))
    objects = list(dict.fromkeys(r["object"] for r in records))
    value = {(r["object"], r["method"]): r for r in records}
    print("\n== explored: reconstruction of the whole cloud and its category-level pose error (TIQF with scale "
          "behind the global initialisation on the table, without free space); mm ==")
    columns = [("CD", "chamfer"), ("ADI", "adi"), ("in place", "in_place")]
    print(f"{'cloud':<26}" + "".join(f"{label + ' ' + m:>{len(label) + 13}}" for label, _ in columns for m in methods))
    for o in objects:
        print(f"{o:<26}" + "".join(f"{1e3 * value[o, m][key]:>{len(label) + 13}.2f}" for label, key in columns
                                   for m in methods))
    summary = {}
    for name, reduce in (("mean", np.nanmean), ("median", np.nanmedian)):
        summary[name] = {m: {key: float(reduce([value[o, m][key] for o in objects])) for _, key in columns}
                         for m in methods}
        print(f"{name:<26}" + "".join(f"{1e3 * summary[name][m][key]:>{len(label) + 13}.2f}" for label, key in columns
                                      for m in methods))
    first, second = methods
    lower = sum(value[o, second]["adi"] < value[o, first]["adi"] for o in objects)
    failed = {m: sum(not np.isfinite(value[o, m]["adi"]) for o in objects) for m in methods}
    print(f"  {second} against {first}: pose error lower on {lower} of {len(objects)} clouds; estimates that failed: "
          + ", ".join(f"{m} {n}" for m, n in failed.items()))
    return summary


def print_ab_tables(records: list[dict], description: str) -> dict:
    """Per (set, reach): each object's mean Chamfer and EMD per method, the means, and how
    many objects each ACTOR run loses to the hull on (Chamfer); returns the means."""
    methods = list(dict.fromkeys(r["method"] for r in records))
    first, second = [m for m in methods if m != "hull"]
    means = {}
    groups = sorted({(r["set"], r["reach"]) for r in records}, key=lambda g: (g[0] != "test", g))
    for subset, reach in groups:
        rows = [r for r in records if r["set"] == subset and r["reach"] == reach]
        objects = list(dict.fromkeys(r["object"] for r in rows))
        table = {o: {m: {k: float(np.mean([r[k] for r in rows if r["object"] == o and r["method"] == m]))
                         for k in ("chamfer", "emd")} for m in methods} for o in objects}
        print(f"\n== {subset}/{reach}: {description}; mm ==")
        print(f"{'object':<26}" + "".join(f"{'CD ' + m:>15}" for m in methods)
              + "".join(f"{'EMD ' + m:>16}" for m in methods))
        for o in objects:
            print(f"{o:<26}" + "".join(f"{1e3 * table[o][m]['chamfer']:>15.2f}" for m in methods)
                  + "".join(f"{1e3 * table[o][m]['emd']:>16.2f}" for m in methods))
        mean = {m: {k: float(np.mean([table[o][m][k] for o in objects])) for k in ("chamfer", "emd")}
                for m in methods}
        print(f"{'mean':<26}" + "".join(f"{1e3 * mean[m]['chamfer']:>15.2f}" for m in methods)
              + "".join(f"{1e3 * mean[m]['emd']:>16.2f}" for m in methods))
        for m in (first, second):
            losing = sum(table[o][m]["chamfer"] > table[o]["hull"]["chamfer"] for o in objects)
            worst = min(_reduction(table[o][m]["chamfer"], table[o]["hull"]["chamfer"]) for o in objects)
            print(f"  {m:>11}: CD {_reduction(mean[m]['chamfer'], mean['hull']['chamfer']):.1f} % below the hull "
                  f"on average, worst object {worst:.1f} %; loses to the hull on {losing} of {len(objects)} objects")
        better = sum(table[o][second]["chamfer"] < table[o][first]["chamfer"] for o in objects)
        print(f"  {second} against {first}: CD {_reduction(mean[second]['chamfer'], mean[first]['chamfer']):.1f} % "
              f"lower, EMD {_reduction(mean[second]['emd'], mean[first]['emd']):.1f} % lower (mean of objects); "
              f"lower CD on {better} of {len(objects)} objects")
        means[f"{subset}/{reach}"] = mean
    seconds = {m: float(np.median([r["seconds"] for r in records if r["method"] == m])) for m in (first, second)}
    print(f"\ntime per reconstruction (median over the clouds, merging included): {first} "
          f"{1e3 * seconds[first]:.1f} ms, {second} {1e3 * seconds[second]:.1f} ms")
    means["seconds"] = seconds
    return means


def _reduction(value: float, baseline: float) -> float:
    return 100.0 * (1.0 - value / baseline)


def _mean_rows(rows: list[dict], key) -> dict:
    """``{key(row): {method: {metric: mean}}}`` over the rows."""
    values: dict = {}
    for r in rows:
        values.setdefault(key(r), {}).setdefault(r["method"], []).append([r[m] for m in METRICS])
    return {name: {method: dict(zip(METRICS, map(float, np.mean(v, axis=0)))) for method, v in methods.items()}
            for name, methods in values.items()}


def summarize(records: list[dict]) -> dict:
    """Per (set, reach): mean metrics per object and method, the means over objects, ACTOR's
    reduction (%) against GPIS and the hull of those means, and its smallest per-object one.
    The explore job's clouds are listed one per episode (``<object>_seed<N>``); their smallest
    per-object reduction is of each object's mean over its episodes, as the tactile-like
    clouds' is of each object's mean over its clouds, and ``..._worst_cloud_percent`` holds
    the smallest over single episodes."""
    from benchmarks.explored_clouds import episode_object

    groups: dict = {}
    for r in records:
        groups.setdefault(f"{r['set']}/{r['reach']}", []).append(r)
    summary = {}
    for group, rows in groups.items():
        table = _mean_rows(rows, lambda r: r["object"])
        explored = group.startswith("explored/")
        by_object = _mean_rows(rows, lambda r: episode_object(r["object"])) if explored else table
        methods = [m for m in METHODS if all(m in table[o] for o in table)]
        overall = {method: {m: float(np.mean([table[o][method][m] for o in table])) for m in METRICS}
                   for method in methods}
        entry = {"per_object": table, "overall": overall, "categories": {r["object"]: r["category"] for r in rows}}
        for actor in ("actor", "actor+input"):
            for baseline in ("gpis", "hull"):
                entry[f"{actor}_vs_{baseline}_percent"] = {
                    m: _reduction(overall[actor][m], overall[baseline][m]) for m in METRICS}
                for label, means in (("object", by_object), ("cloud", table)):
                    entry[f"{actor}_vs_{baseline}_worst_{label}_percent"] = {
                        m: min(_reduction(means[o][actor][m], means[o][baseline][m]) for o in means) for m in METRICS}
        summary[group] = entry
    return summary


def done_when(summary: dict, actor: str = "actor") -> list[tuple[str, float, float, bool]]:
    """The issue's targets, ``(target, measured %, required %, met)``, for every group present."""
    checks = []
    for group, entry in summary.items():
        vs_gpis, worst_gpis = entry[f"{actor}_vs_gpis_percent"], entry[f"{actor}_vs_gpis_worst_object_percent"]
        vs_hull, worst_hull = entry[f"{actor}_vs_hull_percent"], entry[f"{actor}_vs_hull_worst_object_percent"]
        if group.endswith("/robot"):
            checks += [(f"{group}: CD below GPIS on average", vs_gpis["chamfer"], 45.0),
                       (f"{group}: CD below GPIS on every object", worst_gpis["chamfer"], 25.0),
                       (f"{group}: EMD below GPIS on average", vs_gpis["emd"], 20.0)]
        elif group.endswith("/base"):
            checks += [(f"{group}: CD below the hull on every object", worst_hull["chamfer"], 0.0),
                       (f"{group}: CD below the hull on average", vs_hull["chamfer"], 10.0),
                       (f"{group}: EMD no worse than GPIS's", vs_gpis["emd"], 0.0)]
    return [(label, measured, required, measured >= required) for label, measured, required in checks]


#: Bounds on one reconstruction from 120 points on the CPU: the reconstruction issue's, and
#: the stricter one the benchmarks started with.
INFERENCE_TARGETS_S = (0.020, 0.010)


def inference_latency_s(weights=None, repeats: int = 20) -> dict:
    """Median time of one ``reconstruct`` call on a 120-point cloud, of the network's
    forward pass alone (the baseline: what is left is the call's own overhead), of the two
    refinements alone on the network's output (the spread, the snap), and of GPIS."""
    import torch

    from actor_drake.objects import make_test_object
    from actor_drake.pointcloud import sample_surface
    from actor_drake.reconstruction.gpis import gpis_reconstruct
    from actor_drake.reconstruction.inference import load_model, reconstruct
    from actor_drake.reconstruction.refine import snap_to_measured, spread_evenly

    sparse = sample_surface(make_test_object("bottle_1"), 120, seed=0)
    reconstruct(sparse, weights=weights, floor_z_m=0.0)  # load and warm up
    raw = reconstruct(sparse, weights=weights, floor_z_m=0.0, spread=False, snap=False, merge=False)
    net = load_model(weights).net
    x = torch.rand(1, len(sparse), 3)
    stages = {"actor": lambda: reconstruct(sparse, weights=weights, floor_z_m=0.0),
              "forward": lambda: net(x), "spread": lambda: spread_evenly(raw),
              "snap": lambda: snap_to_measured(raw, sparse)}
    timings = {name: [] for name in stages}
    with torch.no_grad():
        for _ in range(repeats):  # interleaved, so a slow spell of the machine touches every stage
            for name, stage in stages.items():
                start = time.perf_counter()
                stage()
                timings[name].append(time.perf_counter() - start)
    start = time.perf_counter()
    gpis_reconstruct(sparse)
    return {**{f"{name}_median_s": float(np.median(t)) for name, t in timings.items()},
            "num_points": len(sparse), "threads": torch.get_num_threads(), "gpis_s": time.perf_counter() - start}


def training_steps_per_s(steps: int = 8) -> dict:
    """Training throughput of the paper network (batch 8, 120 input points, one thread),
    with the KD-tree Chamfer the CPU uses and the brute-force one a GPU would use, and with
    the sliced-Wasserstein coverage term added to the KD-tree Chamfer."""
    import torch

    from actor_drake.reconstruction.network import ActorNet
    from actor_drake.reconstruction.train import TrainConfig, training_loss

    torch.set_num_threads(1)
    torch.manual_seed(0)
    net = ActorNet().train()
    optimiser = torch.optim.Adam(net.parameters(), lr=1e-4)
    x, y = torch.rand(8, 120, 3), torch.rand(8, 2048, 3)
    result = {}
    configs = {"kdtree": TrainConfig(chamfer_method="kdtree"), "cdist": TrainConfig(chamfer_method="cdist"),
               "kdtree+sliced": TrainConfig(chamfer_method="kdtree", sliced_wasserstein_weight=1.0)}
    for label, config in configs.items():
        for i in range(steps + 1):
            if i == 1:  # first step excluded (allocation)
                start = time.perf_counter()
            loss = training_loss(net(x), y, config, i)["total"]
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
        result[f"{label}_steps_per_s"] = steps / (time.perf_counter() - start)
    return result


def print_tables(summary: dict, exact_emd: bool) -> None:
    for group, entry in summary.items():
        subset, reach = group.split("/")
        title = {"test": "test objects", "families": "held-out generator families",
                 "explored": "test objects, clouds from the explore job (NBT, 20 actions)"}[subset]
        floor = (f"{100 * TOP_REACH_HEIGHT_FRACTION:.0f} % of the height" if reach == "top"
                 else f"{1e3 * REACH_FLOORS_M['robot' if reach == 'patches' else reach]:.0f} mm")
        where = "" if subset == "explored" else (f", clouds from {floor} up ({reach} reach)" if reach != "patches" else
                                                 f", contact patches from {floor} up (patches reach)")
        print(f"\n== {title}{where}; mm ==")
        columns = [("CD", m) for m in METHODS] + [("EMD", m) for m in ("actor", "gpis", "hull")] + [
            ("HD", m) for m in ("actor", "gpis")]
        print(f"{'object':<26}" + "".join(f"{k + ' ' + m:>15}" for k, m in columns))
        metric = {"CD": "chamfer", "EMD": "emd", "HD": "hausdorff"}
        for obj, methods in entry["per_object"].items():
            print(f"{obj:<26}" + "".join(f"{1e3 * methods[m][metric[k]]:>15.2f}" for k, m in columns))
        print(f"{'mean':<26}" + "".join(f"{1e3 * entry['overall'][m][metric[k]]:>15.2f}" for k, m in columns))
        for actor in ("actor", "actor+input"):
            for baseline in ("gpis", "hull"):
                mean, worst = entry[f"{actor}_vs_{baseline}_percent"], entry[f"{actor}_vs_{baseline}_worst_object_percent"]
                if subset == "explored":  # one row per episode: the worst episode beside the worst object
                    cloud = entry[f"{actor}_vs_{baseline}_worst_cloud_percent"]
                    print(f"  {actor:>11} below {baseline:<4} (mean of episodes | worst object | worst episode): "
                          + ", ".join(f"{m} {mean[m]:6.1f} % | {worst[m]:6.1f} % | {cloud[m]:6.1f} %" for m in METRICS))
                    continue
                print(f"  {actor:>11} below {baseline:<4} (mean of objects | worst object): "
                      + ", ".join(f"{m} {mean[m]:6.1f} % | {worst[m]:6.1f} %" for m in METRICS))
        if subset == "test" and reach == "robot":
            print("  paper (ACTOR below GPIS): " + ", ".join(f"{m} {PAPER_IMPROVEMENT_PERCENT[m]:.1f} %" for m in METRICS)
                  + ("" if exact_emd else "  [EMD approximate: block assignment]"))


def _print_latency(latency: dict) -> None:
    print(f"\ninference on the CPU ({latency['num_points']} points, {latency['threads']} torch thread(s)): "
          f"ACTOR {1e3 * latency['actor_median_s']:.1f} ms (median), of which the network's forward pass "
          f"{1e3 * latency['forward_median_s']:.1f} ms, the spread {1e3 * latency['spread_median_s']:.1f} ms, the snap "
          f"{1e3 * latency['snap_median_s']:.1f} ms; "
          + "".join(f"target {1e3 * bound:.0f} ms: {'MET' if latency['actor_median_s'] <= bound else 'MISSED'}; "
                    for bound in INFERENCE_TARGETS_S) +
          f"GPIS {1e3 * latency['gpis_s']:.0f} ms")


def _print_training(training: dict) -> None:
    print(f"training, batch 8, one thread: {training['kdtree_steps_per_s']:.2f} steps/s with the KD-tree Chamfer, "
          f"{training['kdtree+sliced_steps_per_s']:.2f} with the sliced-Wasserstein term added, "
          f"{training['cdist_steps_per_s']:.2f} with brute-force cdist")


#: What every A/B table scores, in the flags' help.
AB_CLOUDS = " (3 clouds per object and reach unless --clouds; approximate EMD)"


def main(argv: list[str] | None = None) -> dict:
    from actor_drake.cli._args import add_test_time_options

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2 clouds per object and approximate EMD")
    parser.add_argument("--clouds", type=int, default=None, help="clouds per object and reach (default 5)")
    parser.add_argument("--sets", nargs="+", choices=("test", "families"), default=("test", "families"))
    parser.add_argument("--reaches", nargs="+", choices=REACHES, default=tuple(REACH_FLOORS_M))
    parser.add_argument("--family-instances", type=int, default=1, help="instances of each held-out family")
    parser.add_argument("--explored", default=None, metavar="DIR",
                        help="also score the explore job's clouds recorded by benchmarks.explored_clouds in DIR")
    parser.add_argument("--weights", default=None)
    parser.add_argument("--json", default=None, metavar="PATH", help="also write all records and the summary")
    parser.add_argument("--latency", action="store_true", help="only the inference latency")
    parser.add_argument("--training", action="store_true", help="only the training throughput (8 timed steps each)")
    parser.add_argument("--aspect-ab", action="store_true",
                        help="only ACTOR without and with the aspect canonicalisation (as shipped; with "
                             "--yaw-hypotheses turns), beside the hull" + AB_CLOUDS)
    parser.add_argument("--snap-ab", action="store_true",
                        help="only ACTOR without and with the snap onto the measured points' planes (both merge), "
                             "beside the hull" + AB_CLOUDS)
    parser.add_argument("--spread-ab", action="store_true",
                        help="only ACTOR without and with the even spread of the network's points (both snap and "
                             "merge), beside the hull" + AB_CLOUDS)
    parser.add_argument("--category-ab", action="store_true",
                        help="only ACTOR with --weights (default: shipped, which must be category-conditioned) not "
                             "told the category against told it, beside the hull" + AB_CLOUDS)
    parser.add_argument("--weights-ab", default=None, metavar="FILE",
                        help="only ACTOR with --weights (default: shipped) against FILE's weights, beside the hull "
                             + AB_CLOUDS.lstrip())
    add_test_time_options(parser)  # as explore and evaluate take them: every table, and --aspect-ab's turns
    args = parser.parse_args([] if argv is None and __name__ != "__main__" else argv)
    import sys

    given = argv if argv is not None else (sys.argv[1:] if __name__ == "__main__" else [])
    #: Recorded in --json's file: the report (benchmarks.bench_report) names it beside the figures.
    command = " ".join(["python -m benchmarks.bench_reconstruction", *given])
    comparisons = (args.aspect_ab, args.weights_ab, args.snap_ab, args.spread_ab, args.category_ab)
    if sum(map(bool, comparisons)) > 1:
        parser.error("give one of --aspect-ab, --weights-ab, --snap-ab, --spread-ab, --category-ab")
    if (args.yaw_hypotheses is not None or args.canonical_aspect is not None) and any(
            comparisons[1:]) or (args.aspect_ab and args.canonical_aspect is not None):
        parser.error("--canonical-aspect and --yaw-hypotheses apply to the tables (and --yaw-hypotheses to "
                     "--aspect-ab) only")
    yaws = args.yaw_hypotheses
    from actor_drake.errors import ActorError
    from actor_drake.reconstruction.inference import CANONICAL_ASPECT, YAW_HYPOTHESES, load_model

    canonical = CANONICAL_ASPECT if args.canonical_aspect is None else args.canonical_aspect

    for path in (args.weights, args.weights_ab):
        try:
            model = load_model(path)  # a missing or unreadable file is named now, not after minutes of clouds
        except ActorError as error:
            import sys

            print(f"bench_reconstruction: error: {error}", file=sys.stderr)
            raise SystemExit(2) from None
        if args.category_ab and path is args.weights and not model.net.config.category_count:
            import sys

            print(f"bench_reconstruction: error: --category-ab needs a category-conditioned weights file; "
                  f"{path or 'the shipped file'} is not told the category", file=sys.stderr)
            raise SystemExit(2)
    if args.explored is not None:
        from benchmarks.explored_clouds import load

        if not load(args.explored):  # a wrong directory would silently drop the explored rows
            import sys

            print(f"bench_reconstruction: error: no recorded explore episodes (*.npz) in {args.explored}; record them "
                  "with python -m benchmarks.explored_clouds --out DIR", file=sys.stderr)
            raise SystemExit(2)
    n_clouds = args.clouds or (2 if args.quick else 5)
    exact_emd = not args.quick
    if any(comparisons):
        if args.category_ab:
            runs = category_runs(args.weights)
            description = (f"ACTOR (+input) with {args.weights or 'the shipped weights'} not told the category "
                           "(unknown) and told it")
        elif args.snap_ab:
            runs = snap_runs(args.weights)
            description = "ACTOR (+input) without and with the snap onto the measured points' planes"
        elif args.spread_ab:
            runs = spread_runs(args.weights)
            description = "ACTOR (+input) without and with the even spread of the network's points"
        elif args.aspect_ab:
            runs = aspect_runs(args.weights, yaws)
            description = (f"ACTOR (+input) without the aspect canonicalisation (no canonical) and with it "
                           f"and {yaws or YAW_HYPOTHESES} yaw hypotheses (canonical)")
        else:
            runs = weights_runs(args.weights, args.weights_ab)
            description = (f"ACTOR (+input) with {args.weights or 'the shipped weights'} (reference) and "
                           f"{args.weights_ab} (candidate)")
        start = time.perf_counter()
        records = ab_records(args.clouds or 3, runs, sets=tuple(args.sets), reaches=tuple(args.reaches),
                             family_instances=args.family_instances, explored=args.explored)
        print(f"{len(records) // (len(runs) + 1)} tactile clouds in {time.perf_counter() - start:.0f} s "
              "(EMD approximate: block assignment)")
        means = print_ab_tables(records, description)
        pose_records = []
        if args.weights_ab and args.explored:  # a weights file is also judged by the pose it leads to
            pose_records = explored_pose_errors(args.explored, {"reference": args.weights, "candidate": args.weights_ab})
            if pose_records:  # none when every recorded cloud is too small
                means["explored_pose"] = print_pose_table(pose_records)
        if args.json:
            with open(args.json, "w") as stream:
                json.dump({"command": command, "records": records, "pose_records": pose_records, "means": means}, stream,
                          indent=1)
        return {"ab": means}
    if args.latency:
        latency = inference_latency_s(args.weights)
        _print_latency(latency)
        return {"latency": latency}
    if args.training:
        training = training_steps_per_s()
        _print_training(training)
        return {"training": training}
    start = time.perf_counter()
    records = evaluate(n_clouds, exact_emd, args.weights, sets=tuple(args.sets), reaches=tuple(args.reaches),
                       family_instances=args.family_instances, explored=args.explored,
                       canonical_aspect=args.canonical_aspect, yaw_hypotheses=yaws)
    summary = summarize(records)
    n = len({(r["object"], r["reach"], r["cloud"]) for r in records})
    print(f"{n} tactile clouds ({n_clouds} per object and reach, 100-120 points) in "
          f"{time.perf_counter() - start:.0f} s; ACTOR {'with' if canonical else 'without'} the aspect "
          f"canonicalisation, {yaws or YAW_HYPOTHESES} yaw hypotheses")
    print_tables(summary, exact_emd)
    from actor_drake.reconstruction.inference import MERGE_INPUT

    shipped = "actor+input" if MERGE_INPUT else "actor"
    targets = done_when(summary, shipped)
    print(f"\nthe issue's targets ({shipped}: what reconstruct returns by default):")
    for label, measured, required, met in targets:
        print(f"  {'met   ' if met else 'MISSED'} {label}: {measured:.1f} % (needs >= {required:.0f} %)")
    latency = inference_latency_s(args.weights)
    training = training_steps_per_s(4 if args.quick else 8)
    _print_latency(latency)
    _print_training(training)
    result = {"groups": summary, "latency": latency, "training": training}
    if args.json:
        with open(args.json, "w") as stream:
            json.dump({"command": command, "records": records, "summary": result, "n_clouds": n_clouds, "exact_emd": exact_emd,
                       "targets": targets, "targets_method": shipped,
                       "canonical_aspect": canonical, "yaw_hypotheses": yaws or YAW_HYPOTHESES}, stream, indent=1)
    return result


if __name__ == "__main__":
    main()
