"""Pieces shared by the pose estimators: the estimate type, quaternions, the per-axis
bounding-box scale, the pose-change measure and checks for degenerate input.

Convention of every estimator here: a pose estimate maps model points ``o`` (in the
model's own frame) into the scene as ``s = R (S * o) + t``, with ``S`` a per-axis scale
along the *model's* axes (height, width, depth of the object), then the rotation ``R``,
then the translation ``t``. Scaling along the model's axes keeps the scale meaningful for
any rotation: along world axes an anisotropic scale of a rotated object is not diagonal.
Both forms agree (``S * (R o) = R (S * o)``) whenever ``R`` only turns the object about
an axis along which the scale is isotropic, e.g. an upright object with equal x and y
scale turned about the vertical, which is how objects rest on the table.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from actor_drake.errors import ConfigError, EstimationError, PointCloudError
from actor_drake.metrics.pose import rotation_angle_rad
from actor_drake.pointcloud import NeighbourIndex, as_points, check_spread, nearest_neighbours

# Relative size under which a bounding-box extent counts as zero.
_DEGENERATE_RELATIVE = 1e-9
#: A scene point this close to the placed model counts as an inlier in the confidence:
#: five times the 1 mm contact noise of the benchmarks, about the spacing of a 2048-point
#: model cloud of a bottle, so a right instance-level pose reads close to 1.
INLIER_DISTANCE_M = 0.005


@dataclass(frozen=True)
class PoseEstimate:
    """A pose (and scale) estimate, mapping model points into the scene as
    ``s = R (S * o) + t``.

    Attributes:
        rotation: (3, 3) rotation matrix R.
        translation: (3,) translation t in metres.
        scale: (3,) per-axis scale S along the model's axes (ones when not estimated).
        iterations: correspondence iterations used (of the best start, for multi-start).
        residual_m: mean distance from each scene point to its nearest transformed model point.
        converged: whether the change-in-pose rule stopped the loop before the maximum.
        inlier_fraction: share of scene points within ``INLIER_DISTANCE_M`` of the placed
            model (a confidence: near 1 for a right pose of the right model).
        free_space_fraction: share of placed model points inside cells the gripper swept
            free (NaN when no free space was given); a right pose keeps it near 0.
        hypotheses: starting poses tried (1 without the global initialisation).
    """

    rotation: np.ndarray
    translation: np.ndarray
    scale: np.ndarray = field(default_factory=lambda: np.ones(3))
    iterations: int = 0
    residual_m: float = float("nan")
    converged: bool = False
    inlier_fraction: float = float("nan")
    free_space_fraction: float = float("nan")
    hypotheses: int = 1

    def transform(self, model_points) -> np.ndarray:
        """Model points (N, 3) mapped into the scene: ``R (S * o) + t``."""
        o = np.asarray(model_points, dtype=np.float64)
        return (o * self.scale) @ self.rotation.T + self.translation

    def to_dict(self) -> dict:
        """JSON-ready dictionary (lists and plain numbers)."""
        return {
            "rotation": self.rotation.tolist(),
            "translation": self.translation.tolist(),
            "scale": self.scale.tolist(),
            "iterations": int(self.iterations),
            "residual": float(self.residual_m),
            "converged": bool(self.converged),
            "hypotheses": int(self.hypotheses),
            "confidence": {
                "residual_m": float(self.residual_m),
                "inlier_fraction": float(self.inlier_fraction),
                "inlier_distance_m": INLIER_DISTANCE_M,
                # JSON has no NaN: no free space given reads as null.
                "free_space_fraction": None if np.isnan(self.free_space_fraction) else float(self.free_space_fraction),
            },
        }


def skew(v: np.ndarray) -> np.ndarray:
    """Skew-symmetric cross-product matrices of vectors (..., 3) -> (..., 3, 3)."""
    v = np.asarray(v, dtype=np.float64)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def quaternion_to_matrix(q) -> np.ndarray:
    """Rotation matrix of a quaternion ``[w, x, y, z]`` (normalised first)."""
    w, x, y, z = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def matrix_to_quaternion(rotation) -> np.ndarray:
    """Unit quaternion ``[w, x, y, z]`` with ``w >= 0`` of a rotation matrix: the
    eigenvector of Bar-Itzhack's symmetric 4x4 matrix, robust for every angle."""
    m = np.asarray(rotation, dtype=np.float64)
    k = np.array([
        [m[0, 0] - m[1, 1] - m[2, 2], m[1, 0] + m[0, 1], m[2, 0] + m[0, 2], m[2, 1] - m[1, 2]],
        [m[1, 0] + m[0, 1], m[1, 1] - m[0, 0] - m[2, 2], m[2, 1] + m[1, 2], m[0, 2] - m[2, 0]],
        [m[2, 0] + m[0, 2], m[2, 1] + m[1, 2], m[2, 2] - m[0, 0] - m[1, 1], m[1, 0] - m[0, 1]],
        [m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1], m[0, 0] + m[1, 1] + m[2, 2]],
    ]) / 3.0
    _, vectors = np.linalg.eigh(k)
    x, y, z, w = vectors[:, -1]
    q = np.array([w, x, y, z])
    return q if w >= 0 else -q


def pose_change(rotation_a, translation_a, rotation_b, translation_b) -> tuple[float, float]:
    """(translation change in metres, rotation change in radians) between two poses."""
    shift = float(np.linalg.norm(np.asarray(translation_b) - np.asarray(translation_a)))
    return shift, rotation_angle_rad(rotation_a, rotation_b)


def aabb_extent(points: np.ndarray) -> np.ndarray:
    """Side lengths (3,) of the axis-aligned bounding box of (N, 3) points."""
    return points.max(axis=0) - points.min(axis=0)


#: Share of a model's points left out at each end of each axis when its box is measured for
#: the scale step (``trimmed_extent``).
MODEL_BOX_TRIM_SHARE = 0.005


def trimmed_extent(points: np.ndarray, share: float = MODEL_BOX_TRIM_SHARE) -> np.ndarray:
    """Side lengths (3,) of the box between the ``share`` and ``1 - share`` quantiles of
    (N, 3) points along each axis: the bounding box without a few stray points. A
    reconstruction can leave a handful of points well outside the object, which would widen
    the model's box and so shrink its scale along that axis; on a dense surface sample the
    trimmed box is within a fraction of a percent of the full one. An axis the trimmed box
    flattens (nearly all points on one plane) keeps its full extent. Raises PointCloudError
    for an empty, misshapen or non-finite cloud."""
    if not 0.0 <= share < 0.5:
        raise ConfigError(f"trimmed share must be in [0, 0.5), got {share!r}")
    points = as_points(points, "model point cloud")
    full = aabb_extent(points)
    low, high = np.quantile(points, [share, 1.0 - share], axis=0)
    trimmed = high - low
    return np.where(trimmed > _DEGENERATE_RELATIVE * float(full.max()), trimmed, full)


def aabb_scale(scene_in_model_frame: np.ndarray, model_extent: np.ndarray) -> np.ndarray:
    """ACTOR's per-axis scale: bounding-box extents of the scene over those of the model,
    both along the model's axes (scene points already rotated into the model frame).
    Raises EstimationError where the scene has no extent along an axis."""
    scene_extent = aabb_extent(scene_in_model_frame)
    flat = scene_extent <= _DEGENERATE_RELATIVE * max(float(scene_extent.max()), 1e-300)
    if np.any(flat):
        axes = ", ".join("xyz"[k] for k in np.flatnonzero(flat))
        raise EstimationError(f"scene points have zero extent along the model's {axes} axis; "
                              "per-axis scale cannot be estimated (turn scale estimation off)")
    return scene_extent / model_extent


SCALE_METHODS = ("joint", "aabb")


def check_scale_method(scale_method: str) -> None:
    if scale_method not in SCALE_METHODS:
        raise ConfigError(f"scale_method must be one of {SCALE_METHODS}, got {scale_method!r}")


def check_cloud(points, name: str) -> np.ndarray:
    """Validate a cloud for registration: (N, 3), finite, at least 3 points, not all on
    one line. Returns it as float64; raises PointCloudError or EstimationError."""
    array = as_points(points, name)
    if len(array) < 3:
        raise EstimationError(f"{name} has {len(array)} point(s); pose estimation needs at least 3")
    try:
        return check_spread(array, name)
    except PointCloudError as error:  # the shared check, as a pose-estimation error
        raise EstimationError(f"{error}; the rotation about their line is undetermined") from None


#: Scene-to-model ratio of the largest bounding-box extents beyond which the two clouds
#: cannot show one object in one unit: a tactile scene is at most the object's size (a
#: category instance, twice it), and at least a few touches of it. Millimetres against
#: metres give 1000 (or 1/1000), centimetres 100.
MAX_SCENE_TO_MODEL_EXTENT = 20.0
MIN_SCENE_TO_MODEL_EXTENT = 1.0 / 300.0
_UNIT_NAMES = {10: "decimetres", 100: "centimetres", 1000: "millimetres"}


def check_units(scene: np.ndarray, model: np.ndarray) -> None:
    """EstimationError when the scene's and the model's extents differ by more than one
    object can (``MAX_SCENE_TO_MODEL_EXTENT`` / ``MIN_...``): the clouds are in different
    units, and no estimate in metres would be right (the scale step would absorb the
    factor, the rotation filter's noise model would not)."""
    scene_m, model_m = float(aabb_extent(scene).max()), float(aabb_extent(model).max())
    ratio = scene_m / model_m
    if MIN_SCENE_TO_MODEL_EXTENT <= ratio <= MAX_SCENE_TO_MODEL_EXTENT:
        return
    factor = 10.0 ** round(float(np.log10(ratio)))
    larger, smaller = ("scene", "model") if ratio > 1.0 else ("model", "scene")
    unit = _UNIT_NAMES.get(int(round(max(factor, 1.0 / factor))))
    guess = f" (is the {larger} in {unit}?)" if unit else ""
    times = f"{ratio:.0f} times" if ratio > 1.0 else f"1/{1.0 / ratio:.0f} of"
    raise EstimationError(f"the scene's extent ({scene_m:.4g}) is {times} the model's ({model_m:.4g}): "
                          f"the clouds are in different units{guess}; give both in metres")


def check_clouds(scene_points, model_points) -> tuple[np.ndarray, np.ndarray]:
    """Both clouds checked for registration (:func:`check_cloud`) and for a unit mismatch
    (:func:`check_units`), as float64."""
    scene = check_cloud(scene_points, "scene point cloud")
    model = check_cloud(model_points, "model point cloud")
    check_units(scene, model)
    return scene, model


def no_linear_algebra_errors(estimator):
    """Decorate a public estimator so that a singular or non-converging linear-algebra step
    that the estimator's own checks did not foresee ends as an EstimationError naming it,
    never as numpy's LinAlgError."""

    @functools.wraps(estimator)
    def guarded(*args, **kwargs):
        try:
            return estimator(*args, **kwargs)
        except np.linalg.LinAlgError as error:
            raise EstimationError(f"pose estimation met a degenerate linear system ({error}); "
                                  "check the clouds' units, spread and overlap") from None

    return guarded


def check_model_extent(model: np.ndarray, name: str = "model point cloud") -> np.ndarray:
    """The model's bounding-box extent (3,), or EstimationError where one is zero (a flat
    model has no scale along its normal)."""
    extent = aabb_extent(model)
    flat = extent <= _DEGENERATE_RELATIVE * float(extent.max())
    if np.any(flat):
        axes = ", ".join("xyz"[k] for k in np.flatnonzero(flat))
        raise EstimationError(f"{name} has zero extent along its {axes} axis; per-axis scale cannot be estimated")
    return extent


def initial_pose(scene: np.ndarray, model: np.ndarray, rotation=None, translation=None, scale=None):
    """Starting (R, t, S): the given values, else identity rotation, unit scale and the
    translation that puts the (scaled, rotated) model centroid on the scene centroid."""
    r0 = np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)
    if r0.shape != (3, 3) or not np.all(np.isfinite(r0)):
        raise EstimationError(f"initial rotation must be a finite 3x3 matrix, got shape {r0.shape}")
    if abs(np.linalg.det(r0) - 1.0) > 1e-6 or not np.allclose(r0.T @ r0, np.eye(3), atol=1e-6):
        raise EstimationError("initial rotation is not a rotation matrix (R^T R != I or det != 1)")
    s0 = np.ones(3) if scale is None else np.asarray(scale, dtype=np.float64).reshape(-1)
    if s0.shape != (3,) or not np.all(np.isfinite(s0)) or np.any(s0 <= 0):
        raise EstimationError(f"initial scale must be three positive numbers, got {s0.tolist()}")
    if translation is None:
        t0 = scene.mean(axis=0) - r0 @ (model * s0).mean(axis=0)
    else:
        t0 = np.asarray(translation, dtype=np.float64).reshape(-1)
        if t0.shape != (3,) or not np.all(np.isfinite(t0)):
            raise EstimationError(f"initial translation must be three finite numbers, got {t0.tolist()}")
    return r0, t0, s0


class ScaledModelMatcher:
    """Nearest-neighbour correspondences from scene points to a (scaled) model, and the
    per-axis scale step shared by every estimator.

    The KD-tree holds the model scaled along its own axes, in the model frame; scene
    points are brought into that frame (``R^T (s - t)``), where distances equal those in
    the scene because the rigid part preserves them. The tree is rebuilt only when the
    scale changes.

    ``support_z_m``: the height of the table the object rests on (world z), if known. The
    scale step's bounding-box ratio then measures the scene down to the table (the touches
    with their footprint on it), because touches stop short of an object's lowest few
    centimetres: measured from the lowest touch instead, the ratio shrinks the model in
    height, and the joint fit keeps that where the touches leave the height undetermined.

    The model's box for that ratio (``extent``) is ``trimmed_extent``'s: stray points of a
    reconstructed model do not shrink it.
    """

    def __init__(self, model: np.ndarray, support_z_m: float | None = None):
        if support_z_m is not None and not np.isfinite(support_z_m):
            raise ConfigError(f"support height must be a finite number of metres, got {support_z_m!r}")
        self.model = model
        self.extent = trimmed_extent(model)
        self.support_z_m = support_z_m
        self._scale = None
        self._scaled = None
        self._tree = None
        self._normals = None

    def scale_for(self, scene: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        """AABB scale with the scene rotated into the model frame by ``rotation``
        (``scene @ R`` is ``R^T s`` row-wise; the translation does not change extents);
        with a support height, the scene's footprint on the table counts as scene."""
        if self.support_z_m is not None:
            footprint = scene.copy()
            footprint[:, 2] = self.support_z_m
            scene = np.vstack([scene, footprint])
        return aabb_scale(scene @ rotation, self.extent)

    def nearest(self, scene, rotation, translation, scale, exact: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """(index of each scene point's nearest scaled-model point (N,), distances (N,)).

        The tree is rebuilt when the scale moved by more than ``_TREE_SCALE_TOLERANCE``
        (relative) since it was built, or at all with ``exact``: in between, neighbours
        come from the tree's scale (off by at most that share of the distance) and
        distances are measured to the model at ``scale``."""
        scale = np.asarray(scale, dtype=np.float64)
        if self._scale is None or (not np.array_equal(scale, self._scale) if exact else
                                   np.max(np.abs(scale / self._scale - 1.0)) > _TREE_SCALE_TOLERANCE):
            self._scale = scale.copy()
            self._scaled = self.model * self._scale
            self._tree = NeighbourIndex(self._scaled)
        points = (scene - translation) @ rotation
        distances, index = self._tree.query(points)
        if not np.array_equal(scale, self._scale):
            distances = np.linalg.norm(points - self.model[index] * scale, axis=1)
        return index, distances

    def match(self, scene, rotation, translation, scale) -> tuple[np.ndarray, np.ndarray]:
        """(matched scaled-model points (N, 3) in the model frame, distances (N,))."""
        index, distances = self.nearest(scene, rotation, translation, scale)
        return self.model[index] * np.asarray(scale, dtype=np.float64), distances

    @property
    def normals(self) -> np.ndarray:
        """Unit normals (M, 3) of the model cloud (unsigned), computed once."""
        if self._normals is None:
            self._normals = cloud_normals(self.model)
        return self._normals

    def correspond(self, scene, rotation, translation, scale, scale_method: str | None, first: bool):
        """One correspondence step with the scale step in front: returns (matched
        scaled-model points (N, 3), the scale used).

        ``scale_method``: None keeps ``scale``; ``"aabb"`` is ACTOR's bounding-box ratio
        (scene rotated into the model frame by ``rotation``); ``"joint"`` starts from that
        ratio and then solves the scale with the translation by least squares on these
        correspondences (``fit_scale``), with the ratio as a weak prior."""
        if scale_method is None:
            index, _ = self.nearest(scene, rotation, translation, scale)
            return self.model[index] * scale, scale
        prior = self.scale_for(scene, rotation)
        if scale_method == "aabb" or first:
            scale = prior
        index, _ = self.nearest(scene, rotation, translation, scale)
        if scale_method == "joint":
            scale = fit_scale(scene @ rotation - translation @ rotation, self.model[index], self.normals[index],
                              prior, self.extent)
        return self.model[index] * scale, scale

    def finish(self, scene, rotation, translation, scale, iterations: int, converged: bool) -> "PoseEstimate":
        """The estimate with its confidence: mean residual and inlier fraction."""
        _, distances = self.nearest(scene, rotation, translation, scale, exact=True)
        return PoseEstimate(rotation, translation, np.array(scale, dtype=np.float64), iterations,
                            float(distances.mean()), converged, float(np.mean(distances <= INLIER_DISTANCE_M)))


#: Relative scale change after which the matcher's KD-tree is rebuilt (see ``nearest``).
_TREE_SCALE_TOLERANCE = 0.005
#: Range the jointly fitted scale is kept in, relative to the bounding-box ratio: a
#: reconstruction or category instance is never off by a factor of two.
_SCALE_RANGE = (0.5, 2.0)
#: Weight of the bounding-box ratio in the joint scale fit, in scene points: it decides
#: only the axes the touches leave undetermined (a straight side says nothing of height).
_SCALE_PRIOR_POINTS = 1.0
_NORMAL_NEIGHBOURS_N = 10


def cloud_normals(points: np.ndarray, neighbours: int = _NORMAL_NEIGHBOURS_N) -> np.ndarray:
    """Unsigned unit normals of a dense cloud: the least-variance direction of each
    point's ``neighbours`` nearest points (PCA), vectorised."""
    k = min(neighbours, len(points))
    _, index = nearest_neighbours(points, points, k=k)
    local = points[index] - points[index].mean(axis=1, keepdims=True)
    _, vectors = np.linalg.eigh(np.einsum("nki,nkj->nij", local, local))
    return vectors[:, :, 0]


def fit_scale(scene_in_model_frame: np.ndarray, matched_model: np.ndarray, matched_normals: np.ndarray,
              prior_scale: np.ndarray, model_extent: np.ndarray) -> np.ndarray:
    """Per-axis scale S jointly with a translation u (model frame) by point-to-plane least
    squares, ``n_i . (p_i - u - S * o_i) = 0`` for scene points ``p_i`` (rotated into the
    model frame) matched to unscaled model points ``o_i`` with normals ``n_i``.

    Why point-to-plane: a scene point only says how far the surface is along its normal,
    so points on a cylinder's side fix its radius and say nothing of its height, while
    point-to-point residuals tie the height to wherever the match slid (a false fixed
    point at the current scale). The bounding-box ratio enters as a prior worth
    ``_SCALE_PRIOR_POINTS`` points (each axis weighted by the model's half extent), so
    it decides exactly the axes the touches leave open; the result is kept within
    ``_SCALE_RANGE`` of that ratio."""
    n = matched_normals
    design = np.hstack([n * matched_model, n])  # unknowns [S (3), u (3)]
    target = np.einsum("ij,ij->i", n, scene_in_model_frame)
    # Prior rows: S_k ~ prior_k (weighted by half extents, metres) and a faint pull of u
    # to its least-squares value with S at the prior, so u never runs off on its own.
    u_prior = (scene_in_model_frame - matched_model * prior_scale).mean(axis=0)
    weight = np.sqrt(_SCALE_PRIOR_POINTS)
    design = np.vstack([design, np.hstack([np.diag(weight * model_extent / 2.0), np.zeros((3, 3))]),
                        np.hstack([np.zeros((3, 3)), weight * 1e-3 * np.eye(3)])])
    target = np.concatenate([target, weight * model_extent / 2.0 * prior_scale, weight * 1e-3 * u_prior])
    # Normal equations: the prior rows keep the 6 x 6 system regular.
    try:
        solution = np.linalg.solve(design.T @ design, design.T @ target)
    except np.linalg.LinAlgError:  # a degenerate step: keep the bounding-box ratio
        return np.asarray(prior_scale, dtype=np.float64)
    if not np.all(np.isfinite(solution)):
        return np.asarray(prior_scale, dtype=np.float64)
    return np.clip(solution[:3], _SCALE_RANGE[0] * prior_scale, _SCALE_RANGE[1] * prior_scale)


@dataclass(frozen=True)
class ConvergenceRule:
    """ACTOR's stopping rule: the pose changed by less than both thresholds in one
    iteration (scale changes count as the motion of the model's bounding-box corner)."""

    translation_tol_m: float = 1e-4
    rotation_tol_rad: float = float(np.deg2rad(0.1))

    def met(self, previous, current, model_extent: np.ndarray) -> bool:
        (r0, t0, s0), (r1, t1, s1) = previous, current
        shift, angle = pose_change(r0, t0, r1, t1)
        scale_shift = float(np.linalg.norm((s1 - s0) * model_extent))
        return shift < self.translation_tol_m and scale_shift < self.translation_tol_m and angle < self.rotation_tol_rad


def kabsch(source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares rigid motion (R, t) with ``R source_i + t ~ target_i`` (Arun, Huang &
    Blostein 1987; the step of Besl & McKay's ICP), never a reflection."""
    mean_source, mean_target = source.mean(axis=0), target.mean(axis=0)
    u, _, vt = np.linalg.svd((source - mean_source).T @ (target - mean_target))
    if np.linalg.det(vt.T @ u.T) < 0:
        vt[2] = -vt[2]
    rotation = vt.T @ u.T
    return rotation, mean_target - rotation @ mean_source


def yaw_start_poses(scene, rotation, translation, starts: int):
    """``starts`` initial poses: the given one turned about the scene's vertical axis
    through the scene centroid by multiples of 360 / starts degrees."""
    pivot = scene.mean(axis=0)
    poses = []
    for angle in 2.0 * np.pi * np.arange(starts) / starts:
        c, s = np.cos(angle), np.sin(angle)
        turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        poses.append((turn @ rotation, pivot + turn @ (translation - pivot)))
    return poses


def best_of_starts(scene, run, rotation, translation, starts: int) -> PoseEstimate:
    """Run ``run(rotation, translation)`` from each yaw start; keep the lowest residual.
    Raises EstimationError rather than return a non-finite pose."""
    results = [run(r, t) for r, t in yaw_start_poses(scene, rotation, translation, starts)]
    best = min(results, key=lambda e: e.residual_m if np.isfinite(e.residual_m) else np.inf)
    values = np.concatenate([best.rotation.ravel(), best.translation, best.scale, [best.residual_m]])
    if not np.all(np.isfinite(values)):
        raise EstimationError("pose estimation diverged to a non-finite pose; check the clouds' units and overlap")
    return best
