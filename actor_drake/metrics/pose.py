"""Pose errors against the truth (pure NumPy): what the explore job's pose.json and metrics
and the evaluation's pose rows report, computed one way.

Frames: the object O at its true pose ``X_WO`` in the world W, given here by its rotation
``R_WO`` (3x3) and translation ``p_WO`` (3). An estimate (a
:class:`~actor_drake.estimation.PoseEstimate`) places model points in W as ``s = R (S * o) + t``.
"""

from __future__ import annotations

import numpy as np

from actor_drake.metrics.distances import add, adi, nearest_distances

#: The pose levels of the explore job: the known object (unit scale) and its category
#: (the reconstruction as the model, with scale).
POSE_LEVELS = ("instance", "category")


def rotation_angle_rad(rotation_a, rotation_b) -> float:
    """Angle of the relative rotation ``R_a^T R_b``, radians."""
    cos = (np.trace(np.asarray(rotation_a).T @ np.asarray(rotation_b)) - 1.0) / 2.0
    return float(np.arccos(np.clip(cos, -1.0, 1.0)))


def rotation_angle_deg(rotation_a, rotation_b) -> float:
    """:func:`rotation_angle_rad` in degrees."""
    return float(np.degrees(rotation_angle_rad(rotation_a, rotation_b)))


def pose_errors(R_WO, p_WO, estimate) -> dict[str, float]:
    """``rotation_error_deg`` and ``translation_error_m`` of an estimate against the truth."""
    return {"rotation_error_deg": rotation_angle_deg(R_WO, estimate.rotation),
            "translation_error_m": float(np.linalg.norm(np.asarray(estimate.translation) - np.asarray(p_WO)))}


def instance_pose_errors(model_points_O, R_WO, p_WO, estimate) -> dict[str, float]:
    """The errors of an instance-level estimate (the known model in O, unit scale): the
    paper's ``adi``, ``add`` (metres) and :func:`pose_errors`."""
    return {"adi": adi(model_points_O, R_WO, p_WO, estimate.rotation, estimate.translation),
            "add": add(model_points_O, R_WO, p_WO, estimate.rotation, estimate.translation),
            **pose_errors(R_WO, p_WO, estimate)}


def placement_error(truth_points_W, placed_model_W) -> float:
    """Mean distance from the true surface to the nearest point of the placed model: the
    category-level pose error (a reconstruction carries no pose of its own), equal to ADI
    when the model is the true surface."""
    return float(nearest_distances(truth_points_W, placed_model_W).mean())


def pose_metrics(pose: dict) -> dict[str, float]:
    """``adi_instance`` and ``adi_category`` of a pose document (levels that have an
    estimate), ``add_instance`` (the known model's points correspond, the reconstruction's
    do not), and ``adi``: the category level's when there is one, else the instance's."""
    metrics = {f"adi_{level}": pose[level]["adi"] for level in POSE_LEVELS if "adi" in pose.get(level, {})}
    if "add" in pose.get("instance", {}):
        metrics["add_instance"] = pose["instance"]["add"]
    for level in ("category", "instance"):
        if f"adi_{level}" in metrics:
            metrics["adi"] = metrics[f"adi_{level}"]
            break
    return metrics


__all__ = ["POSE_LEVELS", "instance_pose_errors", "placement_error", "pose_errors", "pose_metrics",
           "rotation_angle_deg", "rotation_angle_rad"]
