"""One entry point over the three estimators, as the system and the CLI choose them, with
the optional global initialisation (``initialization``) in front of any of them."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from actor_drake.errors import ConfigError, EstimationError
from actor_drake.estimation.common import (PoseEstimate, check_cloud, check_clouds, initial_pose,
                                           no_linear_algebra_errors)
from actor_drake.estimation.icp import IcpConfig, SparseIcpConfig, estimate_pose_icp, estimate_pose_sparse_icp
from actor_drake.estimation.initialization import FreeSpace, GlobalInitConfig, free_space_cost_m, global_starts
from actor_drake.estimation.tiqf import TiqfConfig, estimate_pose_tiqf

METHODS = {
    "tiqf": (TiqfConfig, estimate_pose_tiqf),
    "icp": (IcpConfig, estimate_pose_icp),
    "sparse-icp": (SparseIcpConfig, estimate_pose_sparse_icp),
}


@no_linear_algebra_errors
def estimate_pose(scene_points, model_points, method: str = "tiqf", estimate_scale: bool = False, config=None,
                  initial_rotation=None, initial_translation=None, initial_scale=None, *,
                  initialization: GlobalInitConfig | None = None,
                  free_space: FreeSpace | None = None, support_z_m: float | None = None) -> PoseEstimate:
    """Pose (and scale, with ``estimate_scale``) of the model in the scene by ``method``
    (``tiqf``, ``icp`` or ``sparse-icp``). ``config`` is that method's config dataclass
    (its defaults if None); ``estimate_scale`` overrides the config's own flag.

    ``initialization``: None runs the method once from the initial pose (a local
    refinement); a :class:`GlobalInitConfig` searches hypotheses around it first
    (``initialization`` module) and runs the method from the best few. ``free_space``
    (cells the gripper swept empty) scores every candidate pose; its share of placed
    model points is reported in the estimate's ``free_space_fraction``. ``support_z_m``
    (the table's height, world z up) lets the search rest its starts on the table and the
    scale step measure the touches down to it (``ScaledModelMatcher``)."""
    if method not in METHODS:
        raise ConfigError(f"unknown pose estimation method {method!r}; choose one of {sorted(METHODS)}")
    config_type, function = METHODS[method]
    if config is None:
        config = config_type()
    elif not isinstance(config, config_type):
        raise ConfigError(f"method {method!r} takes a {config_type.__name__}, got {type(config).__name__}")
    if initialization is not None and not isinstance(initialization, GlobalInitConfig):
        raise ConfigError(f"initialization must be a GlobalInitConfig or None, got {type(initialization).__name__}")
    if support_z_m is not None and not np.isfinite(support_z_m):
        raise ConfigError(f"support height must be a finite number of metres, got {support_z_m!r}")
    config = replace(config, estimate_scale=estimate_scale)
    model = check_cloud(model_points, "model point cloud")
    search = initialization or GlobalInitConfig()

    def scored(estimate: PoseEstimate) -> tuple[float, PoseEstimate]:
        if free_space is None:
            return estimate.residual_m, estimate
        fraction = float(free_space.fraction_free(estimate.transform(model)))
        cost = float(free_space_cost_m(fraction, search.free_space_penalty_m, search.free_space_tolerance))
        return estimate.residual_m + cost, replace(estimate, free_space_fraction=fraction)

    if initialization is None:
        return scored(function(scene_points, model, config, initial_rotation=initial_rotation,
                               initial_translation=initial_translation, initial_scale=initial_scale,
                               support_z_m=support_z_m))[1]
    scene, model = check_clouds(scene_points, model)
    rotation, translation, scale = initial_pose(scene, model, initial_rotation, initial_translation, initial_scale)
    starts, tried = global_starts(scene, model, rotation, translation, scale, initialization, free_space, support_z_m)
    candidates = [scored(function(scene, model, config, initial_rotation=r, initial_translation=t,
                                  initial_scale=initial_scale, support_z_m=support_z_m)) for r, t in starts]
    score, best = min(candidates, key=lambda c: c[0] if np.isfinite(c[0]) else np.inf)
    if not np.isfinite(score):
        raise EstimationError("pose estimation diverged from every hypothesis; check the clouds' units and overlap")
    return replace(best, hypotheses=tried)
