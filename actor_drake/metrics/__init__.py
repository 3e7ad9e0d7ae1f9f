"""Reconstruction and pose metrics (metres): Chamfer, Hausdorff, EMD, F-score (a fraction), ADI, pose errors."""

from actor_drake.metrics.distances import (
    EMD_EXACT_MAX_POINTS,
    FSCORE_THRESHOLDS_M,
    adi,
    chamfer,
    emd,
    emd_approx,
    fscore,
    fscore_from_distances,
    fscore_key,
    hausdorff,
    nearest_distances,
    reconstruction_metrics,
    surface_metrics,
)
from actor_drake.metrics.pose import (
    POSE_LEVELS,
    instance_pose_errors,
    placement_error,
    pose_errors,
    pose_metrics,
    rotation_angle_deg,
    rotation_angle_rad,
)

__all__ = [
    "EMD_EXACT_MAX_POINTS",
    "FSCORE_THRESHOLDS_M",
    "POSE_LEVELS",
    "adi",
    "chamfer",
    "emd",
    "emd_approx",
    "fscore",
    "fscore_from_distances",
    "fscore_key",
    "hausdorff",
    "instance_pose_errors",
    "nearest_distances",
    "placement_error",
    "pose_errors",
    "pose_metrics",
    "reconstruction_metrics",
    "rotation_angle_deg",
    "rotation_angle_rad",
    "surface_metrics",
]
