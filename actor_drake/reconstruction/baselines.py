"""The bars a learned reconstruction must clear besides GPIS: the convex hull of the input
points, sampled uniformly on its surface, and the raw input itself.

A category prior that does not beat the hull of its own input has learned little beyond
"the object is the region the touches enclose"; the raw input scores what measuring alone
gives (its Chamfer is dominated by the surface it never reached).
"""

from __future__ import annotations

import numpy as np

from actor_drake.errors import PointCloudError
from actor_drake.pointcloud import N_IN, as_points, sample_surface

#: Fewest points whose hull is a solid.
MIN_HULL_POINTS = 4


def convex_hull_mesh(points):
    """The convex hull of a cloud (metres) as a trimesh.Trimesh; raises PointCloudError for
    fewer than four points or a flat (coplanar) cloud."""
    import trimesh
    from scipy.spatial import ConvexHull, QhullError

    p = as_points(points, "input point cloud", min_points=MIN_HULL_POINTS)
    try:
        hull = ConvexHull(p)
    except QhullError as error:
        raise PointCloudError(f"input point cloud has no 3-D convex hull (flat or degenerate): "
                              f"{str(error).splitlines()[0]}") from error
    mesh = trimesh.Trimesh(p, hull.simplices, process=False)
    mesh.fix_normals()
    return mesh


def hull_reconstruct(points, n_out: int = N_IN, seed: int = 0) -> np.ndarray:
    """``n_out`` points sampled uniformly by area on the convex hull of ``points``."""
    return sample_surface(convex_hull_mesh(points), n_out, seed=seed)


def input_reconstruct(points) -> np.ndarray:
    """The input cloud itself, as a reconstruction (a copy)."""
    return as_points(points, "input point cloud").copy()


__all__ = ["MIN_HULL_POINTS", "convex_hull_mesh", "hull_reconstruct", "input_reconstruct"]
