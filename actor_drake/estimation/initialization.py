"""Global initialisation of the pose estimators: a start that needs no good initial guess.

Every estimator here (TIQF, ICP, Sparse ICP) is a local refinement: from a start more
than about 30 degrees off it falls into the wrong minimum (``benchmarks/study_pose.py``).
``global_starts`` puts a search in front of any of them:

1. Hypotheses: the start (the given rotation, or upright) turned about the vertical
   (scene z) axis in ``yaw_steps_n`` equal steps, with the model's centroid on the
   scene's, and the start itself as given; each turn is also
   tilted by ``tilt_deg`` about ``tilt_axes_n`` horizontal axes (a start that is tilted
   by up to about 45 degrees has a hypothesis within the local methods' reach), and, with
   ``flips``, turned upside down (for categories whose objects may stand on their top).
2. Each hypothesis is refined by a few iterations of point-to-point ICP on a subsample of
   the scene, all hypotheses at once (one KD-tree query and one batched SVD per iteration).
3. Each refined hypothesis is scored by its mean residual plus ``free_space_penalty_m``
   times the share of its placed model points that fall in cells the gripper swept free
   (``FreeSpace``): a pose that puts the object through space a finger passed through is
   wrong however well it fits the touches.
4. The best ``refine_top_n`` distinct hypotheses are handed to the chosen estimator, and
   its results are scored the same way (``methods.estimate_pose``).

``method="fpfh"`` instead takes the single start of Open3D's FPFH feature matching with
RANSAC; on sparse tactile clouds it is far less reliable than the hypotheses (measured in
``benchmarks/bench_estimation.py``), so it is an option, not the default.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
# scipy's tree, not pointcloud.NeighbourIndex: coarse_align's approximate (eps) queries give answers
# that depend on the tree, and the pose benchmarks were measured with this one.
from scipy.spatial import cKDTree

from actor_drake.errors import ConfigError, EstimationError

INIT_METHODS = ("hypotheses", "fpfh")



@dataclass(frozen=True)
class GlobalInitConfig:
    """The global search in front of a local pose estimator (see the module docstring).

    Attributes:
        method: ``"hypotheses"`` (default) or ``"fpfh"`` (Open3D FPFH + RANSAC).
        yaw_steps_n: turns about the vertical, 360 / n degrees apart.
        tilt_deg: tilt of the tilted hypotheses (0 or ``tilt_axes_n = 0``: upright only).
        tilt_axes_n: horizontal axes, 180 / n degrees apart, each tilted both ways.
        flips: also try every hypothesis upside down (half a turn about a horizontal axis).
        axial_offsets: each hypothesis is also tried slid along the model's own z axis by
            these fractions of the model's height.
        coarse_points_n: scene points (a deterministic subsample) the hypotheses are
            refined on.
        coarse_model_points_n: model points (every k-th) of that coarse stage.
        coarse_iterations_n: ICP iterations per hypothesis.
        coarse_keep_n: hypotheses that go on after half those iterations (lowest
            residual on the subsample; four times as many after two iterations).
        refine_top_n: distinct best hypotheses refined further on the whole scene.
        fine_iterations_n: ICP iterations of that refinement (all of them at once).
        method_starts_n: best of those handed to the estimator, each run to its end.
        free_space_penalty_m: score added per unit share of model points in free space...
        free_space_tolerance: ...beyond this share.
        trim_fraction: share of the worst correspondences each hypothesis drops in its
            fits and score (trimmed ICP). Measured (any yaw, tilt up to 45 deg, nine
            test objects, 36 cases per cell): 0.2 lifts Sparse ICP's median ADI with
            20 % outliers from 5.5 to 3.9 mm at 20 touches, but costs clean scenes
            0.3 to 0.5 mm (3.0 -> 3.4 mm at 20 touches), so the default is 0.
        distinct_rotation_deg: hypotheses closer than this (and 1 cm) count as one.
        fpfh_voxel_m: neighbourhood scale of the FPFH features (``method="fpfh"``).
    """

    method: str = "hypotheses"
    yaw_steps_n: int = 12
    tilt_deg: float = 30.0
    tilt_axes_n: int = 2
    flips: bool = False
    axial_offsets: tuple[float, ...] = (-0.1, 0.1)
    coarse_points_n: int = 32
    coarse_model_points_n: int = 512
    coarse_iterations_n: int = 10
    coarse_keep_n: int = 12
    refine_top_n: int = 4
    fine_iterations_n: int = 10
    method_starts_n: int = 1
    free_space_penalty_m: float = 0.02
    free_space_tolerance: float = 0.0
    trim_fraction: float = 0.0
    distinct_rotation_deg: float = 10.0
    fpfh_voxel_m: float = 0.01

    def __post_init__(self):
        if self.method not in INIT_METHODS:
            raise ConfigError(f"global initialisation method must be one of {INIT_METHODS}, got {self.method!r}")
        for name in ("yaw_steps_n", "coarse_points_n", "coarse_model_points_n", "coarse_iterations_n", "coarse_keep_n", "refine_top_n",
                     "fine_iterations_n", "method_starts_n"):
            if not (isinstance(getattr(self, name), (int, np.integer)) and getattr(self, name) >= 1):
                raise ConfigError(f"GlobalInitConfig.{name} must be a positive integer, got {getattr(self, name)!r}")
        if not (isinstance(self.tilt_axes_n, (int, np.integer)) and self.tilt_axes_n >= 0):
            raise ConfigError(f"GlobalInitConfig.tilt_axes_n must be a non-negative integer, got {self.tilt_axes_n!r}")
        if not all(np.isfinite(v) and abs(v) < 1 for v in self.axial_offsets):
            raise ConfigError(f"GlobalInitConfig.axial_offsets must be fractions of the height, got {self.axial_offsets!r}")
        if not 0.0 <= self.trim_fraction < 0.9:
            raise ConfigError(f"GlobalInitConfig.trim_fraction must lie in [0, 0.9), got {self.trim_fraction!r}")
        for name in ("tilt_deg", "free_space_penalty_m", "free_space_tolerance", "distinct_rotation_deg", "fpfh_voxel_m"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ConfigError(f"GlobalInitConfig.{name} must be a non-negative number, got {value!r}")

    @property
    def rotations_n(self) -> int:
        tilts = 1 + (2 * self.tilt_axes_n if self.tilt_deg > 0 else 0)
        return self.yaw_steps_n * tilts * (2 if self.flips else 1)

    @property
    def hypotheses_n(self) -> int:
        """Starting poses tried: every rotation at each axial place, and the start."""
        return self.rotations_n * (1 + len(self.axial_offsets)) + 1


@dataclass(frozen=True)
class FreeSpace:
    """Cells known to be empty (swept by the gripper without contact), for scoring poses.

    Attributes:
        lower_W: (3,) corner of the grid (world frame, metres).
        resolution_m: cell edge.
        free: boolean array (nx, ny, nz), True where the cell is known free.
    """

    lower_W: np.ndarray
    resolution_m: float
    free: np.ndarray

    #: A cell is free when its occupancy probability is at most this: at least one miss
    #: (OctoMap's p_miss = 0.4) and never a hit.
    FREE_PROBABILITY_MAX = 0.45

    @classmethod
    def from_occupancy(cls, grid, free_probability_max: float = FREE_PROBABILITY_MAX,
                       erode_cells_n: int = 1) -> "FreeSpace":
        """The free cells of an :class:`~actor_drake.planning.occupancy.OccupancyGrid`,
        eroded by ``erode_cells_n`` cells: a ray that grazes the surface marks a cell
        the surface runs through as free, so only cells whose neighbours are free too
        are trusted."""
        free = np.asarray(grid.probabilities()) <= free_probability_max
        for _ in range(erode_cells_n):
            free = _erode(free)
        return cls(np.asarray(grid.geometry.lower_W, dtype=np.float64), float(grid.geometry.resolution_m), free)

    @classmethod
    def from_points(cls, free_points_W, resolution_m: float, lower_W, shape) -> "FreeSpace":
        """Free space as the cells holding any of ``free_points_W`` (e.g. samples along
        rays before their hits)."""
        free = np.zeros(tuple(int(n) for n in shape), dtype=bool)
        index = np.floor((np.asarray(free_points_W) - np.asarray(lower_W)) / resolution_m).astype(np.int64)
        inside = np.all((index >= 0) & (index < free.shape), axis=1)
        free[tuple(index[inside].T)] = True
        return cls(np.asarray(lower_W, dtype=np.float64), float(resolution_m), free)

    def fraction_free(self, points_W: np.ndarray) -> np.ndarray:
        """Share of points in free cells, for (N, 3) points or a batch (K, N, 3) -> (K,)."""
        points = np.asarray(points_W, dtype=np.float64)
        index = np.floor((points - self.lower_W) / self.resolution_m).astype(np.int64)
        inside = np.all((index >= 0) & (index < self.free.shape), axis=-1)
        clipped = np.clip(index, 0, np.array(self.free.shape) - 1)
        hit = self.free[clipped[..., 0], clipped[..., 1], clipped[..., 2]] & inside
        return hit.mean(axis=-1)


def _erode(mask: np.ndarray) -> np.ndarray:
    """Cells True with all six face neighbours True (outside the grid counts as True:
    the grid's border is the margin around the object, free in practice)."""
    padded = np.pad(mask, 1, constant_values=True)
    out = mask.copy()
    for axis in range(3):
        for shift in (-1, 1):
            out &= np.roll(padded, shift, axis=axis)[1:-1, 1:-1, 1:-1]
    return out


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    x, y, z = axis / np.linalg.norm(axis)
    c, s = np.cos(angle), np.sin(angle)
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


def hypothesis_rotations(start_rotation: np.ndarray, config: GlobalInitConfig) -> np.ndarray:
    """(K, 3, 3) world-frame turns ``T`` applied to the start (``T @ R0``): yaw steps,
    each upright and tilted about ``tilt_axes_n`` horizontal axes both ways, and (with
    ``flips``) half a turn about the x axis after them. The first is the identity."""
    return np.einsum("kij,jl->kil", _turns(config), np.asarray(start_rotation, dtype=np.float64))


@functools.lru_cache(maxsize=8)
def _turns(config: GlobalInitConfig) -> np.ndarray:
    tilts = [np.eye(3)]
    if config.tilt_deg > 0:
        for k in range(config.tilt_axes_n):
            azimuth = np.pi * k / config.tilt_axes_n
            axis = np.array([np.cos(azimuth), np.sin(azimuth), 0.0])
            tilts += [_axis_angle(axis, np.deg2rad(config.tilt_deg)), _axis_angle(axis, -np.deg2rad(config.tilt_deg))]
    flips = [np.eye(3)] + ([_axis_angle(np.array([1.0, 0.0, 0.0]), np.pi)] if config.flips else [])
    turns = []
    for flip in flips:
        for yaw in 2.0 * np.pi * np.arange(config.yaw_steps_n) / config.yaw_steps_n:
            for tilt in tilts:
                turns.append(tilt @ _axis_angle(np.array([0.0, 0.0, 1.0]), yaw) @ flip)
    turns = np.array(turns)
    turns.flags.writeable = False  # shared by every call with this config
    return turns


def _batched_kabsch(source: np.ndarray, target: np.ndarray, weights: np.ndarray | None = None):
    """Kabsch for K problems at once: (K, N, 3) source and target (and optional (K, N)
    weights) -> (K, 3, 3) rotations, (K, 3) translations."""
    if weights is None:
        weights = np.ones(source.shape[:2])
    w = weights / weights.sum(axis=1, keepdims=True)
    mean_source, mean_target = np.einsum("kn,kni->ki", w, source), np.einsum("kn,kni->ki", w, target)
    cross = np.einsum("kn,kni,knj->kij", w, source - mean_source[:, None], target - mean_target[:, None])
    u, _, vt = np.linalg.svd(cross)
    d = np.sign(np.linalg.det(np.einsum("kji,klj->kil", vt, u)))  # det(V U^T)
    vt[:, 2] *= d[:, None]
    rotation = np.einsum("kji,klj->kil", vt, u)  # V U^T
    return rotation, mean_target - np.einsum("kij,kj->ki", rotation, mean_source)


def _kept(distances: np.ndarray, trim_fraction: float) -> np.ndarray:
    """(K, N) mask of each row's ``1 - trim_fraction`` smallest distances."""
    keep_n = max(3, int(np.ceil((1.0 - trim_fraction) * distances.shape[1])))
    if keep_n >= distances.shape[1]:
        return np.ones(distances.shape, dtype=bool)
    limit = np.partition(distances, keep_n - 1, axis=1)[:, keep_n - 1:keep_n]
    return distances <= limit


def _subsample(scene: np.ndarray, n: int) -> np.ndarray:
    """At most ``n`` scene points, spread by farthest-point sampling (deterministic)."""
    if len(scene) <= n:
        return scene
    chosen = [0]
    distance = np.linalg.norm(scene - scene[0], axis=1)
    for _ in range(n - 1):
        chosen.append(int(np.argmax(distance)))
        distance = np.minimum(distance, np.linalg.norm(scene - scene[chosen[-1]], axis=1))
    return scene[chosen]


def coarse_align(scene: np.ndarray, scaled_model: np.ndarray, tree: cKDTree, rotations: np.ndarray,
                 translations: np.ndarray, iterations_n: int, keep_n: int | None = None, eps: float = 0.0,
                 trim_fraction: float = 0.0):
    """Point-to-point ICP of K poses at once (model -> scene, ``s = R o + t``). With
    ``keep_n``, the poses of lowest residual go on: ``4 keep_n`` after two iterations,
    ``keep_n`` after half of them (successive halving: most hypotheses are plainly wrong
    after a few steps). ``eps`` > 0 takes approximate neighbours (within 1 + eps of the
    nearest), which halves the cost of the far queries of wrong hypotheses. Each step
    fits the ``1 - trim_fraction`` closest correspondences (trimmed ICP: spurious
    contacts do not pull the hypotheses)."""
    prune = {} if keep_n is None else {min(2, iterations_n // 2): 4 * keep_n, iterations_n // 2: keep_n}
    for iteration in range(iterations_n):
        k, n = len(rotations), len(scene)
        in_model = np.einsum("kni,kij->knj", scene[None] - translations[:, None], rotations)
        distances, index = tree.query(in_model.reshape(-1, 3), eps=eps)
        distances, index = distances.reshape(k, n), index.reshape(k, n)
        kept = _kept(distances, trim_fraction)
        if k > prune.get(iteration, k):
            keep = np.argsort(np.where(kept, distances, 0.0).sum(axis=1))[:prune[iteration]]
            rotations, translations, index, kept = rotations[keep], translations[keep], index[keep], kept[keep]
            k = len(keep)
        matched = scaled_model[index]
        rotations, translations = _batched_kabsch(matched, np.broadcast_to(scene, (k, n, 3)), kept.astype(float))
    return rotations, translations


def free_space_cost_m(fraction, penalty_m: float, tolerance: float):
    """Score added for a share ``fraction`` of placed model points in free space:
    ``penalty_m`` per unit share beyond ``tolerance`` (a right pose keeps a few points in
    free cells the surface runs through; a wrong one pushes whole parts of the object
    through the swept space)."""
    return penalty_m * np.maximum(np.asarray(fraction) - tolerance, 0.0)


def pose_scores(scene: np.ndarray, scaled_model: np.ndarray, tree: cKDTree, rotations: np.ndarray,
                translations: np.ndarray, free_space: FreeSpace | None, penalty_m: float, tolerance: float = 0.0,
                trim_fraction: float = 0.0):
    """(score, mean residual, free-space share) of K poses: the score is the mean of the
    ``1 - trim_fraction`` smallest residuals plus ``free_space_cost_m`` of the share of
    placed model points in free space."""
    k, n = len(rotations), len(scene)
    in_model = np.einsum("kni,kij->knj", scene[None] - translations[:, None], rotations)
    distances, _ = tree.query(in_model.reshape(-1, 3))
    distances = distances.reshape(k, n)
    kept = _kept(distances, trim_fraction)
    residual = np.where(kept, distances, 0.0).sum(axis=1) / kept.sum(axis=1)
    if free_space is None:
        return residual, residual, np.full(k, np.nan)
    placed = np.einsum("mi,kji->kmj", scaled_model, rotations) + translations[:, None]
    fraction = free_space.fraction_free(placed)
    return residual + free_space_cost_m(fraction, penalty_m, tolerance), residual, fraction


def distinct_best(scores: np.ndarray, rotations: np.ndarray, translations: np.ndarray, count: int,
                  min_angle_deg: float, min_shift_m: float = 0.01) -> list[int]:
    """Indices of the ``count`` best-scoring poses, skipping near-duplicates of better ones."""
    chosen: list[int] = []
    cos_limit = np.cos(np.deg2rad(min_angle_deg))
    for i in np.argsort(scores):
        duplicate = any((np.trace(rotations[i].T @ rotations[j]) - 1.0) / 2.0 > cos_limit
                        and np.linalg.norm(translations[i] - translations[j]) < min_shift_m for j in chosen)
        if not duplicate:
            chosen.append(int(i))
        if len(chosen) == count:
            break
    return chosen


def global_starts(scene: np.ndarray, model: np.ndarray, rotation: np.ndarray, translation: np.ndarray,
                  scale: np.ndarray, config: GlobalInitConfig = GlobalInitConfig(),
                  free_space: FreeSpace | None = None,
                  support_z_m: float | None = None) -> tuple[list[tuple[np.ndarray, np.ndarray]], int]:
    """Starting poses (R, t) for a local estimator, best first, and how many hypotheses
    were tried. ``rotation``/``translation`` are the start the search is built around
    (the centroids aligned at the start rotation, when the caller has no guess);
    ``scale`` is the model's scale during the search. ``support_z_m``: the height of the
    table the object stands on, if known; every turned start then rests its lowest
    point on it instead of being tried at several heights."""
    if config.method == "fpfh":
        return [fpfh_ransac_start(scene, model * scale, config.fpfh_voxel_m)], 1
    scaled_model = model * scale
    tree = cKDTree(scaled_model)
    # Every turned start puts the model's centroid on the scene's (a start tilted about
    # the model's base moves its centroid by centimetres, which a turn alone would keep),
    # and again slid along the model's own axis: touches reach the top but not the
    # bottom, so the scene's centroid sits high, and a sparse scene on a straight side
    # holds a model that is centimetres too high in place. The start itself is tried too.
    turned = hypothesis_rotations(rotation, config)
    centred = scene.mean(axis=0) - turned @ scaled_model.mean(axis=0)
    if support_z_m is not None:
        # On a side the touches cannot tell the height; the table can.
        centred[:, 2] = support_z_m - np.einsum("kj,mj->km", turned[:, 2], scaled_model).min(axis=1)
        offsets = ()
    else:
        offsets = config.axial_offsets
    height = float(np.ptp(scaled_model[:, 2]))
    rotations = np.concatenate([rotation[None]] + [turned] * (1 + len(offsets)))
    translations = np.concatenate([translation[None], centred] + [
        centred + offset * height * turned[:, :, 2] for offset in offsets])
    tried = len(rotations)
    # The coarse stage on a subsample of both clouds, with approximate neighbours.
    coarse_model = scaled_model[::max(1, len(scaled_model) // config.coarse_model_points_n)]
    rotations, translations = coarse_align(_subsample(scene, config.coarse_points_n), coarse_model,
                                           cKDTree(coarse_model), rotations, translations,
                                           config.coarse_iterations_n, config.coarse_keep_n, eps=1.0,
                                           trim_fraction=config.trim_fraction)
    scores, _, _ = pose_scores(scene, scaled_model, tree, rotations, translations, free_space,
                               config.free_space_penalty_m, config.free_space_tolerance, config.trim_fraction)
    best = distinct_best(scores, rotations, translations, config.refine_top_n, config.distinct_rotation_deg)
    rotations, translations = coarse_align(scene, scaled_model, tree, rotations[best], translations[best],
                                           config.fine_iterations_n, trim_fraction=config.trim_fraction)
    scores, _, _ = pose_scores(scene, scaled_model, tree, rotations, translations, free_space,
                               config.free_space_penalty_m, config.free_space_tolerance, config.trim_fraction)
    best = distinct_best(scores, rotations, translations, config.method_starts_n, config.distinct_rotation_deg)
    return [(rotations[i], translations[i]) for i in best], tried


def fpfh_ransac_start(scene: np.ndarray, model: np.ndarray, voxel_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Open3D's FPFH features on both clouds matched by RANSAC (mutual filter off: a
    sparse scene has too few features for it): the model-to-scene pose (R, t)."""
    import open3d as o3d

    registration = o3d.pipelines.registration

    def cloud_with_features(points):
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
        cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2.5 * voxel_m, max_nn=30))
        features = registration.compute_fpfh_feature(cloud, o3d.geometry.KDTreeSearchParamHybrid(
            radius=5.0 * voxel_m, max_nn=100))
        return cloud, features

    source, source_features = cloud_with_features(model)
    target, target_features = cloud_with_features(scene)
    result = registration.registration_ransac_based_on_feature_matching(
        source, target, source_features, target_features, False, 1.5 * voxel_m,
        registration.TransformationEstimationPointToPoint(False), 3,
        [registration.CorrespondenceCheckerBasedOnDistance(1.5 * voxel_m)],
        registration.RANSACConvergenceCriteria(100000, 0.999))
    transform = np.asarray(result.transformation)
    if not np.all(np.isfinite(transform)):
        raise EstimationError("FPFH + RANSAC found no pose")
    return transform[:3, :3].copy(), transform[:3, 3].copy()
