"""Inference in world units, weights handling, the ball-pivoting surface, the Drake system,
the CLI, and the shipped weights against the GPIS baseline."""

import numpy as np
import pytest
import torch
import trimesh

from actor_drake.cli import main as cli_main
from actor_drake.errors import PointCloudError, UnknownCategoryError, WeightsError
from actor_drake.metrics import chamfer
from actor_drake.pointcloud import read_ply, sample_surface, write_ply
from actor_drake.reconstruction.inference import reconstruct, surface_from_points
from actor_drake.reconstruction.network import ActorNet, NetworkConfig
from actor_drake.reconstruction.train import save_weights


@pytest.fixture(scope="module")
def cylinder_cloud():
    mesh = trimesh.creation.cylinder(radius=0.035, height=0.12, sections=48)
    mesh.apply_translation([0.4, -0.1, 0.06])
    return mesh, sample_surface(mesh, 2048, seed=0)


def test_reconstruction_transforms_with_the_input(tiny_weights, cylinder_cloud):
    _, points = cylinder_cloud
    sparse = points[np.random.default_rng(0).choice(len(points), 80, replace=False)]
    dense = reconstruct(sparse, weights=tiny_weights)
    assert dense.shape == (256, 3)
    # Normalising by the input's box makes the output follow any shift and uniform scale.
    moved = reconstruct(2.5 * sparse + [1.0, -2.0, 0.5], weights=tiny_weights)
    np.testing.assert_allclose(moved, 2.5 * dense + [1.0, -2.0, 0.5], atol=1e-5)
    # ... and the order of the input points does not matter.
    np.testing.assert_allclose(reconstruct(sparse[::-1], weights=tiny_weights), dense, atol=1e-6)


@pytest.mark.parametrize("points, message", [
    (np.zeros((0, 3)), "empty"),
    (np.full((30, 3), np.nan), "NaN"),
    (np.random.default_rng(0).random((5, 3)), "at least 10"),
    (np.ones((30, 3)), "degenerate: its 30 points are collinear \\(or coincident\\)"),
    (np.outer(np.linspace(0.0, 0.2, 30), [1.0, 0.5, 0.2]), "collinear"),
    (np.zeros((30, 2)), "shape"),
])
def test_bad_clouds_raise_point_cloud_errors(tiny_weights, points, message):
    with pytest.raises(PointCloudError, match=message):
        reconstruct(points, weights=tiny_weights)


def test_missing_corrupt_and_unknown_inputs_raise_named_errors(tmp_path, tiny_weights, cylinder_cloud):
    points = cylinder_cloud[1][:50]
    with pytest.raises(WeightsError, match="nowhere.pt"):
        reconstruct(points, weights=tmp_path / "nowhere.pt")
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"not a torch file")
    with pytest.raises(WeightsError, match="corrupt.pt"):
        reconstruct(points, weights=corrupt)
    with pytest.raises(UnknownCategoryError, match="teapot"):
        reconstruct(points, category="teapot", weights=tiny_weights)
    assert reconstruct(points, category="can", weights=tiny_weights).shape == (256, 3)


def test_ball_pivoting_surface_lies_on_the_points(cylinder_cloud):
    mesh, points = cylinder_cloud
    surface = surface_from_points(points)
    assert len(surface.faces) > 1000
    assert chamfer(sample_surface(surface, 2048, seed=1), points) < 0.004
    normals_out = np.einsum("ij,ij->i", surface.face_normals, surface.triangles_center - surface.centroid)
    assert np.mean(normals_out > 0) > 0.9  # faces oriented outward


def test_system_reconstructs_once_per_new_cloud_above_n_min(tiny_weights, cylinder_cloud, monkeypatch):
    from actor_drake.reconstruction import inference
    from actor_drake.reconstruction.system import ReconstructionSystem, ReconstructionSystemConfig

    system = ReconstructionSystem(ReconstructionSystemConfig(n_min=20, weights=str(tiny_weights)))
    calls = []
    original = inference.reconstruct
    monkeypatch.setattr(inference, "reconstruct", lambda cloud, **kwargs: calls.append(len(cloud)) or original(cloud, **kwargs))
    context = system.CreateDefaultContext()
    port = system.GetInputPort("tactile_points")
    output = system.GetOutputPort("reconstruction")
    points = cylinder_cloud[1]

    port.FixValue(context, points[:20])
    assert output.Eval(context).shape == (0, 3) and calls == []
    port.FixValue(context, points[:40])
    assert calls == []  # computed when read, not when the cloud changes
    assert output.Eval(context).shape == (256, 3) and calls == [40]
    output.Eval(context)  # the same cloud: the cached reconstruction
    assert calls == [40]
    port.FixValue(context, points[:41])
    output.Eval(context)
    assert calls == [40, 41]


def test_reconstruct_cli_writes_cloud_and_surface(tmp_path, tiny_weights, cylinder_cloud, capsys):
    sparse = cylinder_cloud[1][::20]
    write_ply(tmp_path / "in.ply", sparse)
    code = cli_main(["reconstruct", str(tmp_path / "in.ply"), "--out", str(tmp_path / "out.ply"),
                     "--weights", str(tiny_weights)])
    assert code == 0 and read_ply(tmp_path / "out.ply").shape == (256, 3)
    code = cli_main(["reconstruct", str(tmp_path / "in.ply"), "--out", str(tmp_path / "gpis.ply"),
                     "--method", "gpis", "--surface", str(tmp_path / "gpis_mesh.ply")])
    assert code == 0 and read_ply(tmp_path / "gpis.ply").shape == (2048, 3)
    assert (tmp_path / "gpis_mesh.ply").stat().st_size > 0
    write_ply(tmp_path / "few.ply", sparse[:3])
    assert cli_main(["reconstruct", str(tmp_path / "few.ply"), "--out", str(tmp_path / "x.ply"),
                     "--weights", str(tiny_weights)]) == 2
    assert "at least 10" in capsys.readouterr().err
    assert cli_main(["reconstruct", str(tmp_path / "in.ply"), "--out", str(tmp_path / "x.ply"),
                     "--weights", str(tmp_path / "missing.pt")]) == 2
    assert "missing.pt" in capsys.readouterr().err
    code = cli_main(["reconstruct", str(tmp_path / "in.ply"), "--out", str(tmp_path / "canonical.ply"),
                     "--weights", str(tiny_weights), "--category", "can", "--canonical-aspect", "--yaw-hypotheses", "3"])
    assert code == 0 and read_ply(tmp_path / "canonical.ply").shape == (256, 3)
    assert not np.allclose(read_ply(tmp_path / "canonical.ply"), read_ply(tmp_path / "out.ply"))
    code = cli_main(["reconstruct", str(tmp_path / "in.ply"), "--out", str(tmp_path / "plain.ply"),
                     "--weights", str(tiny_weights), "--no-canonical-aspect"])
    assert code == 0 and not np.allclose(read_ply(tmp_path / "plain.ply"), read_ply(tmp_path / "out.ply"))
    assert cli_main(["reconstruct", str(tmp_path / "in.ply"), "--out", str(tmp_path / "x.ply"),
                     "--yaw-hypotheses", "0"]) == 2
    assert "--yaw-hypotheses: must be a positive integer" in capsys.readouterr().err
    assert cli_main(["reconstruct", str(tmp_path / "in.ply"), "--out", str(tmp_path / "x.ply"),
                     "--method", "gpis", "--canonical-aspect"]) == 2
    assert "--canonical-aspect apply to --method actor only" in capsys.readouterr().err
    assert cli_main(["reconstruct", str(tmp_path / "in.ply"), "--out", str(tmp_path / "x.ply"),
                     "--method", "gpis", "--no-canonical-aspect"]) == 2
    assert "--no-canonical-aspect apply to --method actor only" in capsys.readouterr().err


def test_floor_height_is_used_only_by_weights_trained_with_the_floor_normalisation(tmp_path, cylinder_cloud):
    from actor_drake.reconstruction.dataset import DatasetConfig
    from actor_drake.reconstruction.train import TrainConfig

    torch.manual_seed(0)
    net = ActorNet(NetworkConfig.tiny())
    with torch.no_grad():
        for _ in range(5):
            net(torch.rand(8, 50, 3))
    _, surface = cylinder_cloud
    upper = surface[surface[:, 2] > 0.04][::8]  # a tactile cloud: nothing near the base
    outputs = {}
    for floor in (True, False):
        path = tmp_path / f"floor_{floor}.pt"
        config = TrainConfig(dataset=DatasetConfig(floor_normalization=floor), network=NetworkConfig.tiny())
        save_weights(net.eval(), path, categories=("can",), train_config=config)
        outputs[floor] = (reconstruct(upper, weights=path, floor_z_m=0.0, merge=False),
                          reconstruct(upper, weights=path, merge=False))
    with_floor, without = outputs[True]
    assert with_floor[:, 2].min() < without[:, 2].min() - 0.01  # the box now reaches the table
    np.testing.assert_array_equal(*outputs[False])  # older weights ignore the floor


def test_reconstruction_passes_through_its_input_unless_told_not_to(tiny_weights, cylinder_cloud):
    from actor_drake.metrics import nearest_distances

    _, points = cylinder_cloud
    sparse = points[np.random.default_rng(1).choice(len(points), 60, replace=False)]
    merged = reconstruct(sparse, weights=tiny_weights)
    alone = reconstruct(sparse, weights=tiny_weights, merge=False)
    assert merged.shape == alone.shape
    assert nearest_distances(sparse, merged).max() < 1e-12  # every measured point is kept
    assert nearest_distances(sparse, alone).max() > 1e-6
    assert np.count_nonzero(np.any(merged != alone, axis=1)) == len(sparse)
