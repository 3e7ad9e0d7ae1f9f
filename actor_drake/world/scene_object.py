"""The scene's object: its mesh (from the objects module or a file) and mass properties."""

from __future__ import annotations

import hashlib
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from actor_drake.errors import MeshError
from actor_drake.world.scenario import ObjectSettings

#: Meshes handed to Drake are written here, named by content, so repeated builds of
#: the same object reuse one file and files never change under a running Meshcat.
MESH_CACHE_DIR = Path(tempfile.gettempdir()) / "actor-drake-meshes"


@dataclass(frozen=True)
class SceneObject:
    mesh: trimesh.Trimesh
    category: str | None
    obj_path: Path
    mass_kg: float
    #: Centre of mass and rotational inertia about it, in the mesh frame (kg, m, kg m^2).
    com_m: np.ndarray
    inertia_kg_m2: np.ndarray


def load_object_mesh(settings: ObjectSettings) -> tuple[trimesh.Trimesh, str | None]:
    """The object's mesh (metres, mesh frame) and category, as the scenario names it."""
    from actor_drake import objects

    if settings.mesh:
        path = Path(settings.mesh)
        if not path.is_file():
            raise MeshError(f"object mesh not found: {path}")
        return objects.load_mesh(path), (settings.category or None)
    # A test object's name wins over the category it shares it with ("can"); a category
    # instance is "can:SEED" or a category name with ``seed``.
    if settings.name in objects.CATEGORIES and settings.name not in objects.TEST_OBJECTS:
        return objects.make_object(settings.name, settings.seed), settings.name
    return objects.load_object(settings.name)


def cached_obj(mesh: trimesh.Trimesh) -> Path:
    """Write ``mesh`` as OBJ into the cache (once per distinct mesh) and return the path."""
    vertices = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    digest = hashlib.sha1(vertices.tobytes() + faces.tobytes()).hexdigest()[:16]
    path = MESH_CACHE_DIR / f"object_{digest}.obj"
    if not path.is_file():
        MESH_CACHE_DIR.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(trimesh.exchange.obj.export_obj(
            trimesh.Trimesh(vertices, faces, process=False), include_normals=False,
            include_texture=False))
        tmp.replace(path)  # atomic, so a parallel build never reads half a file
    return path


def mass_properties(mesh: trimesh.Trimesh, density_kg_per_m3: float, mass_kg: float = 0.0):
    """Mass, centre of mass and central inertia of a uniform solid.

    A mesh that does not enclose a volume (open or inconsistently wound) uses its
    convex hull: the object is rigid, so only its dynamics, not its contact, change.
    """
    solid = mesh if (mesh.is_watertight and mesh.volume > 0) else mesh.convex_hull
    if not solid.volume > 0:
        raise MeshError("object mesh encloses no volume")
    volume = float(solid.volume)
    mass = mass_kg if mass_kg > 0 else density_kg_per_m3 * volume
    com = np.asarray(solid.center_mass, dtype=float)
    # trimesh's moment of inertia is about the centre of mass, for unit density.
    inertia = np.asarray(solid.moment_inertia, dtype=float) * (mass / volume)
    return mass, com, inertia


def make_scene_object(settings: ObjectSettings) -> SceneObject:
    mesh, category = load_object_mesh(settings)
    if len(mesh.faces) == 0:
        raise MeshError("object mesh has no faces")
    mass, com, inertia = mass_properties(mesh, settings.density_kg_per_m3, settings.mass_kg)
    return SceneObject(mesh=mesh, category=category, obj_path=cached_obj(mesh), mass_kg=mass,
                       com_m=com, inertia_kg_m2=inertia)
