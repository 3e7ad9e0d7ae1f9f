"""Baselines of the paper: point-to-point ICP (Besl & McKay 1992) and Sparse ICP
(Bouaziz, Tagliasacchi & Pauly 2013), in the same convention and correspondence
direction as the TIQF: each scene point is matched to its nearest transformed model
point, and the transform ``s = R (S * o) + t`` is solved for.

With ``estimate_scale`` both baselines take the same per-axis scale step as the TIQF in
each correspondence iteration (``ScaledModelMatcher.correspond``: the bounding-box ratio,
refined jointly with the translation by default), so that category-level comparisons
differ only in the rotation/translation solver.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from actor_drake.errors import ConfigError
from actor_drake.estimation.common import (
    ConvergenceRule,
    PoseEstimate,
    ScaledModelMatcher,
    best_of_starts,
    check_clouds,
    check_model_extent,
    check_scale_method,
    initial_pose,
    kabsch,
    no_linear_algebra_errors,
)


@dataclass(frozen=True)
class IcpConfig:
    """Point-to-point ICP. Stops on the same rule as the TIQF (pose change under
    ``translation_tol_m`` and ``rotation_tol_rad``) or after ``max_iterations``."""

    max_iterations: int = 100
    translation_tol_m: float = 1e-4
    rotation_tol_rad: float = float(np.deg2rad(0.1))
    estimate_scale: bool = False
    scale_method: str = "joint"
    yaw_starts: int = 1

    def __post_init__(self):
        if self.max_iterations < 1 or self.yaw_starts < 1:
            raise ConfigError("IcpConfig.max_iterations and yaw_starts must be at least 1")
        check_scale_method(self.scale_method)


@dataclass(frozen=True)
class SparseIcpConfig:
    """Sparse ICP, point-to-point, ``min sum_i |R o_i + t - s_i|_2^p`` by ADMM with
    lp shrinkage. Defaults are the published ones (Bouaziz et al. 2013): penalty
    ``mu = 10`` grown by ``alpha = 1.2`` up to ``max_mu = 1e5``, 100 ICP and 100 ADMM
    iterations, one rigid step per ADMM iteration, stop at a largest point motion of
    1e-5 m. The exponent is ours to pick (p <= 1): on tactile-like cases (four test
    objects, 20 and 120 points, 12 cases per level) p = 1 gave median ADI 2.8 mm
    instance / 5.2 mm category against 3.7 / 5.5 mm for p = 0.4 and 4.2 / 6.9 mm for
    p = 0.2, at a third of the time; sparse tactile clouds have few outliers to reject,
    and lower p discards true contacts with them. p = 1 keeps the baseline strongest.

    Attributes:
        p: the norm's exponent, 0 < p <= 1.
        mu, alpha, max_mu: ADMM penalty, its growth factor and cap (1 / m^(2-p)).
        max_icp_iterations: correspondence iterations.
        max_admm_iterations: ADMM (dual) iterations per correspondence iteration.
        max_inner_iterations: shrink/rigid-fit steps per ADMM iteration.
        stop_m: stop when no point moved further than this in an iteration.
    """

    p: float = 1.0
    mu: float = 10.0
    alpha: float = 1.2
    max_mu: float = 1e5
    max_icp_iterations: int = 100
    max_admm_iterations: int = 100
    max_inner_iterations: int = 1
    stop_m: float = 1e-5
    estimate_scale: bool = False
    scale_method: str = "joint"
    yaw_starts: int = 1

    def __post_init__(self):
        if not 0.0 < self.p <= 1.0:
            raise ConfigError(f"SparseIcpConfig.p must be in (0, 1], got {self.p}")
        if self.mu <= 0 or self.alpha < 1.0 or self.max_mu < self.mu:
            raise ConfigError("SparseIcpConfig needs mu > 0, alpha >= 1 and max_mu >= mu")
        if min(self.max_icp_iterations, self.max_admm_iterations, self.max_inner_iterations, self.yaw_starts) < 1:
            raise ConfigError("SparseIcpConfig iteration counts and yaw_starts must be at least 1")
        check_scale_method(self.scale_method)


def _prepare(scene_points, model_points, estimate_scale, initial_rotation, initial_translation, initial_scale):
    scene, model = check_clouds(scene_points, model_points)
    if estimate_scale:
        check_model_extent(model)
    rotation, translation, scale = initial_pose(scene, model, initial_rotation, initial_translation, initial_scale)
    return scene, model, rotation, translation, scale


def _icp_from(scene, matcher, rotation, translation, scale, config: IcpConfig) -> PoseEstimate:
    rule = ConvergenceRule(config.translation_tol_m, config.rotation_tol_rad)
    converged, iteration = False, 0
    scale_method = config.scale_method if config.estimate_scale else None
    for iteration in range(1, config.max_iterations + 1):
        previous = (rotation, translation, scale)
        matched, scale = matcher.correspond(scene, rotation, translation, scale, scale_method, iteration == 1)
        rotation, translation = kabsch(matched, scene)
        if rule.met(previous, (rotation, translation, scale), matcher.extent):
            converged = True
            break
    return matcher.finish(scene, rotation, translation, scale, iteration, converged)


@no_linear_algebra_errors
def estimate_pose_icp(scene_points, model_points, config: IcpConfig = IcpConfig(),
                      initial_rotation=None, initial_translation=None, initial_scale=None, *,
                      support_z_m: float | None = None) -> PoseEstimate:
    """Point-to-point ICP of the model onto the scene; arguments as ``estimate_pose_tiqf``."""
    scene, model, rotation, translation, scale = _prepare(
        scene_points, model_points, config.estimate_scale, initial_rotation, initial_translation, initial_scale)
    matcher = ScaledModelMatcher(model, support_z_m)
    return best_of_starts(scene, lambda r, t: _icp_from(scene, matcher, r, t, scale, config),
                          rotation, translation, config.yaw_starts)


def shrink_lp(norms: np.ndarray, mu: float, p: float) -> np.ndarray:
    """Minimiser ``beta >= 0`` of ``beta^p + mu / 2 (beta - g)^2`` for each g in
    ``norms`` (the lp proximal step on the residual's length, Bouaziz et al. 2013)."""
    if p == 1.0:
        return np.maximum(norms - 1.0 / mu, 0.0)
    # Below the threshold g_a the minimiser is 0; above it, the stationary point found
    # by fixed-point iteration of beta = g - (p / mu) beta^(p - 1) from beta = g.
    beta_a = (2.0 / mu * (1.0 - p)) ** (1.0 / (2.0 - p))
    g_a = beta_a + p / mu * beta_a ** (p - 1.0)
    beta = norms.copy()
    active = norms > g_a
    for _ in range(3):
        beta[active] = norms[active] - p / mu * beta[active] ** (p - 1.0)
    beta[~active] = 0.0
    return beta


def _shrink_vectors(h: np.ndarray, mu: float, p: float) -> np.ndarray:
    norms = np.sqrt(np.einsum("ij,ij->i", h, h))
    shrunk = shrink_lp(norms, mu, p)
    factor = np.divide(shrunk, norms, out=np.zeros_like(norms), where=norms > 0)
    return h * factor[:, None]


def _largest_norm(vectors: np.ndarray) -> float:
    return float(np.sqrt(np.einsum("ij,ij->i", vectors, vectors).max()))


def _rigid_fit_to(centred_source: np.ndarray, source_mean: np.ndarray, target: np.ndarray):
    """Kabsch for a fixed source given centred (the ADMM's inner step refits the same
    matched points many times). Returns (R, t, R source + t)."""
    target_mean = target.mean(axis=0)
    u, _, vt = np.linalg.svd(centred_source.T @ target)  # centred source: target needs no centring
    if np.linalg.det(vt.T @ u.T) < 0:
        vt[2] = -vt[2]
    rotation = vt.T @ u.T
    return rotation, target_mean - rotation @ source_mean, centred_source @ rotation.T + target_mean


def _sparse_icp_from(scene, matcher, rotation, translation, scale, config: SparseIcpConfig) -> PoseEstimate:
    n = len(scene)
    z, multipliers = np.zeros((n, 3)), np.zeros((n, 3))
    converged, iteration = False, 0
    scale_method = config.scale_method if config.estimate_scale else None
    for iteration in range(1, config.max_icp_iterations + 1):
        matched, scale = matcher.correspond(scene, rotation, translation, scale, scale_method, iteration == 1)
        matched_mean = matched.mean(axis=0)
        centred = matched - matched_mean
        mu = config.mu
        moved = start = matched @ rotation.T + translation
        for _ in range(config.max_admm_iterations):
            dual = np.inf
            for _ in range(config.max_inner_iterations):
                z = _shrink_vectors(moved - scene + multipliers / mu, mu, config.p)
                rotation, translation, moved_new = _rigid_fit_to(centred, matched_mean, scene + z - multipliers / mu)
                dual = _largest_norm(moved_new - moved)
                moved = moved_new
                if dual < config.stop_m:
                    break
            primal_residual = moved - scene - z
            multipliers = multipliers + mu * primal_residual
            mu = min(mu * config.alpha, config.max_mu)
            if dual < config.stop_m and _largest_norm(primal_residual) < config.stop_m:
                break
        # Published stop: no matched point moved further than stop_m in this iteration.
        if _largest_norm(moved - start) < config.stop_m:
            converged = True
            break
    return matcher.finish(scene, rotation, translation, scale, iteration, converged)


@no_linear_algebra_errors
def estimate_pose_sparse_icp(scene_points, model_points, config: SparseIcpConfig = SparseIcpConfig(),
                             initial_rotation=None, initial_translation=None, initial_scale=None, *,
                             support_z_m: float | None = None) -> PoseEstimate:
    """Sparse ICP (point-to-point, lp with p <= 1) of the model onto the scene; arguments
    as ``estimate_pose_tiqf``."""
    scene, model, rotation, translation, scale = _prepare(
        scene_points, model_points, config.estimate_scale, initial_rotation, initial_translation, initial_scale)
    matcher = ScaledModelMatcher(model, support_z_m)
    return best_of_starts(scene, lambda r, t: _sparse_icp_from(scene, matcher, r, t, scale, config),
                          rotation, translation, config.yaw_starts)
