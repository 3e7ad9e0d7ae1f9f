"""The translation-invariant quaternion filter (TIQF) of ACTOR (Murali et al.), with the
category-level per-axis scale step: pose and scale of a dense model in a sparse tactile
scene, ``s = R (S * o) + t`` (see ``common`` for the convention).

One iteration, as the paper and ``shared/notes/tiqf.md`` describe it:

1. Correspondences: each scene point's nearest transformed model point (KD-tree), with
   the scale step in front at category level (``ScaledModelMatcher.correspond``: the
   paper's bounding-box ratio, along the model's axes with the scene rotated by the
   current estimate, then by default refined jointly with the translation by
   point-to-plane least squares on the correspondences, the ratio as a prior).
2. Rotation: relative vectors of point pairs, ``a = s_j - s_i`` and ``b = S (o_j - o_i)``,
   are translation free; each pair gives a 4x4 pseudo-measurement ``H x = 0`` of the
   quaternion ``x`` (``H = [[0, -d^T], [d, [m]_x]]``, ``d = a - b``, ``m = a + b``), fused
   by a linear Kalman filter with ``z = 0`` and then normalised with its covariance.
3. Translation from the centroids: ``t = mean(s) - R mean(S o)``.

Repeat until the pose changes by less than 0.1 mm and 0.1 degree, or the iteration cap.
Between iterations the static process step ``P <- P + q_k (I - x x^T)`` keeps the filter
responsive as correspondences improve.

Checked against the paper and the notes (issue 14):

- Measurement model: the paper prints the lower-right block of ``H_t`` as
  ``(s_j + s_i + o_j + o_i)^x``; for the relative vectors it derives from, the block
  is ``(s_ji + o_ji)^x`` (a sum of points would bring the translation back in, against
  the filter's name), which is what ``pseudo_measurements`` builds.
- Pairs: the paper forms relative vectors of correspondence pairs without saying how
  many or how they are drawn. Fusing *all* pairs in one update (exact, in O(N)) makes
  the filter's minimum that of Horn's closed-form quaternion fit, i.e. ICP's Kabsch
  step: all-pairs TIQF and ICP then converge to the same poses (measured: medians
  within 0.1 mm). ``pairs_per_update`` pairs drawn afresh each iteration make it a
  recursive filter over a stream of partial measurements, which is how the filter is
  described ("recursive Bayesian estimation"), and that is the default.
- Noise schedule: the source publishes none. A fresh draw each iteration jitters the
  estimate by about the square root of ``P``; the process noise ``q_k`` shrinks
  geometrically (``process_noise_decay``) so that ``P`` and the jitter decay and the
  paper's stopping rule can be met, after a start wide enough to leave shallow minima.
  Annealing the measurement noise ``r`` instead (large first, ``initial_measurement_
  noise_m2``) is available and measured in ``benchmarks/tune_tiqf.py``: no better.
- Stopping rule: the paper's 0.1 mm and 0.1 degree between iterations (scale changes
  count as the motion of the bounding-box corner), checked once ``r`` is annealed.

One choice of ours beyond the paper: after each update the covariance is projected onto
the tangent space of the unit quaternion sphere (``project_to_tangent``, which says why).
The filter runs in information form, ``P+^-1 = P^-1 + sum_k H_k^T R^-1 H_k`` and
``x+ = P+ P^-1 x``, which is the gain form ``K = P H^T (H P H^T + R)^-1``,
``x+ = x - K H x``, ``P+ = P - K H P`` for stacked pairs with block-diagonal noise (by the
matrix-inversion lemma) at a cost linear rather than cubic in the number of pairs.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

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
    matrix_to_quaternion,
    no_linear_algebra_errors,
    quaternion_to_matrix,
    skew,
)

PAIR_SAMPLINGS = ("all", "random")
# Variance left along the state quaternion, relative to the tangent-space trace.
_RADIAL_VARIANCE_RELATIVE = 1e-9


@dataclass(frozen=True)
class TiqfConfig:
    """Tunable parameters of the TIQF. The paper publishes none of the filter's values;
    the defaults come from ``benchmarks/tune_tiqf.py`` (nine test objects, instance level,
    20 and 50 points, 108 cases per regime; "local" starts up to 30 degrees and 2 cm off,
    "far" starts up to 90 degrees). Measured there (median ADI, 90th percentile, mm):

    - all pairs with a constant q = 0.1 (the former default) equals ICP: local 2.85
      (4.29) against ICP's 2.87 (4.29), far 3.76 (10.41) against 3.80 (11.58);
    - 50 random pairs per update, q from 1 shrinking by 0.85 per iteration (default):
      local 2.69 (3.82), far 3.34 (8.77), every case converged, about 55 iterations;
      20 to 200 pairs are within 0.1 mm of it;
    - a constant q (decay 1) is a little more accurate (far 3.14) but meets the stopping
      rule in 17 % of cases (100 iterations, twice the time); decay 0.7 is fast (30
      iterations) and loses the gain (far 3.57);
    - r in [1e-5, 1e-2], an annealed r (from 1e-2, 1e-1 or 1) and P0 in [1e-2, 1e2]
      change the medians by less than 0.15 mm.

    Category level re-estimates the scale in every iteration: the bounding-box ratio
    depends on the current rotation (``benchmarks/bench_estimation.py`` reports the
    scale error of both scale methods). Yaw multi-start (``yaw_starts``) picks the lowest residual only; the global
    initialisation (``initialization``) replaces it for starts that are far off.

    Attributes:
        measurement_noise_m2: ``r`` in the pseudo-measurement noise
            ``R = r (trace(M) I - M)``, ``M = x x^T + P`` (m^2, as ``H`` is in metres);
            the value it anneals to when ``initial_measurement_noise_m2`` is set.
        initial_measurement_noise_m2, measurement_noise_decay: ``r`` of the first
            iteration and its factor per iteration (None: constant ``r``).
        process_noise: ``q`` of the static process step ``P <- P + q (I - x x^T)`` before
            the second update; keeps the filter from freezing on early, wrong
            correspondences and, with random pairs, lets it leave shallow minima.
        process_noise_decay, min_process_noise: ``q`` shrinks by this factor per
            iteration, not below the minimum (decay 1: constant).
        initial_covariance: ``P0 = p0 I``, the isotropic prior on the quaternion.
        pairs_per_update: point pairs drawn for each update (``pair_sampling="random"``).
        pair_sampling: ``"random"`` (``pairs_per_update`` pairs drawn uniformly, i != j,
            afresh each iteration) or ``"all"`` (every pair, N (N - 1) / 2, fused exactly
            in O(N); equivalent to ICP's step, see the module docstring).
        max_iterations: cap on correspondence iterations per start.
        translation_tol_m, rotation_tol_rad: the paper's stopping thresholds.
        estimate_scale: category level (per-axis scale) or instance level (unit scale).
        scale_method: ``"joint"`` (bounding-box ratio refined with the translation by
            least squares, default) or ``"aabb"`` (the paper's ratio alone).
        rescale_each_iteration: re-estimate the scale in every iteration with the
            current rotation (default), or only once with the initial one.
        yaw_starts: number of starts, the initial rotation turned about the vertical
            (scene z) axis through the scene centroid in equal steps; the start with the
            lowest residual wins. 1 starts only from the given pose.
        seed: seed of the pair drawing (estimates are deterministic).
    """

    measurement_noise_m2: float = 1e-3
    initial_measurement_noise_m2: float | None = None
    measurement_noise_decay: float = 0.5
    process_noise: float = 1.0
    process_noise_decay: float = 0.85
    min_process_noise: float = 0.0
    initial_covariance: float = 1.0
    pairs_per_update: int = 50
    pair_sampling: str = "random"
    max_iterations: int = 100
    translation_tol_m: float = 1e-4
    rotation_tol_rad: float = float(np.deg2rad(0.1))
    estimate_scale: bool = False
    scale_method: str = "joint"
    rescale_each_iteration: bool = True
    yaw_starts: int = 1
    seed: int = 0

    def __post_init__(self):
        if self.pair_sampling not in PAIR_SAMPLINGS:
            raise ConfigError(f"pair_sampling must be one of {PAIR_SAMPLINGS}, got {self.pair_sampling!r}")
        positive = {"measurement_noise_m2": self.measurement_noise_m2, "initial_covariance": self.initial_covariance,
                    "pairs_per_update": self.pairs_per_update, "max_iterations": self.max_iterations,
                    "yaw_starts": self.yaw_starts}
        for name, value in positive.items():
            if not value > 0:
                raise ConfigError(f"TiqfConfig.{name} must be positive, got {value}")
        if self.process_noise < 0:
            raise ConfigError(f"TiqfConfig.process_noise must be non-negative, got {self.process_noise}")
        if self.initial_measurement_noise_m2 is not None and not self.initial_measurement_noise_m2 >= self.measurement_noise_m2:
            raise ConfigError("TiqfConfig.initial_measurement_noise_m2 must be at least measurement_noise_m2, got "
                              f"{self.initial_measurement_noise_m2}")
        if not 0.0 < self.measurement_noise_decay < 1.0:
            raise ConfigError(f"TiqfConfig.measurement_noise_decay must lie in (0, 1), got {self.measurement_noise_decay}")
        if not 0.0 < self.process_noise_decay <= 1.0:
            raise ConfigError(f"TiqfConfig.process_noise_decay must lie in (0, 1], got {self.process_noise_decay}")
        check_scale_method(self.scale_method)

    def process_noise_at(self, iteration: int) -> float:
        """``q`` of the process step before iteration 2, 3, ...: ``process_noise`` shrunk
        by ``process_noise_decay`` per iteration, not below ``min_process_noise``."""
        return max(self.min_process_noise, self.process_noise * self.process_noise_decay ** (iteration - 2))

    def measurement_noise_at(self, iteration: int) -> float:
        """``r`` of iteration 1, 2, ...: the annealing schedule, from
        ``initial_measurement_noise_m2`` down by ``measurement_noise_decay`` per iteration
        to ``measurement_noise_m2`` (constant when no initial value is given)."""
        if self.initial_measurement_noise_m2 is None:
            return self.measurement_noise_m2
        return max(self.measurement_noise_m2,
                   self.initial_measurement_noise_m2 * self.measurement_noise_decay ** (iteration - 1))


def pseudo_measurements(scene_vectors: np.ndarray, model_vectors: np.ndarray) -> np.ndarray:
    """The (K, 4, 4) pseudo-measurement matrices ``H`` of K relative-vector pairs, with
    ``H x = 0`` for the quaternion x of the rotation taking model vectors to scene ones."""
    d = scene_vectors - model_vectors
    h = np.zeros((len(d), 4, 4))
    h[:, 0, 1:] = -d
    h[:, 1:, 0] = d
    h[:, 1:, 1:] = skew(scene_vectors + model_vectors)
    return h


def kalman_update(x: np.ndarray, covariance: np.ndarray, h: np.ndarray, measurement_noise_m2: float):
    """One linear Kalman update of the quaternion with pseudo-measurements ``H x = 0``
    (information form), then the paper's normalisation of state and covariance.
    Returns (x, P) with ``|x| = 1`` and ``w >= 0``.

    A degenerate update (a covariance or information matrix that cannot be inverted, or a
    non-finite result: pairs far larger than the noise model's metres, a covariance whose
    radial variance has underflowed) is skipped: the prior ``(x, P)`` comes back as it was
    (the caller's tangent projection then restores P's radial variance)."""
    m = np.outer(x, x) + covariance
    noise = measurement_noise_m2 * (np.trace(m) * np.eye(4) - m)
    try:
        # sum_k H_k^T R^-1 H_k, vectorised over pairs (one BLAS contraction).
        information = np.tensordot(h, np.linalg.inv(noise) @ h, axes=([0, 1], [0, 1]))
        prior_information = np.linalg.inv(covariance)
        posterior = np.linalg.inv(prior_information + information)
    except np.linalg.LinAlgError:
        return x, covariance
    posterior = 0.5 * (posterior + posterior.T)
    x_new = posterior @ (prior_information @ x)
    norm = np.linalg.norm(x_new)
    if not (np.isfinite(norm) and norm > 0.0 and np.all(np.isfinite(posterior))):
        return x, covariance
    x_new, posterior = x_new / norm, posterior / norm**2
    return (x_new if x_new[0] >= 0 else -x_new), posterior


def project_to_tangent(x: np.ndarray, covariance: np.ndarray) -> np.ndarray:
    """The covariance restricted to the unit sphere's tangent space at ``x``, with a
    vanishing variance along ``x`` itself.

    The length of a quaternion carries no rotation. Variance left along ``x`` lets the
    ``z = 0`` pseudo-measurement shrink the state towards the origin, and the paper's
    normalisation ``P / |x|^2`` then inflates P geometrically (about 100 x per
    iteration with inconsistent early correspondences); that variance also enters
    ``trace(M)`` in the noise model and swamps the measurements, so the filter crawls.
    Pinning the radial direction keeps ``|x+| >= 1`` and P bounded."""
    tangent = np.eye(4) - np.outer(x, x)
    projected = tangent @ covariance @ tangent
    return projected + _RADIAL_VARIANCE_RELATIVE * np.trace(projected) * np.outer(x, x)


def _relative_vectors(scene, matched, config: TiqfConfig, rng) -> tuple[np.ndarray, np.ndarray]:
    """Relative-vector pairs for one update. ``"all"`` uses the identity
    ``sum_{i<j} f(u_j - u_i) = N sum_i f(u_i - mean u)`` for any quadratic form f: the
    information ``sum H^T R^-1 H`` of all N (N - 1) / 2 pairs equals that of the N
    deviations from the centroids scaled by sqrt(N), exactly and in O(N)."""
    n = len(scene)
    if config.pair_sampling == "all":
        weight = np.sqrt(n)
        return weight * (scene - scene.mean(axis=0)), weight * (matched - matched.mean(axis=0))
    i = rng.integers(n, size=config.pairs_per_update)
    j = (i + rng.integers(1, n, size=config.pairs_per_update)) % n  # never i itself
    return scene[j] - scene[i], matched[j] - matched[i]


def _tiqf_from(scene, matcher: ScaledModelMatcher, rotation, translation, scale, config: TiqfConfig) -> PoseEstimate:
    """One TIQF run from one starting pose."""
    rng = np.random.default_rng(config.seed)
    rule = ConvergenceRule(config.translation_tol_m, config.rotation_tol_rad)
    x = matrix_to_quaternion(rotation)
    covariance = project_to_tangent(x, config.initial_covariance * np.eye(4))
    scene_centroid = scene.mean(axis=0)
    scale_method = config.scale_method if config.estimate_scale else None
    converged, iteration = False, 0
    for iteration in range(1, config.max_iterations + 1):
        previous = (rotation, translation, scale)
        rescale = scale_method if (iteration == 1 or config.rescale_each_iteration) else None
        matched, scale = matcher.correspond(scene, rotation, translation, scale, rescale, iteration == 1)
        if iteration > 1:
            covariance = covariance + config.process_noise_at(iteration) * (np.eye(4) - np.outer(x, x))
        a, b = _relative_vectors(scene, matched, config, rng)
        noise = config.measurement_noise_at(iteration)
        x, covariance = kalman_update(x, covariance, pseudo_measurements(a, b), noise)
        covariance = project_to_tangent(x, covariance)
        rotation = quaternion_to_matrix(x)
        translation = scene_centroid - rotation @ matched.mean(axis=0)
        # Stop only once the noise is annealed: large early noise makes small steps by design.
        if noise <= config.measurement_noise_m2 and rule.met(previous, (rotation, translation, scale), matcher.extent):
            converged = True
            break
    return matcher.finish(scene, rotation, translation, scale, iteration, converged)


@no_linear_algebra_errors
def estimate_pose_tiqf(scene_points, model_points, config: TiqfConfig = TiqfConfig(),
                       initial_rotation=None, initial_translation=None, initial_scale=None, *,
                       support_z_m: float | None = None) -> PoseEstimate:
    """Pose (and, with ``config.estimate_scale``, per-axis scale) of the model in the
    scene by the TIQF. ``scene_points``: the sparse tactile cloud (N, 3);
    ``model_points``: the dense object cloud (M, 3) in its own frame (a known model at
    instance level, the reconstruction at category level). The optional initial pose
    defaults to identity rotation with the centroids aligned; the initial scale to unit
    (the scale step replaces it from the first iteration when estimating scale).
    ``support_z_m``: the height of the table the object rests on, if known (the scale step
    measures the touches down to it; ``ScaledModelMatcher``). Raises EstimationError for
    degenerate input or clouds in different units, ConfigError for a support height that is
    not finite."""
    scene, model = check_clouds(scene_points, model_points)
    if config.estimate_scale:
        check_model_extent(model)
    rotation, translation, scale = initial_pose(scene, model, initial_rotation, initial_translation, initial_scale)
    matcher = ScaledModelMatcher(model, support_z_m)
    return best_of_starts(scene, lambda r, t: _tiqf_from(scene, matcher, r, t, scale, config),
                          rotation, translation, config.yaw_starts)


def estimate_pose_tiqf_instance(scene_points, model_points, config: TiqfConfig = TiqfConfig(), **initial) -> PoseEstimate:
    """Instance level: a known model, unit scale."""
    return estimate_pose_tiqf(scene_points, model_points, replace(config, estimate_scale=False), **initial)
