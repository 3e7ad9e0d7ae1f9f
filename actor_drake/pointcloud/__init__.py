"""Point clouds as ``(N, 3)`` float arrays: validation, surface sampling, unit-cube
normalisation, voxel-grid subsampling, nearest-neighbour queries and PLY files."""

from actor_drake.pointcloud.core import (
    N_IN,
    UnitCubeNormalization,
    as_points,
    check_spread,
    limit_point_count,
    sample_surface,
    voxel_subsample,
    voxel_subsample_by_factor,
    voxel_subsample_indices,
    farthest_point_indices,
    voxel_subsample_to_count,
)
from actor_drake.pointcloud.neighbours import NeighbourIndex, nearest_neighbours
from actor_drake.pointcloud.ply import read_ply, write_ply

__all__ = [
    "N_IN",
    "NeighbourIndex",
    "UnitCubeNormalization",
    "as_points",
    "check_spread",
    "limit_point_count",
    "nearest_neighbours",
    "read_ply",
    "sample_surface",
    "voxel_subsample",
    "voxel_subsample_by_factor",
    "voxel_subsample_indices",
    "farthest_point_indices",
    "voxel_subsample_to_count",
    "write_ply",
]
