"""The synthetic category-level dataset: full surface clouds of random object instances and
the sparse inputs made from them (the paper's voxel-grid subsampling, plus tactile-like
subsampling of only what a gripper can reach).

One model is trained for all categories, conditioned on nothing, so that
``reconstruct(points, category=None)`` works for objects of unknown category; the split
between training and validation is by instance (disjoint seed ranges), and the nine test
objects of ``actor_drake.objects.TEST_OBJECTS`` are separate hand-made shapes that no seed
generates.

Frames: an input cloud is normalised into the unit cube by ITS OWN bounding box (exactly what
inference can do, since it sees only the sparse cloud), and the full 2048-point target is
expressed in that same frame. The network thereby learns to extrapolate beyond the sparse
cloud's box (e.g. down to the unseen base of a tactile cloud) instead of assuming that the
input spans the object.
"""

from __future__ import annotations

import hashlib
import inspect
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from actor_drake.pointcloud import N_IN, UnitCubeNormalization, sample_surface, voxel_subsample_to_count

#: Where generated clouds are cached by default (not part of the repository); the
#: ACTOR_DRAKE_CACHE environment variable, read when clouds are cached, moves it.
DEFAULT_CACHE_DIR = Path("~/.cache/actor-drake").expanduser()


def cache_path(cache_dir: Path | None) -> Path | None:
    """The cache folder to use: ``cache_dir`` (None: no cache), or for the default one,
    ACTOR_DRAKE_CACHE if set."""
    if cache_dir is None:
        return None
    if Path(cache_dir) == DEFAULT_CACHE_DIR and os.environ.get("ACTOR_DRAKE_CACHE"):
        return Path(os.environ["ACTOR_DRAKE_CACHE"]).expanduser()
    return Path(cache_dir)

MeshFactory = Callable[[str, int], object]


#: Lowest height above the table (m) of the explore job's contacts: the simulated UR5's
#: pads stay above the fingertips' table clearance. Benchmarks draw "as explored" clouds
#: above it; training draws tactile-like inputs above heights up to a little more.
ROBOT_REACH_FLOOR_M = 0.035


@dataclass(frozen=True)
class DatasetConfig:
    """Which instances to generate and how inputs are made from them."""

    #: Categories to train on; None means all of ``actor_drake.objects.CATEGORIES``.
    categories: tuple[str, ...] | None = None
    #: Training instances per category (seeds ``train_seed_start ...``).
    train_instances_per_category: int = 200
    #: Validation instances per category (seeds ``val_seed_start ...``, disjoint).
    val_instances_per_category: int = 8
    train_seed_start: int = 0
    val_seed_start: int = 1_000_000
    #: Surface points per instance (the paper's N_in).
    n_points: int = N_IN
    #: Range of input sizes (the paper: voxel-grid subsampling to 40 to 120 points).
    min_input_points: int = 40
    max_input_points: int = 120
    #: Probability that an input is tactile-like rather than uniform voxel subsampling.
    tactile_fraction: float = 0.5
    #: Tactile-like inputs drop points lower than this above the table (a gripper pad
    #: cannot reach the very bottom of the object).
    tactile_min_height_m: float = 0.004
    #: ... and points whose outward normal points down more steeply than this (n_z below).
    tactile_min_normal_z: float = -0.5
    #: Standard deviation of the Gaussian noise added to input points (contact noise).
    input_noise_m: float = 0.0005
    #: Rotate every sample by a random yaw about the vertical axis (objects stand upright
    #: but at any heading in a scene).
    random_yaw: bool = True
    #: Normalise by the input's bounding box extended down to the plane the object rests
    #: on (z = 0 of the mesh; the table in a scene). A robot cannot touch the lowest few
    #: centimetres of an object (its fingertips stay above the table), so the input's own
    #: box misses the bottom; the table's height is known, so the network is told it.
    floor_normalization: bool = True
    #: Tactile-like inputs also drop points below a height drawn uniformly from this range
    #: (metres above the table): the simulated UR5's lowest contacts are 3 to 4 cm up.
    tactile_reach_floor_range_m: tuple[float, float] = (0.004, 0.045)
    #: Share of tactile-like inputs that cover only the top of the object: their floor is
    #: drawn from ``tactile_top_only_floor_range`` (fractions of the object's height). An
    #: explored cloud of a tall object with a thin stem or a narrow waist (the wine glass)
    #: starts half-way up: the gripper cannot reach lower, and the network must still put
    #: the object on the table. 0: none (the earlier training).
    tactile_top_only_fraction: float = 0.0
    tactile_top_only_floor_range: tuple[float, float] = (0.3, 0.6)
    #: Share of tactile-like inputs made of contact patches, as an explored cloud is: the
    #: reachable points within a radius (drawn from ``tactile_patch_radius_range_m``) of a
    #: few touched places (their count drawn from ``tactile_patch_count_range``), not the
    #: whole reachable surface spread evenly (the explore job's clouds cluster where the
    #: gripper touched). 0: none (the earlier training).
    tactile_patch_fraction: float = 0.0
    tactile_patch_count_range: tuple[int, int] = (3, 8)
    tactile_patch_radius_range_m: tuple[float, float] = (0.01, 0.025)
    #: Augmentation: every sample is scaled along x, y and z (after the yaw) by factors
    #: drawn from this range (1, 1: none), and tilted about a random horizontal axis by up
    #: to ``max_tilt_rad``, then set back on its lowest point.
    anisotropic_scale_range: tuple[float, float] = (1.0, 1.0)
    max_tilt_rad: float = 0.0
    #: Which generator makes the instances (see ``GENERATORS``).
    generator: str = "families"
    #: Validation instances per category of the held-out generator families (seeds from
    #: ``family_val_seed_start``); 0 for none (a factory without families).
    family_val_instances_per_category: int = 0
    family_val_seed_start: int = 2_000_000

    def resolved_categories(self) -> tuple[str, ...]:
        if self.categories:
            return tuple(self.categories)
        from actor_drake.objects import CATEGORIES

        return tuple(CATEGORIES)


@dataclass
class CloudSet:
    """Full clouds of a set of instances: ``points`` and outward ``normals`` ``(M, P, 3)``
    in metres (float32), ``reachable`` ``(M, P)`` bool (could a gripper touch the point),
    ``category`` ``(M,)`` indices into ``categories``, ``seed`` ``(M,)``."""

    points: np.ndarray
    normals: np.ndarray
    reachable: np.ndarray
    category: np.ndarray
    seed: np.ndarray
    categories: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.points)

    def select(self, mask: np.ndarray) -> "CloudSet":
        return CloudSet(self.points[mask], self.normals[mask], self.reachable[mask],
                        self.category[mask], self.seed[mask], self.categories)


def reachable_mask(mesh, points: np.ndarray, normals: np.ndarray, min_height_m: float,
                   min_normal_z: float) -> np.ndarray:
    """Which surface points a gripper could touch: above ``min_height_m`` (not on the face
    resting on the table), not facing steeply down, and visible from outside along their
    normal (a ray leaving the point along the normal escapes the mesh; this removes e.g. a
    cup's inner wall). Heights are measured from the mesh's lowest point."""
    import open3d as o3d

    height = points[:, 2] - float(np.asarray(mesh.vertices)[:, 2].min())
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, dtype=np.float32)),
                        o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.uint32)))
    extent = float(np.max(np.ptp(points, axis=0)))
    rays = np.hstack([points + 1e-4 * extent * normals, normals]).astype(np.float32)
    escapes = np.isinf(scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy())
    return (height >= min_height_m) & (normals[:, 2] >= min_normal_z) & escapes


#: Training generators: every category's training families mixed, or the parametric
#: generator alone (the family of the test objects; the data of the first shipped weights).
GENERATORS = ("families", "parametric")


def _default_factory(generator: str = "families") -> MeshFactory:
    if generator == "parametric":
        from actor_drake.objects import make_object

        return make_object
    if generator != "families":
        raise ValueError(f"generator must be one of {GENERATORS}, got {generator!r}")
    from actor_drake.objects.families import make_training_object

    return make_training_object


def _held_out_family_factory() -> MeshFactory:
    from actor_drake.objects.families import make_held_out_family_object

    return make_held_out_family_object


def _factory_fingerprint(factory: MeshFactory) -> str:
    """A hash of the generator's source, so that a changed generator invalidates caches."""
    module = inspect.getmodule(factory)
    try:
        package = module.__name__.split(".")[0] if module else ""
        files = sorted(Path(inspect.getfile(module)).parent.glob("*.py")) if package == "actor_drake" else [
            Path(inspect.getfile(module))]
        text = b"".join(f.read_bytes() for f in files)
    except (TypeError, OSError):
        text = getattr(factory, "__qualname__", repr(factory)).encode()
    return hashlib.sha1(text).hexdigest()[:12]


def generate_clouds(categories, seeds, config: DatasetConfig, factory: MeshFactory | None = None,
                    cache_dir: Path | None = DEFAULT_CACHE_DIR, progress: bool = False) -> CloudSet:
    """Sample ``config.n_points`` surface points (and normals and reachability) of
    ``factory(category, seed)`` for every category and seed, loading from or saving to a
    ``.npz`` cache keyed by everything that changes the result."""
    factory = factory or _default_factory(config.generator)
    categories = tuple(categories)
    seeds = tuple(int(s) for s in seeds)
    key = hashlib.sha1(repr((categories, seeds, config.n_points, config.tactile_min_height_m,
                             config.tactile_min_normal_z, _factory_fingerprint(factory), 1)).encode()).hexdigest()[:16]
    folder = cache_path(cache_dir)
    path = folder / f"clouds_{key}.npz" if folder is not None else None
    if path is not None and path.exists():
        data = np.load(path)
        return CloudSet(data["points"], data["normals"], data["reachable"], data["category"], data["seed"], categories)

    pairs = [(c, s) for c in range(len(categories)) for s in seeds]
    if progress:
        from tqdm import tqdm

        pairs = tqdm(pairs, desc="sampling object surfaces", unit="object")
    points, normals, reachable = [], [], []
    for category_index, seed in pairs:
        mesh = factory(categories[category_index], seed)
        p, n = sample_surface(mesh, config.n_points, seed=seed, return_normals=True)
        points.append(p.astype(np.float32))
        normals.append(n.astype(np.float32))
        reachable.append(reachable_mask(mesh, p, n, config.tactile_min_height_m, config.tactile_min_normal_z))
    clouds = CloudSet(np.stack(points), np.stack(normals), np.stack(reachable),
                      np.repeat(np.arange(len(categories)), len(seeds)), np.tile(np.array(seeds), len(categories)),
                      categories)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        temporary = path.with_name(f"{path.stem}.{os.getpid()}.tmp.npz")  # ranks may race
        np.savez_compressed(temporary, points=clouds.points, normals=clouds.normals, reachable=clouds.reachable,
                            category=clouds.category, seed=clouds.seed)
        os.replace(temporary, path)
    return clouds


def train_and_validation_clouds(config: DatasetConfig, factory: MeshFactory | None = None,
                                cache_dir: Path | None = DEFAULT_CACHE_DIR, progress: bool = False):
    """The training and validation :class:`CloudSet` of ``config`` (disjoint seeds)."""
    categories = config.resolved_categories()
    train = generate_clouds(categories, range(config.train_seed_start,
                                              config.train_seed_start + config.train_instances_per_category),
                            config, factory, cache_dir, progress)
    val = generate_clouds(categories, range(config.val_seed_start,
                                            config.val_seed_start + config.val_instances_per_category),
                          config, factory, cache_dir, progress)
    return train, val


def family_validation_clouds(config: DatasetConfig, factory: MeshFactory | None = None,
                             cache_dir: Path | None = DEFAULT_CACHE_DIR, progress: bool = False) -> CloudSet | None:
    """Validation clouds of the held-out generator families (never drawn for training), or
    None when ``config.family_val_instances_per_category`` is 0."""
    if config.family_val_instances_per_category <= 0:
        return None
    seeds = range(config.family_val_seed_start, config.family_val_seed_start + config.family_val_instances_per_category)
    return generate_clouds(config.resolved_categories(), seeds, config, factory or _held_out_family_factory(),
                           cache_dir, progress)


def yaw_rotation(angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def tactile_like_input(points: np.ndarray, reachable: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """A sparse cloud of ``n`` points like a tactile exploration gives: only reachable
    points (sides and top, not the resting face, not hidden inner walls), spread evenly by
    voxel-grid subsampling."""
    candidates = points[reachable] if np.count_nonzero(reachable) >= n else points
    return voxel_subsample_to_count(candidates, n, rng)


def patch_input(points: np.ndarray, candidates: np.ndarray, n: int, patches: int, radius_m: float,
                rng: np.random.Generator) -> np.ndarray:
    """A sparse cloud of ``n`` points from ``patches`` touched places: the ``candidates`` (a
    mask of ``points``; all points when fewer than ``n``) within ``radius_m`` of ``patches``
    random candidate points, spread by voxel-grid subsampling. Where the patches hold fewer
    than ``n`` points the radius grows until they do (a batch shares one input size). Raises
    ConfigError for fewer than one patch, a radius that is not a positive number or n < 1,
    and PointCloudError for a cloud of fewer than ``n`` points."""
    from actor_drake.errors import ConfigError, PointCloudError

    if int(patches) < 1 or int(n) < 1:
        raise ConfigError(f"patch inputs need at least one patch and one point, got {patches} patches, {n} points")
    if not (np.isfinite(radius_m) and radius_m > 0):
        raise ConfigError(f"patch radius must be a positive number of metres, got {radius_m!r}")
    if len(points) < n:
        raise PointCloudError(f"a patch input of {n} points needs a cloud of at least as many, got {len(points)}")
    pool = points[candidates] if np.count_nonzero(candidates) >= n else points
    centres = pool[rng.choice(len(pool), size=min(int(patches), len(pool)), replace=False)]
    distance = np.linalg.norm(pool[:, None, :] - centres[None, :, :], axis=2).min(axis=1)
    radius = float(radius_m)
    while np.count_nonzero(distance <= radius) < n:
        radius *= 1.25
    return voxel_subsample_to_count(pool[distance <= radius], n, rng)


def augment(points: np.ndarray, config: DatasetConfig, rng: np.random.Generator) -> np.ndarray:
    """Non-uniform scaling and a small tilt (``config``'s ranges), the result resting on
    its lowest point as before; the points unchanged (and no draw) when both are off."""
    low, high = config.anisotropic_scale_range
    if low == high == 1.0 and config.max_tilt_rad <= 0.0:
        return points
    floor = float(points[:, 2].min())
    points = points * rng.uniform(low, high, 3)
    if config.max_tilt_rad > 0.0:
        from scipy.spatial.transform import Rotation

        heading = rng.uniform(0.0, 2.0 * np.pi)
        axis = np.array([np.cos(heading), np.sin(heading), 0.0])
        points = points @ Rotation.from_rotvec(axis * rng.uniform(0.0, config.max_tilt_rad)).as_matrix().T
    points[:, 2] += floor - points[:, 2].min()
    return points


def make_input(points: np.ndarray, reachable: np.ndarray, n: int, tactile: bool, config: DatasetConfig,
               rng: np.random.Generator):
    """One training pair from a full cloud (metres): the sparse input and the full target,
    both normalised by the INPUT's unit-cube normalisation, and that normalisation."""
    if config.random_yaw:
        rotation = yaw_rotation(rng.uniform(0.0, 2.0 * np.pi))
        points = points @ rotation.T
    points = augment(points, config, rng)
    if tactile:
        height = points[:, 2] - points[:, 2].min()
        if config.tactile_top_only_fraction > 0.0 and rng.random() < config.tactile_top_only_fraction:
            low, high = config.tactile_top_only_floor_range
            floor_m = rng.uniform(low, high) * float(height.max())
        else:
            low, high = config.tactile_reach_floor_range_m
            floor_m = rng.uniform(low, high)
        reach = reachable & (height >= floor_m)
        reach = reach if np.count_nonzero(reach) >= n else reachable
        if config.tactile_patch_fraction > 0.0 and rng.random() < config.tactile_patch_fraction:
            patches = int(rng.integers(config.tactile_patch_count_range[0], config.tactile_patch_count_range[1] + 1))
            sparse = patch_input(points, reach, n, patches, rng.uniform(*config.tactile_patch_radius_range_m), rng)
        else:
            sparse = tactile_like_input(points, reach, n, rng)
    else:
        sparse = voxel_subsample_to_count(points, n, rng)
    if config.input_noise_m > 0:
        sparse = sparse + rng.normal(0.0, config.input_noise_m, sparse.shape)
    floor = float(points[:, 2].min()) if config.floor_normalization else None
    normalization = UnitCubeNormalization.fit(sparse, floor_z_m=floor)
    return normalization.apply(sparse), normalization.apply(points), normalization


def make_batch(clouds: CloudSet, indices: np.ndarray, config: DatasetConfig, rng: np.random.Generator,
               n: int | None = None, tactile: np.ndarray | None = None):
    """A batch ``(inputs (B, n, 3), targets (B, P, 3), extents_m (B,))`` as float32 arrays.
    All inputs of a batch share one size ``n`` (random in the configured range unless given)."""
    if n is None:
        n = int(rng.integers(config.min_input_points, config.max_input_points + 1))
    if tactile is None:
        tactile = rng.random(len(indices)) < config.tactile_fraction
    inputs, targets, extents = [], [], []
    for index, is_tactile in zip(indices, tactile):
        x, y, normalization = make_input(clouds.points[index].astype(np.float64), clouds.reachable[index], n,
                                         bool(is_tactile), config, rng)
        inputs.append(x)
        targets.append(y)
        extents.append(normalization.extent_m)
    return (np.stack(inputs).astype(np.float32), np.stack(targets).astype(np.float32),
            np.asarray(extents, dtype=np.float32))


def primitive_factory(category: str, seed: int):
    """Random trimesh primitives (cylinders, cones, capsules) standing on z = 0: a stand-in
    object generator for tests that must not depend on the objects module."""
    import trimesh

    rng = np.random.default_rng([seed, sum(map(ord, category))])
    radius, height = rng.uniform(0.02, 0.05), rng.uniform(0.06, 0.25)
    kind = sum(map(ord, category)) % 3
    if kind == 0:
        mesh = trimesh.creation.cylinder(radius=radius, height=height, sections=32)
    elif kind == 1:
        mesh = trimesh.creation.cone(radius=radius, height=height, sections=32)
    else:
        mesh = trimesh.creation.capsule(height=height, radius=radius, count=[16, 16])
    mesh.apply_translation([0.0, 0.0, -mesh.bounds[0, 2]])
    return mesh


__all__ = ["CloudSet", "DEFAULT_CACHE_DIR", "DatasetConfig", "augment", "family_validation_clouds", "generate_clouds", "make_batch", "make_input", "patch_input",
           "primitive_factory", "reachable_mask", "tactile_like_input", "train_and_validation_clouds",
           "yaw_rotation"]
