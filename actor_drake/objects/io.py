"""Reading user meshes (with repair), placing them on the table, and writing OBJ for Drake.

Real meshes are often not watertight. :func:`repair_mesh` merges duplicated vertices,
drops degenerate and repeated triangles, makes the winding consistent and outward, and
closes small holes; what it cannot fix is reported as a :class:`MeshRepairWarning`, and
only what cannot be used at all (unreadable, empty, no area, flat) raises ``MeshError``.
"""

from __future__ import annotations

import io
import os
import warnings
from pathlib import Path

import numpy as np
import trimesh

from actor_drake.errors import MeshError, UnknownCategoryError
from actor_drake.files import write_text

MESH_SUFFIXES = (".obj", ".stl", ".ply", ".glb", ".gltf", ".off")

MAX_HOLE_PERIMETER_RATIO = 0.5
"""Holes whose boundary is shorter than this fraction of the bounding-box diagonal (or
that miss just one triangle or quad) are closed; longer boundaries (the open top of a
single-surface cup) are left open, since capping them would change the object's shape."""


class MeshRepairWarning(UserWarning):
    """A mesh was loaded but has a defect that repair could not remove."""


def load_mesh(path, repair: bool = True, metres: bool = True) -> trimesh.Trimesh:
    """Read a triangle mesh (OBJ, STL, PLY, GLB/glTF, OFF) as one ``trimesh.Trimesh``.

    Scenes (glTF, multi-object OBJ) are flattened with their transforms applied. The mesh
    keeps the file's coordinates and units; see :func:`place_on_table`. With ``metres``
    (the default) a size outside 1 cm to 2 m is warned about; pass False when the caller
    rescales the mesh anyway.
    """
    path = Path(path)
    if path.is_dir():
        raise MeshError(f"mesh file {path} is a folder, not a file")
    if not path.is_file():
        raise MeshError(f"mesh file not found: {path}")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise MeshError(f"unsupported mesh format {path.suffix!r} for {path} (use {', '.join(MESH_SUFFIXES)})")
    if path.stat().st_size == 0:
        raise MeshError(f"mesh file is empty: {path}")
    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except Exception as error:  # trimesh raises many types for corrupt files
        raise MeshError(f"cannot read mesh {path}: {str(error).splitlines()[0] if str(error) else type(error).__name__}") from None
    if isinstance(loaded, trimesh.Scene):  # force="mesh" yields a Scene only when it is empty
        loaded = trimesh.Trimesh()
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise MeshError(f"mesh file has no triangles: {path}")
    mesh = trimesh.Trimesh(vertices=np.asarray(loaded.vertices, float), faces=np.asarray(loaded.faces), process=False)
    if not repair:
        return mesh
    mesh = repair_mesh(mesh, name=path.name)
    size = float(np.max(mesh.extents))
    if metres and not 0.01 <= size <= 2.0:
        warnings.warn(f"{path.name} is {size:g} units across: meshes are read as metres (is it in millimetres?)",
                      MeshRepairWarning, stacklevel=2)
    return mesh


def repair_mesh(mesh: trimesh.Trimesh, name: str = "mesh") -> trimesh.Trimesh:
    """A repaired copy of ``mesh``; the fixes made are listed in ``metadata["repairs"]``."""
    vertices = np.asarray(mesh.vertices, float)
    faces = np.asarray(mesh.faces, np.int64)
    repairs = []
    finite = np.isfinite(vertices).all(axis=1)
    if not finite.all():
        faces = faces[finite[faces].all(axis=1)]
        repairs.append(f"dropped {int((~finite).sum())} non-finite vertices")
    if len(faces) == 0:
        raise MeshError(f"{name} has no triangles with finite vertices")
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    mesh.remove_unreferenced_vertices()  # also the non-finite ones, before merging
    n_vertices = len(mesh.vertices)
    mesh.merge_vertices()
    if len(mesh.vertices) < n_vertices:
        repairs.append(f"merged {n_vertices - len(mesh.vertices)} duplicated vertices")
    n_faces = len(mesh.faces)
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.update_faces(mesh.unique_faces())
    if len(mesh.faces) < n_faces:
        repairs.append(f"dropped {n_faces - len(mesh.faces)} degenerate or repeated triangles")
    mesh.remove_unreferenced_vertices()
    if len(mesh.faces) == 0 or mesh.area <= 0.0:
        raise MeshError(f"{name} has zero surface area")
    if np.min(mesh.extents) <= 1e-6 * np.max(mesh.extents):
        raise MeshError(f"{name} is flat (no thickness along one axis)")

    trimesh.repair.fix_winding(mesh)  # consistent loops first, so holes are walkable
    filled = fill_small_holes(mesh)
    if filled:
        repairs.append(f"closed {filled} hole(s)")
    trimesh.repair.fix_normals(mesh)  # consistent winding, outward when closed
    mesh.metadata["repairs"] = repairs

    if not mesh.is_watertight:
        open_edges = int((np.bincount(mesh.edges_unique_inverse, minlength=len(mesh.edges_unique)) == 1).sum())
        warnings.warn(f"{name} is not watertight after repair ({open_edges} open edges): it can be touched "
                      "and sampled, but its volume and inside are undefined", MeshRepairWarning, stacklevel=2)
    elif not mesh.is_winding_consistent:
        warnings.warn(f"{name} has inconsistent triangle winding after repair", MeshRepairWarning, stacklevel=2)
    return mesh


def fill_small_holes(mesh: trimesh.Trimesh, max_perimeter_ratio: float = MAX_HOLE_PERIMETER_RATIO) -> int:
    """Close each boundary loop of at most four edges or shorter than ``max_perimeter_ratio``
    times the bounding-box diagonal with a fan around its centroid, in place. Returns how
    many were closed."""
    faces = np.asarray(mesh.faces)
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    _, inverse, counts = np.unique(np.sort(directed, axis=1), axis=0, return_inverse=True, return_counts=True)
    boundary = directed[counts[inverse.ravel()] == 1]
    limit = max_perimeter_ratio * float(np.linalg.norm(mesh.extents))
    vertices, new_faces, n_vertices = [np.asarray(mesh.vertices)], [faces], len(mesh.vertices)
    for loop in boundary_loops(boundary):
        ring = np.asarray(mesh.vertices)[loop]
        if len(loop) > 4 and np.linalg.norm(ring - np.roll(ring, -1, axis=0), axis=1).sum() > limit:
            continue
        # Boundary edge a->b lies in an existing face; the fill uses b->a to match its winding.
        vertices.append(ring.mean(axis=0, keepdims=True))
        new_faces.append(np.column_stack([np.roll(loop, -1), loop, np.full(len(loop), n_vertices)]))
        n_vertices += 1
    filled = len(vertices) - 1
    if filled:
        mesh.vertices = np.vstack(vertices)
        mesh.faces = np.vstack(new_faces)
    return filled


def boundary_loops(edges: np.ndarray) -> list[np.ndarray]:
    """Split directed boundary edges ``(E, 2)`` into simple vertex loops. Where a hole
    pinches through a vertex (two loops touch), each pass through it closes a loop.
    Edges that do not close up (inconsistent winding) are dropped."""
    outgoing: dict[int, list[int]] = {}
    for start, end in edges.tolist():  # boundary edges only: a few per hole
        outgoing.setdefault(start, []).append(end)
    loops = []
    while outgoing:
        start = next(iter(outgoing))
        trail, position = [start], {start: 0}
        while True:
            ends = outgoing.get(trail[-1])
            if not ends:
                break  # an open chain: not a hole that can be capped
            nxt = ends.pop()
            if not ends:
                del outgoing[trail[-1]]
            if nxt in position:  # closed a simple loop: cut it off, continue the trail
                cut = position[nxt]
                loop = trail[cut:]
                for v in loop[1:]:
                    del position[v]
                trail = trail[:cut + 1]
                if len(loop) >= 3:
                    loops.append(np.asarray(loop))
                if nxt == start and start not in outgoing:
                    break
                continue
            position[nxt] = len(trail)
            trail.append(nxt)
    return loops


def place_on_table(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """A copy moved so its bounding box is centred on the z axis and rests on z = 0."""
    placed = mesh.copy()
    low, high = placed.bounds
    placed.apply_translation([-(low[0] + high[0]) / 2, -(low[1] + high[1]) / 2, -low[2]])
    return placed


def load_object(name_or_path):
    """``(mesh, category or None)`` for a test object name (``bottle_1``), a training
    instance ``category:seed`` (``cup:12``), an instance of one generator family
    ``category:family:seed`` (``cup:square-handle:3``; the held-out families are where
    settings are chosen) or a mesh file (placed on the table)."""
    from actor_drake.objects.catalog import CATEGORIES, make_object, make_test_object
    from actor_drake.objects.families import families, make_family_object
    from actor_drake.objects.test_objects import TEST_OBJECTS

    text = os.fspath(name_or_path)
    if text in TEST_OBJECTS:
        return make_test_object(text), TEST_OBJECTS[text]
    parts = text.split(":")
    if len(parts) == 2 and parts[0] in CATEGORIES and parts[1].isdigit():
        return make_object(parts[0], int(parts[1])), parts[0]
    if len(parts) == 3 and parts[0] in CATEGORIES and parts[2].isdigit():
        category, family, seed = parts
        if family not in families(category):
            raise UnknownCategoryError(f"unknown {category} family {family!r}; choose one of {', '.join(families(category))}")
        return place_on_table(make_family_object(category, int(seed), family)), category
    if Path(text).suffix.lower() in MESH_SUFFIXES or os.sep in text or Path(text).exists():
        return place_on_table(load_mesh(text)), None
    raise UnknownCategoryError(
        f"unknown object {text!r}; use a test object ({', '.join(TEST_OBJECTS)}), "
        f"CATEGORY:SEED or CATEGORY:FAMILY:SEED ({', '.join(CATEGORIES)}) or a mesh file")


def write_obj(mesh: trimesh.Trimesh, path) -> Path:
    """Write vertices and triangles as a plain Wavefront OBJ (no materials), which Drake
    reads for visual, proximity and hydroelastic geometry. Creates parent folders; writes
    atomically (a temporary file renamed over ``path``); refuses non-finite vertices."""
    path = Path(path)
    faces = np.asarray(mesh.faces)
    vertices = np.asarray(mesh.vertices, float)
    if len(faces) == 0:
        raise MeshError(f"refusing to write a mesh without triangles to {path}")
    if not np.all(np.isfinite(vertices)):
        raise MeshError(f"refusing to write a mesh with non-finite vertices to {path}")
    stream = io.StringIO()
    stream.write(f"# actor-drake mesh: {len(vertices)} vertices, {len(faces)} triangles, metres\n")
    np.savetxt(stream, vertices, fmt="v %.9g %.9g %.9g")
    np.savetxt(stream, faces + 1, fmt="f %d %d %d")
    write_text(path, stream.getvalue())
    return path
