"""Global initialisation (hypotheses, free-space scoring), the joint scale estimate and the
confidence every estimate carries, through the function, the system and the CLI."""

import json

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from actor_drake.cli import main
from actor_drake.errors import ConfigError, PointCloudError
from actor_drake.estimation import FreeSpace, GlobalInitConfig, PoseEstimate, estimate_pose
from actor_drake.estimation.common import aabb_extent, fit_scale, trimmed_extent
from actor_drake.estimation.icp import estimate_pose_icp
from actor_drake.estimation.tiqf import estimate_pose_tiqf
from actor_drake.estimation.initialization import hypothesis_rotations, pose_scores
from actor_drake.metrics import adi
from actor_drake.pointcloud import sample_surface, write_ply
from estimation_fixtures import model_cloud, rotation_error_deg, tactile_cloud, true_pose


def l_shape_mesh() -> trimesh.Trimesh:
    """An upright box with a block on one side: no turn about the vertical maps it onto
    itself, so a yaw is recovered or it is not."""
    body = trimesh.creation.box([0.06, 0.08, 0.2])
    body.apply_translation([0.0, 0.0, 0.1])
    block = trimesh.creation.box([0.05, 0.04, 0.06])
    block.apply_translation([0.055, 0.02, 0.05])
    return trimesh.util.concatenate([body, block])


@pytest.fixture(scope="module")
def l_shape():
    mesh = l_shape_mesh()
    return mesh, model_cloud(mesh, n=1500)


@pytest.mark.parametrize("method", ["tiqf", "icp"])
def test_a_cloud_turned_150_degrees_about_the_vertical_is_recovered(l_shape, method):
    mesh, model = l_shape
    rotation, translation = true_pose(yaw_deg=150.0)
    scene = tactile_cloud(mesh, 40, seed=3) @ rotation.T + translation
    scene += np.random.default_rng(4).normal(0.0, 5e-4, scene.shape)
    # A local refinement from the upright, unturned start stays in the wrong minimum...
    local = estimate_pose(scene, model, method)
    assert rotation_error_deg(local.rotation, rotation) > 30.0
    # ...the global initialisation finds the turn.
    found = estimate_pose(scene, model, method, initialization=GlobalInitConfig())
    assert rotation_error_deg(found.rotation, rotation) < 3.0
    assert adi(model, rotation, translation, found.rotation, found.translation) < 2e-3
    assert found.hypotheses == GlobalInitConfig().hypotheses_n > 1


def test_hypotheses_start_with_the_given_rotation_and_cover_tilts_and_flips():
    start = true_pose(yaw_deg=20.0)[0]
    config = GlobalInitConfig(yaw_steps_n=6, tilt_deg=30.0, tilt_axes_n=2, flips=True)
    rotations = hypothesis_rotations(start, config)
    assert len(rotations) == config.rotations_n == 6 * 5 * 2
    assert config.hypotheses_n == 3 * 60 + 1  # at three places along the axis, and the start
    np.testing.assert_allclose(rotations[0], start, atol=1e-12)
    np.testing.assert_allclose(np.einsum("kji,kjl->kil", rotations, rotations), np.broadcast_to(np.eye(3), (60, 3, 3)),
                               atol=1e-12)
    tilt_deg = np.degrees(np.arccos(np.clip((rotations @ start.T)[:, 2, 2], -1, 1)))
    assert set(np.round(tilt_deg).astype(int)) == {0, 30, 150, 180}


def test_global_init_config_rejects_bad_values():
    with pytest.raises(ConfigError, match="method"):
        GlobalInitConfig(method="teaser")
    with pytest.raises(ConfigError, match="yaw_steps_n"):
        GlobalInitConfig(yaw_steps_n=0)
    with pytest.raises(ConfigError, match="initialization"):
        estimate_pose(np.eye(3), np.eye(3), initialization="global")


def one_sided_box_problem():
    """Touches on the +x face of a box only, and the free space the fingers came through
    (x beyond the face): the box behind the face (truth) and the box turned half about
    the vertical, so that it sticks out through the free space, fit the face equally."""
    mesh = trimesh.creation.box([0.06, 0.1, 0.2])
    mesh.apply_translation([0.0, 0.0, 0.1])
    model = model_cloud(mesh, n=2000)
    rng = np.random.default_rng(0)
    face = np.column_stack([np.full(60, 0.03), rng.uniform(-0.045, 0.045, 60), rng.uniform(0.01, 0.19, 60)])
    free_points = np.column_stack([rng.uniform(0.045, 0.12, 20000), rng.uniform(-0.06, 0.06, 20000),
                                   rng.uniform(0.0, 0.2, 20000)])
    free = FreeSpace.from_points(free_points, 0.01, lower_W=[-0.1, -0.1, 0.0], shape=(25, 20, 21))
    truth = (np.eye(3), np.zeros(3))
    turned = (true_pose(yaw_deg=180.0)[0], np.array([0.06, 0.0, 0.0]))  # box centre at x = 0.06
    return model, face, free, truth, turned


def test_free_space_scoring_rejects_a_pose_through_free_cells():
    model, face, free, truth, turned = one_sided_box_problem()
    tree = cKDTree(model)
    rotations = np.array([truth[0], turned[0]])
    translations = np.array([truth[1], turned[1]])
    _, residual, _ = pose_scores(face, model, tree, rotations, translations, None, 0.02)
    assert abs(residual[0] - residual[1]) < 1e-3  # the touches alone cannot tell them apart
    score, _, fraction = pose_scores(face, model, tree, rotations, translations, free, 0.02)
    assert fraction[0] < 0.02 and fraction[1] > 0.3 and score[1] > score[0] + 5e-3
    estimate = estimate_pose(face, model, "icp", initial_rotation=turned[0], initial_translation=turned[1],
                             initialization=GlobalInitConfig(), free_space=free)
    assert estimate.translation[0] < 0.01 and estimate.free_space_fraction < 0.02


def test_free_space_from_an_occupancy_grid_is_the_swept_cells_eroded():
    from actor_drake.planning.occupancy import make_grid

    grid = make_grid([[-0.05, -0.05], [0.05, 0.05]])
    # Rays along x at y = 0, z = 0.1 and their neighbours, all missing: a swept slab.
    origins = np.array([[-0.07, y, z] for y in (-0.01, 0.0, 0.01) for z in (0.09, 0.1, 0.11)])
    grid.integrate_rays(origins, origins + [0.14, 0.0, 0.0], np.zeros(len(origins), dtype=bool))
    free = FreeSpace.from_occupancy(grid)
    assert free.fraction_free(np.array([[0.0, 0.0, 0.1]])) == 1.0  # the slab's core
    assert free.fraction_free(np.array([[0.0, 0.01, 0.1], [0.0, 0.03, 0.1], [0.0, 0.0, 0.3]])) == 0.0
    assert FreeSpace.from_occupancy(grid, erode_cells_n=0).fraction_free(np.array([[0.0, 0.01, 0.1]])) == 1.0


def test_joint_scale_reads_the_radius_from_a_side_and_keeps_the_prior_height():
    # Points on a cylinder's side (radius 3 cm) matched to a model of radius 2.5 cm.
    angle = np.linspace(0.0, 2 * np.pi, 40, endpoint=False)
    height = np.linspace(0.02, 0.18, 40)
    model = np.column_stack([0.025 * np.cos(angle), 0.025 * np.sin(angle), height])
    normals = np.column_stack([np.cos(angle), np.sin(angle), np.zeros(40)])
    scene = model * [1.2, 1.2, 1.0] + [0.001, -0.002, 0.0]  # the true radial scale 1.2, shifted
    prior = np.array([1.1, 1.1, 0.9])
    scale = fit_scale(scene, model, normals, prior, np.array([0.05, 0.05, 0.2]))
    np.testing.assert_allclose(scale[:2], 1.2, rtol=0.01)
    np.testing.assert_allclose(scale[2], 0.9, rtol=0.01)  # a straight side says nothing of height


@pytest.mark.parametrize("scale_method, rtol", [("joint", 0.02), ("aabb", 0.15)])
def test_scale_is_estimated_with_the_global_initialisation(l_shape, scale_method, rtol):
    from actor_drake.estimation import TiqfConfig

    mesh, model = l_shape
    rotation, translation = true_pose(yaw_deg=-100.0)
    scale = np.array([1.15, 0.9, 1.1])
    scene = (tactile_cloud(mesh, 120, seed=8) * scale) @ rotation.T + translation
    estimate = estimate_pose(scene, model, "tiqf", True, TiqfConfig(scale_method=scale_method),
                             initialization=GlobalInitConfig())
    assert rotation_error_deg(estimate.rotation, rotation) < 5.0
    # The bounding-box ratio (the paper's) widens with any rotation error; the joint fit does not.
    np.testing.assert_allclose(estimate.scale, scale, rtol=rtol)


def test_every_method_reports_its_confidence(l_shape):
    mesh = l_shape[0]
    model = model_cloud(mesh, n=8000)  # dense: a right pose leaves every touch within 5 mm
    rotation, translation = true_pose()
    scene = tactile_cloud(mesh, 50, seed=5) @ rotation.T + translation
    outliers = scene.copy()
    outliers[:10] += np.random.default_rng(6).normal(0.0, 0.05, (10, 3))
    for method in ("tiqf", "icp", "sparse-icp"):
        clean = estimate_pose(scene, model, method, initial_rotation=rotation, initial_translation=translation)
        assert clean.inlier_fraction == 1.0 and clean.residual_m < 2.5e-3
        noisy = estimate_pose(outliers, model, method, initial_rotation=rotation, initial_translation=translation)
        assert noisy.inlier_fraction <= 0.85  # 10 of 50 touches are 5 cm off (and pull the fit)
        confidence = noisy.to_dict()["confidence"]
        assert confidence["inlier_fraction"] == noisy.inlier_fraction
        assert confidence["residual_m"] == noisy.residual_m > clean.residual_m
        assert confidence["free_space_fraction"] is None
        json.dumps(noisy.to_dict())  # JSON-ready, no NaN
    assert np.isnan(PoseEstimate(np.eye(3), np.zeros(3)).inlier_fraction)


def test_cli_searches_globally_without_init_and_prints_the_confidence(l_shape, tmp_path, capsys):
    mesh, model = l_shape
    rotation, translation = true_pose(yaw_deg=150.0)
    write_ply(tmp_path / "scene.ply", tactile_cloud(mesh, 40, seed=3) @ rotation.T + translation)
    write_ply(tmp_path / "model.ply", model)
    args = ["estimate-pose", "--scene", str(tmp_path / "scene.ply"), "--model", str(tmp_path / "model.ply")]
    assert main(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert rotation_error_deg(np.array(out["rotation"]), rotation) < 3.0
    assert out["hypotheses"] > 1 and out["confidence"]["inlier_fraction"] > 0.9
    (tmp_path / "init.json").write_text(json.dumps({"rotation": np.eye(3).tolist(), "translation": [0, 0, 0]}))
    assert main(args + ["--init", str(tmp_path / "init.json")]) == 0
    local = json.loads(capsys.readouterr().out)
    assert local["hypotheses"] == 1 and rotation_error_deg(np.array(local["rotation"]), rotation) > 30.0
    assert main(args + ["--init", str(tmp_path / "init.json"), "--search", "global"]) == 0
    assert json.loads(capsys.readouterr().out)["hypotheses"] > 1


def test_system_scores_with_the_planner_occupancy(l_shape):
    from actor_drake.estimation.system import EstimatorConfig, TiqfEstimator
    from actor_drake.planning.occupancy import make_grid

    mesh, model = l_shape
    rotation, translation = true_pose(yaw_deg=150.0)
    system = TiqfEstimator(EstimatorConfig(method="icp", estimate_scale=False))
    context = system.CreateDefaultContext()
    system.GetInputPort("scene_points").FixValue(context, tactile_cloud(mesh, 40, seed=3) @ rotation.T + translation)
    system.GetInputPort("model_points").FixValue(context, model)
    system.GetInputPort("occupancy").FixValue(context, make_grid([[0.2, -0.2], [0.4, 0.0]]))
    estimate = system.GetOutputPort("pose_estimate").Eval(context)
    assert rotation_error_deg(estimate.rotation, rotation) < 3.0
    assert estimate.free_space_fraction == 0.0  # an untouched grid has no free cells


def test_the_table_fixes_the_height_that_touches_on_a_side_leave_open():
    mesh = trimesh.creation.cylinder(radius=0.033, height=0.115, sections=64)
    mesh.apply_translation([0.0, 0.0, 0.0575])
    model = model_cloud(mesh, n=2048)
    rotation, translation = true_pose(yaw_deg=70.0)
    points, normals = sample_surface(mesh, 3000, seed=2, return_normals=True)
    side = points[(np.abs(normals[:, 2]) < 0.1) & (points[:, 2] > 0.035) & (points[:, 2] < 0.11)][:40]
    scene = side @ rotation.T + translation
    on_table = estimate_pose(scene, model, "icp", initialization=GlobalInitConfig(), support_z_m=0.0)
    assert abs(on_table.translation[2] - translation[2]) < 4e-3  # the centroid alone puts it 2 cm high
    assert adi(model, rotation, translation, on_table.rotation, on_table.translation) < 3e-3
    with pytest.raises(ConfigError, match="support height"):
        estimate_pose(scene, model, initialization=GlobalInitConfig(), support_z_m=float("nan"))


@pytest.mark.parametrize("method", ["tiqf", "icp"])
def test_the_table_keeps_a_scaled_model_its_height_where_touches_stop_above_the_base(method):
    # Touches on a can from 35 mm up (the UR5's reach) and over its top, none lower: measured
    # from the lowest touch, the bounding-box ratio shrinks the model to 70 % of its height
    # and the fit lifts it; measured down to the table it keeps the height.
    mesh = trimesh.creation.cylinder(radius=0.033, height=0.115, sections=64)
    mesh.apply_translation([0.0, 0.0, 0.0575])
    model = model_cloud(mesh, n=2048)
    rotation, translation = true_pose(yaw_deg=70.0)
    points = sample_surface(mesh, 3000, seed=2)
    touched = points[points[:, 2] > 0.035][::12]
    scene = touched @ rotation.T + translation
    truth = model @ rotation.T + translation

    def placement_error(estimate):
        return float(cKDTree(estimate.transform(model)).query(truth)[0].mean())

    on_table = estimate_pose(scene, model, method, estimate_scale=True, initialization=GlobalInitConfig(),
                             support_z_m=0.0)
    unsupported = estimate_pose(scene, model, method, estimate_scale=True, initialization=GlobalInitConfig())
    assert abs(on_table.scale[2] - 1.0) < 0.05 and placement_error(on_table) < 2e-3
    assert unsupported.scale[2] < 0.85 and placement_error(unsupported) > 2 * placement_error(on_table)
    function = {"tiqf": estimate_pose_tiqf, "icp": estimate_pose_icp}[method]
    with pytest.raises(ConfigError, match="support height"):  # the method itself, not only estimate_pose
        function(scene, model, support_z_m=float("inf"))


def test_the_model_box_of_the_scale_step_ignores_a_few_stray_points():
    box = trimesh.creation.box([0.06, 0.08, 0.2])
    dense = sample_surface(box, 2048, seed=0)
    np.testing.assert_allclose(trimmed_extent(dense), aabb_extent(dense), rtol=0.01)
    stray = np.vstack([dense, [[0.0, 0.0, 0.25]] * 5])  # five points 15 cm above the top
    np.testing.assert_allclose(trimmed_extent(stray), aabb_extent(dense), rtol=0.01)
    flat = np.vstack([np.c_[dense[:, :2], np.zeros(len(dense))], [[0.0, 0.0, 0.01]]])
    assert trimmed_extent(flat)[2] == pytest.approx(0.01)  # a flattened axis keeps its full extent
    with pytest.raises(ConfigError, match="trimmed share"):
        trimmed_extent(dense, share=0.5)
    with pytest.raises(PointCloudError, match="empty"):
        trimmed_extent(np.zeros((0, 3)))
    with pytest.raises(PointCloudError):
        trimmed_extent(np.vstack([dense, [[np.nan, 0.0, 0.0]]]))


@pytest.mark.parametrize("method", ["tiqf", "icp"])
def test_stray_points_above_a_reconstructed_model_do_not_shrink_its_height(method):
    # A reconstruction with a few points far above the object's top (the patch-trained
    # network leaves such points): the full bounding box would count them in the model's
    # height and the scale step would shrink the model to fit the touches (to 0.67 of its
    # height, 10 mm off; clean, the same fit lies 2 mm off).
    mesh = trimesh.creation.cylinder(radius=0.033, height=0.115, sections=64)
    mesh.apply_translation([0.0, 0.0, 0.0575])
    model = model_cloud(mesh, n=2048)
    reconstructed = np.vstack([model, [[0.0, 0.0, 0.115 + 0.01 * k] for k in range(3, 9)]])
    rotation, translation = true_pose(yaw_deg=70.0)
    touched = sample_surface(mesh, 3000, seed=2)
    scene = touched[touched[:, 2] > 0.035][::12] @ rotation.T + translation
    estimate = estimate_pose(scene, reconstructed, method, estimate_scale=True, initialization=GlobalInitConfig(),
                             support_z_m=0.0)
    truth = model @ rotation.T + translation
    assert abs(estimate.scale[2] - 1.0) < 0.05
    assert float(cKDTree(estimate.transform(model)).query(truth)[0].mean()) < 3e-3
