"""Synthetic tactile pose-estimation cases shared by ``bench_estimation`` and
``tune_tiqf``: objects, tactile-like scene clouds, ground-truth and initial poses.

A tactile-like scene is what touches from the side and pinches from above can reach:
the first hits of horizontal rays aimed at the object's axis from random azimuths and
heights, and of vertical rays from above (never the bottom face, never an inner wall
hidden behind an outer one), with about 1 mm of Gaussian noise.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import trimesh
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from actor_drake.objects import TEST_OBJECTS, make_object, make_test_object
from actor_drake.pointcloud import sample_surface

MODEL_POINTS_N = 2048
#: Samples of the surface for ADI against the surface: the paper's ADI on a 2048-point
#: cloud reads about 2.5 mm for a perfectly placed body of revolution turned about its
#: axis (the cloud's own spacing), which this one brings to about 0.5 mm.
SURFACE_POINTS_N = 40000
TOP_RAY_FRACTION = 0.25
NOISE_M = 1e-3


def test_objects() -> dict[str, tuple[trimesh.Trimesh, str]]:
    """The nine test objects (name -> (mesh, category))."""
    return {name: (make_test_object(name), category) for name, category in TEST_OBJECTS.items()}


#: Free space from the benchmark's touch rays: cells on a grid of this edge holding a
#: point of a ray's path that ends at least ``FREE_STOP_M`` before its hit (the job's
#: occupancy grid also uses 1 cm cells).
FREE_RESOLUTION_M = 0.01
FREE_STOP_M = 0.01
FREE_MARGIN_M = 0.05


@dataclass(frozen=True)
class Conditions:
    """What a scene and its start look like (defaults: the original benchmark).

    Attributes:
        noise_m: standard deviation of the Gaussian contact noise.
        outlier_fraction: share of scene points replaced by points drawn uniformly in
            the object's bounding box grown by 3 cm (spurious contacts).
        one_sided: touches only from azimuths within 60 degrees of one direction (and
            top touches only on that half), as when one side of the object is out of reach.
        yaw_error_max_deg: the start is turned by a uniform yaw up to this...
        tilt_error_max_deg: ...and tilted about a random horizontal axis by a uniform
            angle up to this; with both None, the original start: a random axis, up to
            ``rotation_error_max_deg``.
        rotation_error_max_deg, translation_error_max_m: the original start's errors.
        exact_error: yaw and tilt of exactly their maxima (the yaw's sign at random),
            for curves over the error, instead of uniform up to them.
    """

    noise_m: float = NOISE_M
    outlier_fraction: float = 0.0
    one_sided: bool = False
    yaw_error_max_deg: float | None = None
    tilt_error_max_deg: float | None = None
    rotation_error_max_deg: float = 30.0
    translation_error_max_m: float = 0.02
    exact_error: bool = False

    def describe(self) -> str:
        bound = "" if self.exact_error else "up to "
        start = (f"start up to {self.rotation_error_max_deg:g} deg (random axis)" if self.yaw_error_max_deg is None
                 else f"start yaw {bound}{self.yaw_error_max_deg:g} deg, tilt {bound}{self.tilt_error_max_deg or 0:g} deg")
        return (f"{start} and {self.translation_error_max_m * 100:g} cm off; {self.noise_m * 1e3:g} mm noise; "
                f"{self.outlier_fraction * 100:g} % outliers; {'one side' if self.one_sided else 'all around'}")


def tactile_scene(mesh: trimesh.Trimesh, n: int, rng: np.random.Generator, noise_m: float = NOISE_M,
                  one_sided: bool = False, return_rays: bool = False):
    """``n`` tactile-like contact points on the sides and top of an upright mesh (and,
    with ``return_rays``, the origins of the rays that found them and their exact hits)."""
    (x0, y0, z0), (x1, y1, z1) = mesh.bounds
    reach = 2.0 * max(x1 - x0, y1 - y0) + 0.1
    side = rng.uniform(0.0, 2.0 * np.pi)
    points, origins_hit = [], []
    while sum(len(p) for p in points) < n:
        k = 2 * n
        top = rng.random(k) < TOP_RAY_FRACTION
        azimuth = side + rng.uniform(-np.pi / 3, np.pi / 3, k) if one_sided else rng.uniform(0.0, 2.0 * np.pi, k)
        height = rng.uniform(z0 + 0.05 * (z1 - z0), z1 - 0.02 * (z1 - z0), k)
        radial = np.column_stack([np.cos(azimuth), np.sin(azimuth), np.zeros(k)])
        origins = np.column_stack([np.zeros(k), np.zeros(k), height]) + reach * radial
        directions = -radial
        top_xy = np.column_stack([rng.uniform(x0, x1, top.sum()), rng.uniform(y0, y1, top.sum())])
        if one_sided:  # the half facing the reachable side
            facing = np.array([np.cos(side), np.sin(side)])
            top_xy -= np.minimum(top_xy @ facing, 0.0)[:, None] * facing
        origins[top] = np.column_stack([top_xy, np.full(top.sum(), z1 + 0.05)])
        directions[top] = [0.0, 0.0, -1.0]
        hits, ray_index, _ = mesh.ray.intersects_location(origins, directions, multiple_hits=False)
        points.append(hits)
        origins_hit.append(origins[ray_index])
    exact = np.concatenate(points)[:n]
    cloud = exact + rng.normal(0.0, noise_m, exact.shape)
    return (cloud, np.concatenate(origins_hit)[:n], exact) if return_rays else cloud


def free_space_of_rays(origins, hits, lower, upper):
    """FreeSpace of the cells the rays crossed before their hits (within the box)."""
    from actor_drake.estimation import FreeSpace

    samples = []
    for origin, hit in zip(origins, hits):
        length = np.linalg.norm(hit - origin)
        steps = np.arange(0.0, max(length - FREE_STOP_M, 0.0), FREE_RESOLUTION_M / 3)
        samples.append(origin + steps[:, None] * (hit - origin) / length)
    shape = np.maximum(np.ceil((upper - lower) / FREE_RESOLUTION_M), 1)
    return FreeSpace.from_points(np.concatenate(samples), FREE_RESOLUTION_M, lower, shape)


def add_outliers(cloud: np.ndarray, fraction: float, rng, lower, upper) -> np.ndarray:
    """The cloud with a share ``fraction`` of its points replaced by uniform points in the box."""
    count = int(round(fraction * len(cloud)))
    if count == 0:
        return cloud
    out = cloud.copy()
    out[rng.choice(len(cloud), count, replace=False)] = rng.uniform(lower, upper, (count, 3))
    return out


@dataclass(frozen=True)
class Case:
    """One registration problem: scene, model, truth and a perturbed start."""

    name: str
    n_points: int
    scene: np.ndarray
    model: np.ndarray
    truth_points: np.ndarray  # the scene object's own dense cloud, for ADI
    rotation_true: np.ndarray
    translation_true: np.ndarray
    scale_true: np.ndarray
    rotation_init: np.ndarray
    translation_init: np.ndarray
    free_space: object = None  # FreeSpace of the touch rays (world frame)
    surface_tree: object = None  # KD-tree of a dense sample of the object (its own frame)


def random_rotation_error(rng, max_angle_rad: float) -> np.ndarray:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    return Rotation.from_rotvec(axis * rng.uniform(0.0, max_angle_rad)).as_matrix()


def yaw_tilt_error(rng, yaw_max_deg: float, tilt_max_deg: float, exact: bool = False) -> np.ndarray:
    """A tilt about a random horizontal axis (uniform angle up to ``tilt_max_deg``) after a
    yaw (uniform in +-``yaw_max_deg``); with ``exact``, of exactly those angles."""
    azimuth = rng.uniform(0.0, 2.0 * np.pi)
    tilt_deg = tilt_max_deg if exact else rng.uniform(0.0, tilt_max_deg)
    yaw_deg = rng.choice([-1.0, 1.0]) * yaw_max_deg if exact else rng.uniform(-yaw_max_deg, yaw_max_deg)
    tilt = Rotation.from_rotvec(np.deg2rad(tilt_deg) * np.array([np.cos(azimuth), np.sin(azimuth), 0.0]))
    return (tilt * Rotation.from_euler("z", yaw_deg, degrees=True)).as_matrix()


def make_cases(objects, n_points_list, trials: int, category_level: bool, seed: int = 0,
               max_rotation_error_rad: float | None = None, max_translation_error_m: float | None = None,
               conditions: Conditions = Conditions()):
    """Cases over objects x point counts x trials; each trial draws a fresh true pose
    (a turn about the vertical, a place on the table), scene and initial error."""
    if max_rotation_error_rad is not None:
        conditions = replace(conditions, rotation_error_max_deg=float(np.rad2deg(max_rotation_error_rad)))
    if max_translation_error_m is not None:
        conditions = replace(conditions, translation_error_max_m=max_translation_error_m)
    rng = np.random.default_rng(seed)
    cases = []
    for index, (name, (mesh, category)) in enumerate(objects.items()):
        truth_points = sample_surface(mesh, MODEL_POINTS_N, seed=index)
        surface_tree = cKDTree(sample_surface(mesh, SURFACE_POINTS_N, seed=500 + index))
        if category_level:
            other = make_object(category, seed=1000 + index)  # another instance of the category
            model = sample_surface(other, MODEL_POINTS_N, seed=index)
            scale_true = np.ptp(truth_points, axis=0) / np.ptp(model, axis=0)
        else:
            model, scale_true = truth_points, np.ones(3)
        for n in n_points_list:
            for _ in range(trials):
                rotation_true = Rotation.from_euler("z", rng.uniform(0.0, 2.0 * np.pi)).as_matrix()
                translation_true = np.array([*rng.uniform(-0.1, 0.1, 2), 0.0])
                local, origins, exact = tactile_scene(mesh, n, rng, conditions.noise_m, conditions.one_sided,
                                                      return_rays=True)
                lower, upper = mesh.bounds[0] - 0.03, mesh.bounds[1] + 0.03
                local = add_outliers(local, conditions.outlier_fraction, rng, lower, upper)
                scene = local @ rotation_true.T + translation_true
                body = mesh.vertices @ rotation_true.T + translation_true
                free = free_space_of_rays(origins @ rotation_true.T + translation_true,
                                          exact @ rotation_true.T + translation_true,
                                          body.min(axis=0) - FREE_MARGIN_M, body.max(axis=0) + FREE_MARGIN_M)
                direction = rng.normal(size=3)
                direction /= np.linalg.norm(direction)
                if conditions.yaw_error_max_deg is None:
                    error = random_rotation_error(rng, np.deg2rad(conditions.rotation_error_max_deg))
                else:
                    error = yaw_tilt_error(rng, conditions.yaw_error_max_deg, conditions.tilt_error_max_deg or 0.0,
                                           conditions.exact_error)
                cases.append(Case(
                    name, n, scene, model, truth_points, rotation_true, translation_true, scale_true,
                    error @ rotation_true,
                    translation_true + direction * rng.uniform(0.0, conditions.translation_error_max_m), free,
                    surface_tree))
    return cases


@dataclass(frozen=True)
class Outcome:
    """Per-case results of one method: ADI (m), scale error norm, seconds (wall),
    failures, surface distance of the placed, scaled model (m), the estimates, ADI
    against the dense surface (m) and CPU seconds."""

    adi_m: np.ndarray
    scale_error: np.ndarray
    seconds: np.ndarray
    failures: int
    surface_m: np.ndarray = None
    estimates: tuple = ()
    adi_surface_m: np.ndarray = None
    cpu_seconds: np.ndarray = None

    @property
    def inlier_fraction(self) -> np.ndarray:
        return np.array([e.inlier_fraction for e in self.estimates])


def estimator(method: str, global_init: bool, category_level: bool = False, config=None, init_config=None,
              free_space: bool = True, table: bool = False):
    """``case -> PoseEstimate`` for ``evaluate``: ``method`` from the case's start, as a
    local refinement or behind the global initialisation (scored with the case's free
    space unless ``free_space`` is False; with ``table``, told that the object stands on
    z = 0, as every case's object does)."""
    from actor_drake.estimation import GlobalInitConfig, estimate_pose

    initialization = (init_config or GlobalInitConfig()) if global_init else None

    def run(case):
        return estimate_pose(case.scene, case.model, method, category_level, config,
                             initial_rotation=case.rotation_init, initial_translation=case.translation_init,
                             initialization=initialization, free_space=case.free_space if free_space else None,
                             support_z_m=0.0 if table else None)

    return run


def evaluate(estimate, cases) -> Outcome:
    """Run ``estimate(case) -> PoseEstimate`` on every case. ADI is the paper's, on the
    scene object's own 2048-point cloud at the true and the estimated rigid pose (the
    scale is judged separately, as the norm of the per-axis scale error, and with the
    pose as the surface distance of the placed, scaled model); ``adi_surface_m`` takes
    the nearest point on a dense sample of the surface instead."""
    import time

    from actor_drake.errors import EstimationError
    from actor_drake.metrics import adi, nearest_distances

    adis, scale_errors, surfaces, seconds, cpu, estimates, adi_surface, failures = [], [], [], [], [], [], [], 0
    for case in cases:
        start, start_cpu = time.perf_counter(), time.process_time()
        try:
            result = estimate(case)
        except EstimationError:
            failures += 1
            continue
        seconds.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
        adis.append(adi(case.truth_points, case.rotation_true, case.translation_true, result.rotation, result.translation))
        scale_errors.append(float(np.linalg.norm(result.scale - case.scale_true)))
        true_surface = case.truth_points @ case.rotation_true.T + case.translation_true
        surfaces.append(float(nearest_distances(true_surface, result.transform(case.model)).mean()))
        estimates.append(result)
        if case.surface_tree is not None:
            # ADI with the nearest point taken on the surface itself (a dense sample).
            placed = (case.truth_points @ case.rotation_true.T + case.translation_true - result.translation) @ result.rotation
            adi_surface.append(float(case.surface_tree.query(placed)[0].mean()))
    return Outcome(np.array(adis), np.array(scale_errors), np.array(seconds), failures, np.array(surfaces),
                   tuple(estimates), np.array(adi_surface), np.array(cpu))
