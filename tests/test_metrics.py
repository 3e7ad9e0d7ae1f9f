import itertools
import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from actor_drake.cli import main
from actor_drake.errors import PointCloudError
from actor_drake.metrics import (FSCORE_THRESHOLDS_M, adi, chamfer, emd, emd_approx, fscore, fscore_from_distances,
                                 hausdorff, reconstruction_metrics, surface_metrics)
from actor_drake.pointcloud import write_ply


def brute_nearest(a, b):
    return np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)).min(axis=1)


def test_chamfer_and_hausdorff_match_brute_force(rng):
    a, b = rng.random((200, 3)), rng.random((150, 3)) + 0.1
    assert chamfer(a, b) == pytest.approx(brute_nearest(a, b).mean() + brute_nearest(b, a).mean())
    assert hausdorff(a, b) == pytest.approx(max(brute_nearest(a, b).max(), brute_nearest(b, a).max()))
    assert chamfer(a, a) == 0.0 and hausdorff(a, a) == 0.0


def _grid(n):
    """``n`` points 10 cm apart on a line: every nearest neighbour across two such clouds
    shifted by millimetres is the shifted twin."""
    return np.stack([0.1 * np.arange(n), np.zeros(n), np.zeros(n)], axis=1)


def test_fscore_of_identical_and_shifted_clouds():
    cloud = _grid(10)
    assert fscore(cloud, cloud, 0.005) == 1.0
    shifted = cloud + [0.0, 0.007, 0.0]  # 7 mm: outside 5 mm, inside 10 mm, both ways
    assert fscore(shifted, cloud, 0.005) == 0.0
    assert fscore(shifted, cloud, 0.010) == 1.0
    assert fscore(cloud + [0.0, 0.0, 1.0], cloud, 0.010) == 0.0  # precision and recall both 0


def test_fscore_of_partial_coverage_is_the_harmonic_mean():
    truth = _grid(10)
    # 4 of the 10 truth points found exactly, and 2 far outliers: precision 4/6, recall 4/10.
    reconstruction = np.concatenate([truth[:4], [[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]]])
    precision, recall = 4 / 6, 4 / 10
    expected = 2 * precision * recall / (precision + recall)
    assert expected == pytest.approx(0.5)
    assert fscore(reconstruction, truth, 0.005) == pytest.approx(expected)
    assert fscore(truth, reconstruction, 0.005) == pytest.approx(expected)  # symmetric


def test_fscore_from_distances_is_vectorised_over_thresholds_and_strict():
    to_truth = np.array([0.001, 0.004, 0.008, 0.05])
    to_reconstruction = np.array([0.002, 0.009])
    # 5 mm: precision 2/4, recall 1/2 -> 0.5; 10 mm: 3/4 and 2/2 -> 6/7; 1 mm (strict): 0 and 0.
    np.testing.assert_allclose(fscore_from_distances(to_truth, to_reconstruction, [0.005, 0.010, 0.001]),
                               [0.5, 6 / 7, 0.0])
    assert fscore_from_distances(to_truth, to_reconstruction, 0.005).shape == ()


def test_reconstruction_metrics_carry_fscores_from_the_same_distances(rng):
    a, b = rng.random((200, 3)) * 0.05, rng.random((150, 3)) * 0.05
    metrics = reconstruction_metrics(a, b)
    assert set(metrics) == {"chamfer", "hausdorff", "emd", "fscore_5mm", "fscore_10mm"}
    assert FSCORE_THRESHOLDS_M == (0.005, 0.010)
    assert metrics["chamfer"] == chamfer(a, b) and metrics["hausdorff"] == hausdorff(a, b)
    assert metrics["fscore_5mm"] == fscore(a, b, 0.005) and metrics["fscore_10mm"] == fscore(a, b, 0.010)
    assert 0.0 < metrics["fscore_5mm"] < metrics["fscore_10mm"] <= 1.0
    assert set(surface_metrics(a, b, fscore_thresholds_m=(0.0025,))) == {"chamfer", "hausdorff", "fscore_2.5mm"}


def test_emd_matches_brute_force_permutations(rng):
    a, b = rng.random((6, 3)), rng.random((6, 3))
    best = min(np.linalg.norm(a - b[list(p)], axis=1).mean() for p in itertools.permutations(range(6)))
    assert emd(a, b) == pytest.approx(best)


def test_emd_of_a_translated_cloud_is_the_shift(rng):
    a = rng.random((300, 3))
    assert emd(a, a + [0.001, 0, 0]) == pytest.approx(0.001, rel=1e-6)


def test_warm_started_assignment_is_scipys_optimum(rng):
    from scipy.optimize import linear_sum_assignment
    from scipy.spatial.distance import cdist

    from actor_drake.metrics import optimal_assignment
    from actor_drake.metrics.distances import ASSIGNMENT_WARM_START_MIN_POINTS

    n = 2 * ASSIGNMENT_WARM_START_MIN_POINTS
    a, b = rng.random((n, 3)) * 0.1, rng.random((n, 3)) * 0.1 + [0.02, 0.0, 0.0]
    cost = cdist(a, b)
    rows, cols = optimal_assignment(cost)
    assert np.array_equal(rows, np.arange(n)) and np.array_equal(np.sort(cols), np.arange(n))
    plain_rows, plain_cols = linear_sum_assignment(cost)
    assert cost[rows, cols].sum() == pytest.approx(cost[plain_rows, plain_cols].sum(), rel=1e-12)
    assert emd(a, a) == 0.0
    assert emd(a, a + [0.001, 0, 0]) == pytest.approx(0.001, rel=1e-9)


def test_emd_approx_is_an_upper_bound_close_to_exact(rng):
    a, b = rng.random((1024, 3)) * 0.1, rng.random((1024, 3)) * 0.1
    exact = emd(a, b)
    approx = emd_approx(a, b, block_size=128)
    assert exact <= approx <= exact * 1.25
    assert emd_approx(a, a + [0.002, 0, 0]) == pytest.approx(0.002)


def test_adi_is_zero_for_the_true_pose_and_symmetric_invariant(rng):
    # A ring symmetric about z: a rotation about z changes nothing under ADI.
    theta = np.linspace(0, 2 * np.pi, 720, endpoint=False)
    ring = np.stack([0.05 * np.cos(theta), 0.05 * np.sin(theta), np.zeros_like(theta)], 1)
    R = Rotation.from_euler("z", 37, degrees=True).as_matrix()
    t = np.array([0.1, 0.2, 0.0])
    assert adi(ring, np.eye(3), t, np.eye(3), t) == 0.0
    assert adi(ring, np.eye(3), t, R, t) < 1e-3
    assert adi(ring, np.eye(3), t, np.eye(3), t + [0, 0, 0.01]) == pytest.approx(0.01)


def test_metrics_reject_bad_clouds(rng):
    with pytest.raises(PointCloudError, match="empty"):
        chamfer(np.zeros((0, 3)), rng.random((3, 3)))
    with pytest.raises(PointCloudError, match="NaN"):
        emd(np.full((3, 3), np.nan), rng.random((3, 3)))


def test_metrics_cli_prints_json(tmp_path, rng, capsys):
    a, b = rng.random((100, 3)), rng.random((100, 3))
    write_ply(tmp_path / "a.ply", a)
    write_ply(tmp_path / "b.ply", b)
    assert main(["metrics", str(tmp_path / "a.ply"), str(tmp_path / "b.ply")]) == 0
    result = json.loads(capsys.readouterr().out)
    assert set(result) >= {"chamfer", "hausdorff", "emd", "fscore_5mm", "fscore_10mm"}
    a32, b32 = a.astype(np.float32).astype(float), b.astype(np.float32).astype(float)
    assert result["chamfer"] == pytest.approx(chamfer(a32, b32))
    assert result["fscore_10mm"] == pytest.approx(fscore(a32, b32, 0.010))


def test_metrics_cli_prints_the_fscore_of_a_shifted_cloud(tmp_path, capsys):
    cloud = _grid(10)
    write_ply(tmp_path / "a.ply", cloud)
    write_ply(tmp_path / "b.ply", cloud + [0.0, 0.007, 0.0])
    assert main(["metrics", str(tmp_path / "a.ply"), str(tmp_path / "b.ply")]) == 0
    result = json.loads(capsys.readouterr().out)
    assert (result["fscore_5mm"], result["fscore_10mm"]) == (0.0, 1.0)


def test_metrics_cli_bad_input_is_one_line(tmp_path, capsys):
    (tmp_path / "empty.ply").write_text(
        "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
    )
    code = main(["metrics", str(tmp_path / "empty.ply"), str(tmp_path / "empty.ply")])
    err = capsys.readouterr().err
    assert code == 2 and "empty" in err and len(err.strip().splitlines()) == 1
    code = main(["metrics", str(tmp_path / "missing.ply"), str(tmp_path / "empty.ply")])
    err = capsys.readouterr().err
    assert code == 2 and "missing.ply" in err and len(err.strip().splitlines()) == 1


def test_rotation_angle_and_pose_errors_against_a_known_offset(rng):
    from actor_drake.estimation import PoseEstimate
    from actor_drake.metrics import instance_pose_errors, pose_errors, rotation_angle_deg, rotation_angle_rad

    R_true = Rotation.random(random_state=1).as_matrix()
    turn = Rotation.from_rotvec([0.0, 0.0, np.deg2rad(25.0)]).as_matrix()
    assert rotation_angle_rad(R_true, turn @ R_true) == pytest.approx(np.deg2rad(25.0))
    assert rotation_angle_deg(R_true, R_true) == pytest.approx(0.0, abs=1e-6)
    p_true = np.array([0.1, -0.2, 0.0])
    model = rng.normal(size=(200, 3)) * 0.05
    estimate = PoseEstimate(turn @ R_true, p_true + [0.0, 0.003, 0.004])
    errors = instance_pose_errors(model, R_true, p_true, estimate)
    assert errors["rotation_error_deg"] == pytest.approx(25.0)
    assert errors["translation_error_m"] == pytest.approx(0.005)
    assert errors["adi"] == pytest.approx(adi(model, R_true, p_true, estimate.rotation, estimate.translation))
    assert pose_errors(R_true, p_true, estimate) == {k: errors[k] for k in ("rotation_error_deg", "translation_error_m")}


def test_placement_error_is_adi_for_the_true_model_and_pose_metrics_prefer_the_category(rng):
    from actor_drake.metrics import placement_error, pose_metrics

    model = rng.normal(size=(300, 3)) * 0.05
    R = Rotation.random(random_state=2).as_matrix()
    t = np.array([0.0, 0.01, 0.02])
    assert placement_error(model @ R.T + t, model + t) == pytest.approx(adi(model, R, t, np.eye(3), t))
    assert pose_metrics({"instance": {"adi": 0.002}, "category": {"adi": 0.004}}) == {
        "adi_instance": 0.002, "adi_category": 0.004, "adi": 0.004}
    assert pose_metrics({"instance": {"adi": 0.002}, "category": {"error": "none"}}) == {
        "adi_instance": 0.002, "adi": 0.002}
    assert pose_metrics({"method": "tiqf", "error": "only 2 tactile points"}) == {}


def test_add_counts_a_turn_about_a_symmetry_axis_that_adi_forgives():
    from scipy.spatial.transform import Rotation

    from actor_drake.metrics import add, adi

    angles = np.linspace(0.0, 2.0 * np.pi, 72, endpoint=False)
    ring = np.column_stack([0.05 * np.cos(angles), 0.05 * np.sin(angles), np.zeros(72)])  # symmetric about z
    turn = Rotation.from_rotvec([0.0, 0.0, 2.0 * np.pi / 72 * 9]).as_matrix()  # 45 degrees: onto itself
    eye, zero = np.eye(3), np.zeros(3)
    assert adi(ring, eye, zero, turn, zero) == pytest.approx(0.0, abs=1e-12)
    assert add(ring, eye, zero, turn, zero) == pytest.approx(2 * 0.05 * np.sin(np.pi / 8))  # each point's chord
    assert add(ring, eye, zero, eye, np.array([0.0, 0.0, 0.01])) == pytest.approx(0.01)
