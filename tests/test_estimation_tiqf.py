"""TIQF: the filter's pieces, recovery (exact, from large initial errors, with scale),
the convergence rule, multi-start and degenerate input."""

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from actor_drake.errors import ConfigError, EstimationError, PointCloudError
from actor_drake.estimation import TiqfConfig, estimate_pose_tiqf
from actor_drake.estimation.common import (
    ConvergenceRule,
    aabb_scale,
    matrix_to_quaternion,
    quaternion_to_matrix,
)
from actor_drake.estimation.tiqf import _relative_vectors, kalman_update, pseudo_measurements
from actor_drake.metrics import adi
from estimation_fixtures import box_mesh, model_cloud, perturbed, rotation_error_deg, tactile_cloud, true_pose

EXACT = dict(translation_tol_m=1e-9, rotation_tol_rad=1e-9, max_iterations=300)


@pytest.fixture(scope="module")
def box():
    mesh = box_mesh()
    return mesh, model_cloud(mesh)


def test_quaternion_round_trip_covers_half_turns():
    rotations = Rotation.random(50, random_state=1).as_matrix()
    half_turn = Rotation.from_rotvec([0.0, np.pi, 0.0]).as_matrix()
    for rotation in [*rotations, half_turn, np.eye(3)]:
        q = matrix_to_quaternion(rotation)
        assert q[0] >= 0 and np.isclose(np.linalg.norm(q), 1.0)
        np.testing.assert_allclose(quaternion_to_matrix(q), rotation, atol=1e-12)


def test_pseudo_measurement_vanishes_at_the_true_quaternion(rng):
    rotation = Rotation.random(random_state=2).as_matrix()
    model_vectors = rng.normal(size=(10, 3))
    h = pseudo_measurements(model_vectors @ rotation.T, model_vectors)
    np.testing.assert_allclose(h @ matrix_to_quaternion(rotation), 0.0, atol=1e-12)
    assert np.linalg.norm(h @ matrix_to_quaternion(np.eye(3))) > 1.0


def test_information_form_equals_the_textbook_gain_form(rng):
    x = matrix_to_quaternion(Rotation.random(random_state=3).as_matrix())
    covariance = 0.3 * np.eye(4) + 0.05 * np.outer(*rng.normal(size=(2, 4))).T @ np.outer(*rng.normal(size=(2, 4)))
    covariance = covariance @ covariance.T
    h = pseudo_measurements(rng.normal(size=(5, 3)), rng.normal(size=(5, 3)))
    r = 0.01
    x_new, p_new = kalman_update(x, covariance, h, r)
    # Gain form with the five 4x4 blocks stacked and a block-diagonal noise.
    stacked = h.reshape(-1, 4)
    m = np.outer(x, x) + covariance
    noise = np.kron(np.eye(5), r * (np.trace(m) * np.eye(4) - m))
    gain = covariance @ stacked.T @ np.linalg.inv(stacked @ covariance @ stacked.T + noise)
    x_gain = x - gain @ stacked @ x
    p_gain = covariance - gain @ stacked @ covariance
    norm = np.linalg.norm(x_gain)
    sign = np.sign(x_gain[0])
    np.testing.assert_allclose(x_new, sign * x_gain / norm, atol=1e-10)
    np.testing.assert_allclose(p_new, p_gain / norm**2, atol=1e-10)


def test_all_pairs_information_is_fused_exactly_in_linear_time(rng):
    scene, matched = rng.normal(size=(2, 12, 3))
    i, j = np.triu_indices(12, k=1)
    explicit = pseudo_measurements(scene[j] - scene[i], matched[j] - matched[i])
    a, b = _relative_vectors(scene, matched, TiqfConfig(pair_sampling="all"), rng)
    fused = pseudo_measurements(a, b)
    weight = rng.normal(size=(4, 4))
    weight = weight @ weight.T
    np.testing.assert_allclose(np.einsum("kji,jl,klm->im", fused, weight, fused),
                               np.einsum("kji,jl,klm->im", explicit, weight, explicit), rtol=1e-12)


@pytest.mark.parametrize("sampling", ["random", "all"])
def test_exact_recovery_on_noise_free_points(box, sampling):
    _, model = box
    rotation, translation = true_pose()
    scene = model[::10] @ rotation.T + translation
    start = perturbed(rotation, translation, 20.0, 0.02)
    estimate = estimate_pose_tiqf(scene, model, TiqfConfig(pair_sampling=sampling, **EXACT), *start)
    assert rotation_error_deg(estimate.rotation, rotation) < 1e-5
    np.testing.assert_allclose(estimate.translation, translation, atol=1e-7)
    assert estimate.residual_m < 1e-7 and estimate.converged


@pytest.mark.parametrize("angle_deg, shift_m", [(30.0, 0.03), (40.0, 0.02)])
def test_recovery_from_tens_of_degrees_and_centimetres(box, angle_deg, shift_m):
    mesh, model = box
    rotation, translation = true_pose()
    scene = tactile_cloud(mesh, 100, seed=4) @ rotation.T + translation
    scene += np.random.default_rng(5).normal(0.0, 1e-3, scene.shape)
    errors = []
    for seed in range(6):
        start = perturbed(rotation, translation, angle_deg, shift_m, seed=seed)
        estimate = estimate_pose_tiqf(scene, model, TiqfConfig(), *start)
        assert estimate.converged
        errors.append(adi(model, rotation, translation, estimate.rotation, estimate.translation))
    # 1 mm noise on 100 points of a flat-sided box leaves a few shallow local minima
    # (about 5 mm ADI) within 40 degrees; at least half the starts reach the best one.
    errors = np.array(errors)
    assert np.mean(errors < 2.5e-3) >= 0.5 and errors.max() < 6e-3


def cylinder_mesh():
    mesh = trimesh.creation.cylinder(radius=0.035, height=0.18, sections=64)
    mesh.apply_translation([0.0, 0.0, 0.09])
    return mesh


def test_scale_recovery_from_a_tilted_start():
    mesh = cylinder_mesh()
    model = model_cloud(mesh)
    rotation, translation = true_pose(yaw_deg=60.0)
    scale = np.array([1.2, 1.2, 0.85])
    scene = (tactile_cloud(mesh, 120, seed=8) * scale) @ rotation.T + translation
    start = perturbed(rotation, translation, 20.0, 0.01, seed=9)
    estimate = estimate_pose_tiqf(scene, model, TiqfConfig(estimate_scale=True), *start)
    np.testing.assert_allclose(estimate.scale, scale, rtol=0.03)
    np.testing.assert_allclose(estimate.translation, translation, atol=3e-3)
    assert estimate.converged
    # Instance level leaves the scale at one.
    assert np.all(estimate_pose_tiqf(scene, model, TiqfConfig(), *start).scale == 1.0)


def test_anisotropic_scale_is_read_along_the_model_axes(box):
    mesh, model = box
    rotation, translation = true_pose(yaw_deg=60.0)
    scale = np.array([0.8, 1.2, 1.1])
    scene = (tactile_cloud(mesh, 120, seed=8) * scale) @ rotation.T + translation
    estimate = estimate_pose_tiqf(scene, model, TiqfConfig(estimate_scale=True),
                                  *perturbed(rotation, translation, 15.0, 0.01, seed=9))
    # The bounding-box ratio and the rotation hold each other at a small yaw error
    # (3 degrees here widen the narrow side's box by 14 %): a limit of ACTOR's scale step.
    np.testing.assert_allclose(estimate.scale, scale, rtol=0.15)
    assert rotation_error_deg(estimate.rotation, rotation) < 5.0


def test_aabb_scale_is_scene_over_model():
    model = np.array([[0, 0, 0], [2, 0, 0], [0, 4, 0], [0, 0, 1.0]])
    np.testing.assert_allclose(aabb_scale(model * [1.5, 0.5, 2.0], np.ptp(model, axis=0)), [1.5, 0.5, 2.0])


def test_convergence_rule_uses_both_thresholds():
    rule = ConvergenceRule()
    still = (np.eye(3), np.zeros(3), np.ones(3))
    turn = lambda deg: Rotation.from_euler("z", deg, degrees=True).as_matrix()
    extent = np.ones(3) * 0.1
    assert rule.met(still, (turn(0.05), np.array([5e-5, 0, 0]), np.ones(3)), extent)
    assert not rule.met(still, (turn(0.2), np.zeros(3), np.ones(3)), extent)
    assert not rule.met(still, (np.eye(3), np.array([2e-4, 0, 0]), np.ones(3)), extent)
    assert not rule.met(still, (np.eye(3), np.zeros(3), np.array([1.01, 1, 1])), extent)  # 1 mm of box growth


def test_iteration_cap_and_convergence_flag(box):
    _, model = box
    rotation, translation = true_pose()
    scene = model[::10] @ rotation.T + translation
    start = perturbed(rotation, translation, 20.0, 0.02)
    capped = estimate_pose_tiqf(scene, model, TiqfConfig(max_iterations=2), *start)
    assert capped.iterations == 2 and not capped.converged
    free = estimate_pose_tiqf(scene, model, TiqfConfig(), *start)
    assert free.converged and 2 < free.iterations < TiqfConfig().max_iterations
    assert free.residual_m < capped.residual_m


def test_yaw_multi_start_escapes_a_quarter_turn_local_minimum(box):
    mesh, model = box
    rotation, translation = true_pose()
    scene = tactile_cloud(mesh, 80, seed=10) @ rotation.T + translation
    start = (Rotation.from_euler("z", 85.0, degrees=True).as_matrix() @ rotation, translation)
    single = estimate_pose_tiqf(scene, model, TiqfConfig(), *start)
    multi = estimate_pose_tiqf(scene, model, TiqfConfig(yaw_starts=4), *start)
    assert multi.residual_m <= single.residual_m
    assert adi(model, rotation, translation, multi.rotation, multi.translation) < 5e-3
    assert adi(model, rotation, translation, single.rotation, single.translation) > 1e-2


def test_default_start_aligns_centroids(box):
    _, model = box
    rotation, translation = true_pose(yaw_deg=10.0)
    scene = model[::7] @ rotation.T + translation
    estimate = estimate_pose_tiqf(scene, model, TiqfConfig(**EXACT))
    assert rotation_error_deg(estimate.rotation, rotation) < 1e-4


@pytest.mark.parametrize("scene, message", [
    (np.zeros((2, 3)) + [[0, 0, 0], [1, 0, 0]], "at least 3"),
    (np.outer(np.linspace(0, 1, 10), [1.0, 2.0, 3.0]), "collinear"),
    (np.zeros((5, 3)), "collinear"),
])
def test_degenerate_scene_is_a_clear_error(box, scene, message):
    with pytest.raises(EstimationError, match=message):
        estimate_pose_tiqf(scene, box[1])


def test_flat_input_with_scale_is_a_clear_error(box):
    _, model = box
    flat_scene = np.column_stack([np.random.default_rng(0).random((30, 2)), np.full(30, 0.2)])
    with pytest.raises(EstimationError, match="zero extent along the model's z"):
        estimate_pose_tiqf(flat_scene, model, TiqfConfig(estimate_scale=True))
    flat_model = model * [1.0, 1.0, 0.0]
    with pytest.raises(EstimationError, match="model point cloud has zero extent"):
        estimate_pose_tiqf(model[::10], flat_model, TiqfConfig(estimate_scale=True))
    # Without scale a flat scene is a valid (if weak) registration problem, never NaN.
    estimate = estimate_pose_tiqf(flat_scene * 0.05, model)
    assert np.all(np.isfinite(estimate.rotation)) and np.all(np.isfinite(estimate.translation))


def test_bad_values_are_clear_errors(box):
    _, model = box
    with pytest.raises(PointCloudError, match="NaN"):
        estimate_pose_tiqf(np.full((5, 3), np.nan), model)
    with pytest.raises(EstimationError, match="not a rotation"):
        estimate_pose_tiqf(model[::10], model, initial_rotation=2 * np.eye(3))
    with pytest.raises(ConfigError, match="pair_sampling"):
        TiqfConfig(pair_sampling="nearest")


# --- odd input never ends in a linear-algebra error (issue 47) -----------------------------------------

def test_a_degenerate_kalman_update_is_skipped(rng):
    """A covariance whose radial variance has underflowed to zero (as pairs in millimetres
    made it) cannot be inverted: the update keeps the prior instead of raising."""
    x = np.array([1.0, 0.0, 0.0, 0.0])
    singular = np.diag([0.0, 0.4, 0.4, 0.4])  # no variance along x at all
    h = pseudo_measurements(rng.normal(size=(20, 3)), rng.normal(size=(20, 3)))
    x_new, covariance = kalman_update(x, singular, h, 1e-3)
    np.testing.assert_array_equal(x_new, x)
    np.testing.assert_array_equal(covariance, singular)
    regular = singular + 1e-6 * np.outer(x, x)  # the same update with a regular prior moves the state
    assert not np.allclose(kalman_update(x, regular, h, 1e-3)[0], x)


@pytest.mark.parametrize("method", ["tiqf", "icp", "sparse-icp"])
@pytest.mark.parametrize("factor", [1000.0, 1e-3, 100.0], ids=["scene in mm", "model in mm", "scene in cm"])
def test_clouds_in_different_units_are_named_by_every_method(box, method, factor):
    from actor_drake.estimation import GlobalInitConfig, estimate_pose

    mesh, model = box
    scene = tactile_cloud(mesh, 40, seed=3) * factor
    for scale in (True, False):
        for search in (GlobalInitConfig(), None):
            with pytest.raises(EstimationError, match="the clouds are in different units") as caught:
                estimate_pose(scene, model, method, scale, initialization=search)
    if factor == 1000.0:
        assert "988 times the model's" in str(caught.value) and "is the scene in millimetres?" in str(caught.value)
    if factor == 1e-3:
        assert "1/1012 of the model's" in str(caught.value) and "is the model in millimetres?" in str(caught.value)


@pytest.mark.parametrize("method", ["tiqf", "icp", "sparse-icp"])
def test_odd_but_consistent_clouds_give_a_pose_or_a_named_error(box, method):
    """Both clouds in millimetres, in micrometres, a million metres out, duplicated points:
    each gives a finite pose or an EstimationError, never numpy's LinAlgError (the mm/mm
    case made the TIQF's covariance singular before its updates were guarded)."""
    from actor_drake.estimation import GlobalInitConfig, estimate_pose

    mesh, model = box
    scene = tactile_cloud(mesh, 40, seed=3)
    cases = [(scene * 1000.0, model * 1000.0), (scene * 1e-6, model * 1e-6), (scene + 1e6, model),
             (np.repeat(scene[:4], 10, axis=0), model)]
    for scene_points, model_points in cases:
        for scale in (True, False):
            try:
                estimate = estimate_pose(scene_points, model_points, method, scale, initialization=GlobalInitConfig())
            except EstimationError:
                continue
            assert np.all(np.isfinite(estimate.transform(model_points[:5])))


def test_a_linear_algebra_error_inside_an_estimator_is_an_estimation_error(box, monkeypatch):
    import actor_drake.estimation.common as common
    from actor_drake.estimation import estimate_pose

    def singular(*args, **kwargs):
        raise np.linalg.LinAlgError("SVD did not converge")

    monkeypatch.setattr(common.np.linalg, "svd", singular)
    mesh, model = box
    with pytest.raises(EstimationError, match=r"degenerate linear system \(SVD did not converge\)"):
        estimate_pose(tactile_cloud(mesh, 40, seed=3), model, "icp", initialization=None)
