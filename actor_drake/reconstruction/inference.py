"""Inference: a dense 2048-point reconstruction from a sparse (tactile) cloud in world units,
and a ball-pivoting surface on top of it."""

from __future__ import annotations

import functools
import os
from pathlib import Path

import numpy as np

from actor_drake.errors import ConfigError, MeshError, PointCloudError, UnknownCategoryError, WeightsError
from actor_drake.pointcloud import (N_IN, UnitCubeNormalization, as_points, check_spread, limit_point_count,
                                    farthest_point_indices, nearest_neighbours)

#: The shipped weights (fp16 state dict + config).
SHIPPED_WEIGHTS = Path(__file__).resolve().parents[2] / "models" / "reconstruction" / "actor_net.pt"


def default_weights() -> Path:
    """The weights loaded when none are named: ACTOR_DRAKE_WEIGHTS if set (read at each
    call, not at import), else the shipped ones."""
    return Path(os.environ.get("ACTOR_DRAKE_WEIGHTS") or SHIPPED_WEIGHTS)

#: Fewest input points :func:`reconstruct` accepts (the network was trained on 40 to 120;
#: below ~10 the unit-cube normalisation of the input is not a meaningful frame).
MIN_INPUT_POINTS = 10

#: Most input points :func:`reconstruct` passes to the network; a larger cloud (a dense scan)
#: is voxel-grid subsampled to this many, with a warning. The network was trained on 40 to 120
#: points, and its self-attention holds an N x N map (16 MB at this size, 160 GB at 200,000).
MAX_INPUT_POINTS = N_IN

#: How far below the cloud a given floor may lie, in units of the cloud's largest extent
#: (training clouds start 4 to 45 mm above the floor of objects 8 to 30 cm tall).
MAX_FLOOR_GAP_EXTENTS = 2.0


class LoadedModel:
    """An :class:`ActorNet` in eval mode with the categories it was trained on."""

    def __init__(self, net, categories, path: Path, step: int | None, floor_normalization: bool = False):
        self.net = net
        self.categories = tuple(categories) if categories else None
        self.path = path
        self.step = step
        #: Whether the network was trained with inputs normalised down to the resting plane.
        self.floor_normalization = floor_normalization


@functools.lru_cache(maxsize=4)
def _load_cached(path: str, mtime_ns: int) -> LoadedModel:
    import torch

    from actor_drake.reconstruction.network import ActorNet, NetworkConfig

    try:
        payload = torch.load(path, map_location="cpu", weights_only=False)
        config = NetworkConfig.from_dict(payload["network"])
        net = ActorNet(config)
        net.load_state_dict({k: v.float() if v.is_floating_point() else v for k, v in payload["state_dict"].items()})
    except Exception as error:  # any unreadable, truncated or mismatched file
        raise WeightsError(f"cannot load reconstruction weights {path}: {type(error).__name__}: "
                           f"{str(error).splitlines()[0] if str(error) else ''}") from error
    net.eval()
    categories = payload.get("categories")
    if config.category_count and len(categories or ()) != config.category_count:
        raise WeightsError(f"cannot load reconstruction weights {path}: a network conditioned on "
                           f"{config.category_count} categories names {len(categories or ())}")
    dataset = ((payload.get("train_config") or {}).get("dataset") or {})
    return LoadedModel(net, categories, Path(path), payload.get("step"),
                       bool(dataset.get("floor_normalization", False)))


def load_model(weights=None) -> LoadedModel:
    """Load (once per file version) the network from ``weights`` (default: the shipped file)."""
    path = Path(weights) if weights is not None else default_weights()
    if path.is_dir():
        raise WeightsError(f"reconstruction weights {path} is a folder, not a weights file")
    if not path.is_file():
        raise WeightsError(f"reconstruction weights not found: {path}")
    return _load_cached(str(path.resolve()), path.stat().st_mtime_ns)


def _check_category(category: str | None, model: LoadedModel) -> None:
    if category is None:
        return
    from actor_drake.objects import CATEGORIES

    if category not in CATEGORIES:
        raise UnknownCategoryError(f"unknown category {category!r}; known: {list(CATEGORIES)}")
    if model.categories and category not in model.categories:
        raise UnknownCategoryError(f"weights {model.path} were not trained on category {category!r}")


#: Whether :func:`reconstruct` swaps the measured input points into its output by default
#: (:func:`merge_input`); the model card's benchmark compares both.
MERGE_INPUT = True
#: At most this share of the output is replaced by input points: a dense input (a scan) is
#: merged through an evenly spread subset of it, so the output stays a completion.
MAX_MERGED_FRACTION = 0.25
#: Bring the cloud's proportions into its category's training range before the network and
#: back after, and ask the network about this many turns of the cloud about z, keeping the
#: answer closest to the input (:mod:`reconstruction.canonical`). On with one turn by default
#: since version 0.4.0: the shipped weights meet more of their targets with it, and each
#: further turn puts one more cloud through the network (``benchmarks.bench_reconstruction
#: --aspect-ab`` measures with and without).
CANONICAL_ASPECT = True
YAW_HYPOTHESES = 1
#: Whether :func:`reconstruct` moves the output points near the measured ones onto the planes
#: through their nearest measured points by default (:func:`refine.snap_to_measured`).
SNAP_TO_MEASURED = True
#: Whether :func:`reconstruct` spreads the network's points more evenly over the surface they
#: sample, within their tangent planes, before the snap (:func:`refine.spread_evenly`).
SPREAD_EVENLY = True


def reconstruct(points, category: str | None = None, weights=None, floor_z_m: float | None = None,
                merge: bool | None = None, canonical_aspect: bool | None = None,
                yaw_hypotheses: int | None = None, snap: bool | None = None,
                spread: bool | None = None) -> np.ndarray:
    """The network's dense reconstruction ``(2048, 3)`` of a sparse cloud ``(N, 3)`` (metres).

    The cloud is normalised into the unit cube by its own bounding box (as in training),
    passed through the network, and mapped back. Networks trained with the floor
    normalisation (the shipped one) also take the height of the plane the object rests on,
    ``floor_z_m`` (the table top, z = 0 in a scene); None means the lowest input point,
    right for a cloud that reaches the object's bottom, not for a tactile one. ``category`` is checked against the
    categories the weights were trained on; the shipped model is one network for all
    categories, so it does not otherwise change the result (a network trained with
    ``actor-drake train --category-conditioning`` is told it; None is "unknown" to it). A cloud of more than
    :data:`MAX_INPUT_POINTS` is voxel-grid subsampled (with an InputWarning). ``merge``
    (default :data:`MERGE_INPUT`): the measured input points replace the output points they
    are matched to (:func:`merge_input`; the cloud keeps 2048 points; an input of more than
    :data:`MAX_MERGED_FRACTION` of them is merged through an evenly spread subset).
    ``canonical_aspect`` (default :data:`CANONICAL_ASPECT`): a cloud that surrounds its
    horizontal section is turned to the section's principal axes and, with a known
    ``category``, stretched into the proportions the category was trained on, and the output
    mapped back (:class:`canonical.AspectCanonicalization`; a cloud from one side is left as it is).
    ``yaw_hypotheses`` (default :data:`YAW_HYPOTHESES`): the network sees that many turns of
    the cloud about z in one batch, and the answer with the smallest mean distance from the
    input points to it is kept (:func:`canonical.input_fit_m`). ``spread`` (default
    :data:`SPREAD_EVENLY`): the network's points are pushed apart where they crowd, within
    their tangent planes (:func:`refine.spread_evenly`). ``snap`` (default
    :data:`SNAP_TO_MEASURED`): output points near the measured ones are moved onto the plane
    through their nearest measured points, after the spread and before the merge
    (:func:`refine.snap_to_measured`). Raises
    PointCloudError for empty, non-finite, degenerate (collinear) or too small clouds and
    WeightsError for missing or unreadable weights, ConfigError for a ``yaw_hypotheses`` that
    is not a positive integer."""
    import torch

    from actor_drake.reconstruction.canonical import AspectCanonicalization, input_fit_m, yaw_turns

    turns = YAW_HYPOTHESES if yaw_hypotheses is None else yaw_hypotheses
    if isinstance(turns, bool) or not isinstance(turns, (int, np.integer)) or turns < 1:
        raise ConfigError(f"yaw_hypotheses must be a positive integer, got {turns!r}")
    p = check_spread(as_points(points, "input point cloud", min_points=MIN_INPUT_POINTS), "input point cloud")
    p = p[limit_point_count(p, MAX_INPUT_POINTS, "input point cloud", "the most the network takes")]
    model = load_model(weights)
    _check_category(category, model)
    floor = floor_z_m if model.floor_normalization else None
    canonical = None
    if CANONICAL_ASPECT if canonical_aspect is None else canonical_aspect:
        canonical = AspectCanonicalization.fit(p, category=category, floor_z_m=floor_z_m)
    seen = p if canonical is None else canonical.apply(p)
    axis = np.array([*seen[:, :2].mean(axis=0), 0.0])  # turns about the cloud's vertical axis
    rotations = yaw_turns(int(turns))
    turned = [seen] if turns == 1 else [(seen - axis) @ rotation.T + axis for rotation in rotations]
    normalizations = [UnitCubeNormalization.fit(q, floor_z_m=floor) for q in turned]
    x = torch.as_tensor(np.stack([n.apply(q) for n, q in zip(normalizations, turned)]), dtype=torch.float32)
    codes = None
    if model.net.config.category_count:  # a conditioned network is told the category when it is known
        code = model.categories.index(category) + 1 if category is not None else 0
        codes = torch.full((len(x),), code, dtype=torch.long)
    with torch.no_grad():
        y = model.net(x, codes).double().numpy()
    if not np.all(np.isfinite(y)):
        raise WeightsError(f"weights {model.path} produced non-finite points")
    answers = [n.invert(answer) for n, answer in zip(normalizations, y)]
    if turns > 1:
        answers = [(answer - axis) @ rotation + axis for answer, rotation in zip(answers, rotations)]
    if canonical is not None:
        answers = [canonical.invert(answer) for answer in answers]
    dense = answers[0] if len(answers) == 1 else answers[int(np.argmin([input_fit_m(a, p) for a in answers]))]
    if SPREAD_EVENLY if spread is None else spread:
        from actor_drake.reconstruction.refine import spread_evenly

        dense = spread_evenly(dense)
    if SNAP_TO_MEASURED if snap is None else snap:
        from actor_drake.reconstruction.refine import snap_to_measured

        dense = snap_to_measured(dense, p)
    if MERGE_INPUT if merge is None else merge:
        most = int(MAX_MERGED_FRACTION * len(dense))
        dense = merge_input(dense, p[farthest_point_indices(p, most)])
    return dense


def merge_input(dense, sparse, candidates: int = 8) -> np.ndarray:
    """``dense`` with the measured ``sparse`` points swapped in: each input point replaces
    one output point, a different one for each, so the cloud keeps its size (and its
    density) and passes through every measured point. Pairs are taken greedily, closest
    first, among each input point's ``candidates`` nearest output points; input points left
    without a free candidate are assigned by an exact minimum-distance matching to the
    output points still free."""
    dense = as_points(dense, "reconstruction")
    sparse = as_points(sparse, "input point cloud")
    if len(sparse) > len(dense):
        raise PointCloudError(f"cannot merge {len(sparse)} input points into {len(dense)} output points")
    k = min(candidates, len(dense))
    distances, indices = nearest_neighbours(dense, sparse, k=k)
    distances, indices = distances.reshape(len(sparse), k), indices.reshape(len(sparse), k)
    target = np.full(len(sparse), -1)
    taken = np.zeros(len(dense), dtype=bool)
    # Most input points have a nearest output point of their own: assign those at once.
    claims = np.bincount(indices[:, 0], minlength=len(dense))
    sole = claims[indices[:, 0]] == 1
    target[sole] = indices[sole, 0]
    taken[target[sole]] = True
    order = np.argsort(np.where(sole[:, None], np.inf, distances), axis=None, kind="stable")
    for flat in order[: np.count_nonzero(~sole) * k]:  # the contested ones, closest pair first
        i, j = divmod(int(flat), k)
        if target[i] < 0 and not taken[indices[i, j]]:
            target[i] = indices[i, j]
            taken[indices[i, j]] = True
    left = np.flatnonzero(target < 0)
    if left.size:
        from scipy.optimize import linear_sum_assignment
        from scipy.spatial.distance import cdist

        free = np.flatnonzero(~taken)
        rows, cols = linear_sum_assignment(cdist(sparse[left], dense[free]))
        target[left[rows]] = free[cols]
    merged = dense.copy()
    merged[target] = sparse
    return merged


def check_floor_height(points, floor_z_m: float, max_gap_extents: float = MAX_FLOOR_GAP_EXTENTS) -> None:
    """Refuse a floor height that cannot be the plane a cloud's object rests on: above its
    lowest point (beyond contact noise), or more than ``max_gap_extents`` times the cloud's
    largest extent below it (the object would be mostly empty space)."""
    p = as_points(points, "input point cloud")
    if not np.isfinite(floor_z_m):
        raise PointCloudError(f"floor height must be finite, got {floor_z_m!r}")
    extent = float(np.max(p.max(axis=0) - p.min(axis=0)))
    lowest = float(p[:, 2].min())
    tolerance_m = max(2e-3, 0.02 * extent)
    if floor_z_m > lowest + tolerance_m:
        above = int(np.count_nonzero(p[:, 2] < floor_z_m))
        raise PointCloudError(f"floor height {floor_z_m:g} m is above {above} of the {len(p)} points "
                              f"(lowest z = {lowest:.4g} m)")
    if lowest - floor_z_m > max_gap_extents * extent:
        raise PointCloudError(f"floor height {floor_z_m:g} m is {lowest - floor_z_m:.3g} m below the cloud, more than "
                              f"{max_gap_extents:g} times its size ({extent:.3g} m): is it in the cloud's frame and units?")


def estimate_outward_normals(points, k: int = 16) -> np.ndarray:
    """Normals of a cloud by local PCA over ``k`` neighbours, each flipped to point away from
    the cloud's centroid (outward for the star-shaped objects of this project)."""
    import open3d as o3d

    p = as_points(points, "point cloud", min_points=4)
    centroid = p.mean(axis=0)
    outward = p - centroid
    # Centred: Open3D's covariances lose every digit a million metres from the origin.
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(outward))
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(knn=min(k, len(p) - 1)))
    normals = np.asarray(cloud.normals)
    flip = np.einsum("ij,ij->i", normals, outward) < 0
    normals[flip] *= -1.0
    return normals


def surface_from_points(points, normals=None, radius_factors=(1.0, 2.0, 4.0)):
    """A triangle mesh (trimesh.Trimesh) through the points by ball pivoting (Open3D), with
    ball radii ``radius_factors`` times the mean nearest-neighbour spacing; normals are
    estimated (oriented outward) unless given."""
    import open3d as o3d
    import trimesh
    p = as_points(points, "point cloud", min_points=4)
    n = estimate_outward_normals(p) if normals is None else as_points(normals, "normals")
    if len(n) != len(p):
        raise PointCloudError(f"{len(n)} normals given for {len(p)} points")
    spacing = float(nearest_neighbours(p, p, k=2)[0][:, 1].mean())
    if not spacing > 0:
        raise PointCloudError("point cloud has coincident points only")
    centroid = p.mean(axis=0)  # pivoting near the origin, where Open3D keeps its precision
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p - centroid))
    cloud.normals = o3d.utility.Vector3dVector(n)
    radii = o3d.utility.DoubleVector([spacing * f for f in radius_factors])
    mesh = o3d.geometry.TriangleMesh.create_from_point_cloud_ball_pivoting(cloud, radii)
    faces = np.asarray(mesh.triangles)
    if len(faces) == 0:
        raise MeshError("ball pivoting produced no triangles")
    return trimesh.Trimesh(np.asarray(mesh.vertices) + centroid, faces, process=False)


__all__ = ["SHIPPED_WEIGHTS", "default_weights", "CANONICAL_ASPECT", "YAW_HYPOTHESES", "MAX_INPUT_POINTS", "MERGE_INPUT", "SNAP_TO_MEASURED", "MIN_INPUT_POINTS", "LoadedModel", "check_floor_height",
           "estimate_outward_normals", "load_model", "merge_input", "reconstruct", "surface_from_points"]
