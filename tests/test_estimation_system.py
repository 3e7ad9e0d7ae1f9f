"""The TiqfEstimator LeafSystem and the ``estimate-pose`` command."""

import json

import numpy as np
import pytest

from actor_drake.cli import main
from actor_drake.errors import ConfigError
from actor_drake.estimation import PoseEstimate, estimate_pose
from actor_drake.pointcloud import write_ply
from estimation_fixtures import box_mesh, model_cloud, perturbed, rotation_error_deg, true_pose


@pytest.fixture(scope="module")
def problem():
    model = model_cloud(box_mesh(), n=1000)
    rotation, translation = true_pose()
    scene = model[::10] @ rotation.T + translation
    return scene, model, rotation, translation


def test_system_ports_and_output_match_the_function(problem):
    from actor_drake.estimation.system import EstimatorConfig, TiqfEstimator

    scene, model, rotation, translation = problem
    system = TiqfEstimator(EstimatorConfig(method="tiqf", estimate_scale=False, initialization=None))
    assert [system.get_input_port(i).get_name() for i in range(system.num_input_ports())] == \
        ["scene_points", "model_points", "initial_pose", "occupancy"]
    assert system.get_output_port(0).get_name() == "pose_estimate"
    context = system.CreateDefaultContext()
    system.GetInputPort("scene_points").FixValue(context, scene)
    system.GetInputPort("model_points").FixValue(context, model)
    start = perturbed(rotation, translation, 10.0, 0.01)
    system.GetInputPort("initial_pose").FixValue(context, PoseEstimate(*start))
    estimate = system.GetOutputPort("pose_estimate").Eval(context)
    expected = estimate_pose(scene, model, "tiqf", False, initial_rotation=start[0], initial_translation=start[1])
    np.testing.assert_allclose(estimate.rotation, expected.rotation)
    assert rotation_error_deg(estimate.rotation, rotation) < 0.1


@pytest.mark.parametrize("method", ["icp", "sparse-icp"])
def test_system_runs_the_baselines_without_an_initial_pose(problem, method):
    from actor_drake.estimation.system import EstimatorConfig, TiqfEstimator

    scene, model, rotation, _ = problem
    system = TiqfEstimator(EstimatorConfig(method=method, estimate_scale=False))
    context = system.CreateDefaultContext()
    system.GetInputPort("scene_points").FixValue(context, model[::10] @ true_pose(yaw_deg=5.0)[0].T)
    system.GetInputPort("model_points").FixValue(context, model)
    estimate = system.GetOutputPort("pose_estimate").Eval(context)
    assert rotation_error_deg(estimate.rotation, true_pose(yaw_deg=5.0)[0]) < 0.1


def test_unknown_method_is_a_config_error():
    from actor_drake.estimation.system import EstimatorConfig

    with pytest.raises(ConfigError, match="unknown pose estimation method"):
        EstimatorConfig(method="ndt")


def test_cli_round_trip(problem, tmp_path, capsys):
    scene, model, rotation, translation = problem
    write_ply(tmp_path / "scene.ply", scene)
    write_ply(tmp_path / "model.ply", model)
    r0, t0 = perturbed(rotation, translation, 15.0, 0.01)
    (tmp_path / "init.json").write_text(json.dumps({"rotation": r0.tolist(), "translation": t0.tolist()}))
    for method in ["tiqf", "icp", "sparse-icp"]:
        code = main(["estimate-pose", "--scene", str(tmp_path / "scene.ply"), "--model", str(tmp_path / "model.ply"),
                     "--method", method, "--init", str(tmp_path / "init.json")])
        assert code == 0
        out = json.loads(capsys.readouterr().out)
        assert rotation_error_deg(np.array(out["rotation"]), rotation) < 0.05  # PLY stores float32
        np.testing.assert_allclose(out["translation"], translation, atol=1e-4)
        assert out["scale"] == [1.0, 1.0, 1.0] and out["iterations"] >= 1 and out["residual"] < 1e-4
    code = main(["estimate-pose", "--scene", str(tmp_path / "scene.ply"), "--model", str(tmp_path / "model.ply"),
                 "--scale", "--init", str(tmp_path / "init.json")])
    assert code == 0 and len(json.loads(capsys.readouterr().out)["scale"]) == 3


def test_cli_bad_input_exits_2_with_one_line(problem, tmp_path, capsys):
    _, model, _, _ = problem
    write_ply(tmp_path / "model.ply", model)
    write_ply(tmp_path / "line.ply", np.outer(np.arange(5.0), [1.0, 0.0, 0.0]))
    (tmp_path / "bad.json").write_text("{rotation: nope")
    (tmp_path / "partial.json").write_text(json.dumps({"rotation": np.eye(3).tolist()}))
    model_path = str(tmp_path / "model.ply")
    cases = [
        (["--scene", str(tmp_path / "line.ply"), "--model", model_path], "collinear"),
        (["--scene", str(tmp_path / "missing.ply"), "--model", model_path], "missing.ply"),
        (["--scene", model_path, "--model", model_path, "--init", str(tmp_path / "bad.json")], "not valid JSON"),
        (["--scene", model_path, "--model", model_path, "--init", str(tmp_path / "partial.json")], "'translation'"),
    ]
    for arguments, message in cases:
        assert main(["estimate-pose", *arguments]) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err
