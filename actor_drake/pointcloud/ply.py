"""Minimal PLY reading and writing for point clouds (xyz, optional normals) and
triangle meshes. Writes binary little-endian; reads ascii and binary vertex data.

Coordinates are written as float32 where that keeps every point within
``FLOAT32_TOLERANCE_M`` of its value, else as float64: far from the origin float32's
spacing grows (6 cm at a million metres), and a cloud written there would collapse to a
few distinct points. Normals, unit vectors, are always float32."""

from __future__ import annotations

import numpy as np

from actor_drake.errors import PointCloudError
from actor_drake.files import read_bytes, write_bytes

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}


#: The most a coordinate may move when written as float32 (metres); beyond it a file is float64.
FLOAT32_TOLERANCE_M = 1e-6


def coordinate_type(points: np.ndarray) -> str:
    """``"<f4"`` where float32 keeps every coordinate within ``FLOAT32_TOLERANCE_M``,
    else ``"<f8"``."""
    if not len(points):
        return "<f4"
    rounded = points.astype(np.float32).astype(np.float64)
    return "<f4" if float(np.max(np.abs(rounded - points))) <= FLOAT32_TOLERANCE_M else "<f8"


def write_ply(path, points, normals=None, faces=None) -> None:
    """Write points (N, 3) with optional normals (N, 3) and triangle faces (F, 3), atomically
    (a temporary file renamed over ``path``), the coordinates as float32 or, where that would
    move one by more than a micrometre, float64. Non-finite values are refused, never written."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if not np.all(np.isfinite(points)):
        raise PointCloudError(f"refusing to write non-finite points to {path}")
    kind = coordinate_type(points)
    fields = [("x", kind), ("y", kind), ("z", kind)]
    if normals is not None:
        normals = np.asarray(normals, dtype=np.float32).reshape(-1, 3)
        if len(normals) != len(points):
            raise PointCloudError(f"{len(normals)} normals for {len(points)} points")
        if not np.all(np.isfinite(normals)):
            raise PointCloudError(f"refusing to write non-finite normals to {path}")
        fields += [("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4")]
    vertex = np.empty(len(points), dtype=fields)
    vertex["x"], vertex["y"], vertex["z"] = points.T
    if normals is not None:
        vertex["nx"], vertex["ny"], vertex["nz"] = normals.T
    header = ["ply", "format binary_little_endian 1.0", "comment written by actor-drake",
              f"element vertex {len(points)}"]
    header += [f"property {'double' if kind == '<f8' else 'float'} {name}" for name, kind in fields]
    face_block = b""
    if faces is not None:
        faces = np.asarray(faces, dtype=np.int32).reshape(-1, 3)
        header += [f"element face {len(faces)}", "property list uchar int vertex_indices"]
        face_rows = np.empty(len(faces), dtype=[("n", "u1"), ("v", "<i4", (3,))])
        face_rows["n"], face_rows["v"] = 3, faces
        face_block = face_rows.tobytes()
    header.append("end_header")
    write_bytes(path, ("\n".join(header) + "\n").encode("ascii") + vertex.tobytes() + face_block)


def _parse_header(path, header: list[str]):
    """``(format, [(element name, count, properties)])``; a line that lies is an error."""
    fmt, elements = None, []
    for number, line in enumerate(header, start=1):
        words = line.split()
        if not words or words[0] in ("ply", "comment", "obj_info", "end_header"):
            continue
        if words[0] == "format" and len(words) >= 2:
            fmt = words[1]
        elif words[0] == "element" and len(words) == 3:
            try:
                count = int(words[2])
            except ValueError:
                count = -1
            if count < 0:
                raise PointCloudError(f"{path}: header line {number} ({line.strip()!r}) needs a "
                                      "non-negative element count")
            elements.append((words[1], count, []))
        elif words[0] == "property" and elements and len(words) >= 3 and \
                (words[1] != "list" or len(words) == 5):
            elements[-1][2].append(words[1:])
        else:
            raise PointCloudError(f"{path}: malformed PLY header line {number}: {line.strip()!r}")
    return fmt, elements


def read_ply(path, with_normals: bool = False):
    """Read the vertices of a PLY file as an (N, 3) float64 array; with ``with_normals``
    also return the (N, 3) normals, or None if the file has none. A header that disagrees
    with the data (a bad count, more or fewer rows than it says) is a PointCloudError."""
    data = read_bytes(path)
    end = data.find(b"end_header")
    newline = data.find(b"\n", end) if end >= 0 else -1
    if not data.startswith(b"ply") or newline < 0:
        raise PointCloudError(f"{path} is not a PLY file")
    body_start = newline + 1
    try:
        header = data[:body_start].decode("ascii").splitlines()
    except UnicodeDecodeError:
        raise PointCloudError(f"{path} has a PLY header that is not ASCII text") from None
    fmt, elements = _parse_header(path, header)
    if not elements or elements[0][0] != "vertex":
        raise PointCloudError(f"{path} has no vertex element first")
    _, count, props = elements[0]
    if count == 0:
        raise PointCloudError(f"{path} holds an empty point cloud (0 vertices)")
    names = [p[-1] for p in props]
    if any(p[0] == "list" for p in props) or not {"x", "y", "z"} <= set(names):
        raise PointCloudError(f"{path} has no x, y, z vertex properties")
    if fmt == "ascii":
        try:
            text = data[body_start:].decode("ascii")
        except UnicodeDecodeError:
            raise PointCloudError(f"{path} is an ascii PLY with non-text data after its header") from None
        lines = [line for line in text.splitlines() if line.strip()]
        expected = sum(element[1] for element in elements)
        if len(lines) < count:
            raise PointCloudError(f"{path} is truncated: its header says {count} vertices, {len(lines)} rows follow")
        if len(lines) > expected:
            raise PointCloudError(f"{path}: its header says {expected} rows ({count} vertices), "
                                  f"but {len(lines)} follow")
        try:
            rows = np.array([line.split() for line in lines[:count]], dtype=np.float64)
        except ValueError:
            raise PointCloudError(f"{path} has malformed ascii vertex rows") from None
        if rows.shape != (count, len(names)):
            raise PointCloudError(f"{path} has malformed ascii vertex rows: expected {len(names)} values per row")
        columns = {name: rows[:, i] for i, name in enumerate(names)}
    elif fmt in ("binary_little_endian", "binary_big_endian"):
        order = "<" if fmt == "binary_little_endian" else ">"
        try:
            dtype = np.dtype([(p[1], order + _PLY_TYPES[p[0]]) for p in props])
        except KeyError as error:
            raise PointCloudError(f"{path} uses unknown PLY type {error}") from None
        size = len(data) - body_start
        if size < dtype.itemsize * count:
            raise PointCloudError(f"{path} is truncated: its header says {count} vertices, "
                                  f"the data holds {size // dtype.itemsize}")
        if len(elements) == 1 and size >= dtype.itemsize * (count + 1):
            raise PointCloudError(f"{path}: its header says {count} vertices, but the data holds "
                                  f"{size // dtype.itemsize}")
        columns = np.frombuffer(data, dtype=dtype, count=count, offset=body_start)
    else:
        raise PointCloudError(f"{path} has unsupported PLY format {fmt!r}")
    points = np.stack([np.asarray(columns[c], dtype=np.float64) for c in "xyz"], axis=1)
    if not with_normals:
        return points
    if {"nx", "ny", "nz"} <= set(names):
        normals = np.stack([np.asarray(columns[c], dtype=np.float64) for c in ("nx", "ny", "nz")], axis=1)
    else:
        normals = None
    return points, normals
