"""Dataset, training loop, checkpoints and data-parallel training of the reconstruction network
(on primitive shapes and a tiny network, so that it runs in seconds)."""

import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from actor_drake.cli import main as cli_main
from actor_drake.pointcloud import sample_surface
from actor_drake.reconstruction.dataset import (
    DatasetConfig,
    generate_clouds,
    make_input,
    patch_input,
    primitive_factory,
    reachable_mask,
    tactile_like_input,
    train_and_validation_clouds,
)
from actor_drake.reconstruction.network import ActorNet, NetworkConfig
from actor_drake.reconstruction.train import (TrainConfig, bn_momentum_at, category_codes, export_weights, learning_rate_at,
                                              train)

REPO = Path(__file__).resolve().parents[1]

TINY_DATA = DatasetConfig(categories=("cylinder", "cone"), train_instances_per_category=3,
                          val_instances_per_category=1, n_points=256)
TINY = TrainConfig(steps=6, batch_size=4, log_every_steps=2, val_every_steps=3, prefetch_batches=1,
                   recalibration_batches=3, network=NetworkConfig.tiny(), dataset=TINY_DATA)


def test_bn_momentum_is_one_minus_tf_decay_scheduled_over_2e5_steps():
    config = TrainConfig()
    assert bn_momentum_at(0, config) == pytest.approx(0.5)
    assert bn_momentum_at(100_000, config) == pytest.approx(1 - 0.745)
    assert bn_momentum_at(200_000, config) == pytest.approx(0.01)
    assert bn_momentum_at(10**7, config) == pytest.approx(0.01)


@pytest.mark.slow
def test_clouds_are_cached_and_split_by_instance(tmp_path):
    train_set, val_set = train_and_validation_clouds(TINY_DATA, primitive_factory, tmp_path)
    assert train_set.points.shape == (6, 256, 3) and val_set.points.shape == (2, 256, 3)
    assert not set(train_set.seed) & set(val_set.seed)
    assert len(list(tmp_path.glob("clouds_*.npz"))) == 2
    again = generate_clouds(("cylinder", "cone"), range(3), TINY_DATA, primitive_factory, tmp_path)
    np.testing.assert_array_equal(again.points, train_set.points)
    np.testing.assert_array_equal(again.category, [0, 0, 0, 1, 1, 1])


@pytest.mark.slow
def test_tactile_inputs_leave_out_the_resting_face_and_inner_walls():
    import trimesh

    outer = trimesh.creation.cylinder(radius=0.04, height=0.1, sections=48)
    inner = trimesh.creation.cylinder(radius=0.035, height=0.1, sections=48)
    inner.apply_translation([0, 0, 0.01])
    cup = outer.difference(inner)  # an open cup: inner wall and inner floor
    cup.apply_translation([0, 0, -cup.bounds[0, 2]])
    points, normals = sample_surface(cup, 4000, seed=0, return_normals=True)
    mask = reachable_mask(cup, points, normals, min_height_m=0.004, min_normal_z=-0.5)
    radial = np.linalg.norm(points[:, :2], axis=1)
    assert not mask[points[:, 2] < 0.004].any()  # the face on the table
    assert not mask[(radial < 0.034) & (points[:, 2] > 0.02) & (points[:, 2] < 0.09)].any()  # inner wall
    assert mask[(radial > 0.0395) & (points[:, 2] > 0.01)].all()  # outer wall
    sparse = tactile_like_input(points, mask, 100, np.random.default_rng(0))
    assert len(sparse) == 100 and sparse[:, 2].min() >= 0.004


def test_inputs_and_targets_share_the_inputs_unit_cube_frame():
    import trimesh

    mesh = trimesh.creation.cylinder(radius=0.03, height=0.2)
    mesh.apply_translation([0, 0, 0.1])
    points, normals = sample_surface(mesh, 2048, seed=1, return_normals=True)
    mask = reachable_mask(mesh, points, normals, 0.004, -0.5)
    config = replace(DatasetConfig(), input_noise_m=0.0, random_yaw=False, floor_normalization=False)
    x, y, normalization = make_input(points, mask, 80, True, config, np.random.default_rng(0))
    assert x.shape == (80, 3) and y.shape == (2048, 3)
    assert np.max(x.max(axis=0) - x.min(axis=0)) == pytest.approx(1.0)
    np.testing.assert_allclose(normalization.invert(y), points, atol=1e-12)
    assert y[:, 2].min() < x[:, 2].min() - 0.01  # the unseen base lies below the input's box


def test_floor_normalisation_reaches_the_resting_plane_and_tactile_inputs_start_above_it():
    import trimesh

    mesh = trimesh.creation.cylinder(radius=0.03, height=0.2)
    mesh.apply_translation([0, 0, 0.1])
    points, normals = sample_surface(mesh, 2048, seed=1, return_normals=True)
    mask = reachable_mask(mesh, points, normals, 0.004, -0.5)
    config = replace(DatasetConfig(), input_noise_m=0.0, random_yaw=False, tactile_reach_floor_range_m=(0.03, 0.03))
    x, y, normalization = make_input(points, mask, 80, True, config, np.random.default_rng(0))
    assert normalization.invert(x)[:, 2].min() >= 0.03 - 1e-9  # nothing below the robot's reach
    assert y[:, 2].min() == pytest.approx(0.0, abs=1e-9)  # the table is the box's bottom
    assert max(np.ptp(x[:, :2], axis=0).max(), x[:, 2].max()) == pytest.approx(1.0)


def test_top_only_tactile_inputs_start_at_the_drawn_share_of_the_height_and_keep_the_table():
    import trimesh

    mesh = trimesh.creation.cylinder(radius=0.03, height=0.2)
    mesh.apply_translation([0, 0, 0.1])
    points, normals = sample_surface(mesh, 2048, seed=1, return_normals=True)
    mask = reachable_mask(mesh, points, normals, 0.004, -0.5)
    config = replace(DatasetConfig(), input_noise_m=0.0, random_yaw=False, tactile_top_only_fraction=1.0,
                     tactile_top_only_floor_range=(0.5, 0.5))
    x, y, normalization = make_input(points, mask, 80, True, config, np.random.default_rng(0))
    assert normalization.invert(x)[:, 2].min() >= 0.1 - 1e-9  # the top half only
    assert y[:, 2].min() == pytest.approx(0.0, abs=1e-9)  # still normalised down to the table
    # The share is a draw per input: with 0 no input is top-only (the earlier training's inputs).
    plain = replace(config, tactile_top_only_fraction=0.0, tactile_reach_floor_range_m=(0.004, 0.004))
    x, _, normalization = make_input(points, mask, 80, True, plain, np.random.default_rng(0))
    assert normalization.invert(x)[:, 2].min() < 0.05


def _clusters(points, gap_m):
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    tree = cKDTree(points)
    return connected_components(tree.sparse_distance_matrix(tree, gap_m))[1]


def test_patch_inputs_are_n_candidate_points_within_the_radius_of_at_most_the_drawn_number_of_places():
    # A 1 m square sheet sampled every 1 cm; only its left half may be touched.
    grid = np.stack(np.meshgrid(np.arange(100) * 0.01, np.arange(100) * 0.01), axis=-1).reshape(-1, 2)
    points = np.column_stack([grid, np.zeros(len(grid))])
    candidates = points[:, 0] < 0.5
    for seed in range(5):
        sparse = patch_input(points, candidates, 20, 2, 0.05, np.random.default_rng(seed))
        assert sparse.shape == (20, 3) and len(np.unique(sparse, axis=0)) == 20
        assert np.all(sparse[:, 0] < 0.5)  # candidates only
        # Two touched places: any point of a patch lies within 10 cm of all the others of its
        # patch, so two of the points cover the cloud with 10 cm balls (a cloud spread over the
        # half sheet, 1.1 m across, would not be).
        near = np.linalg.norm(sparse[:, None] - sparse[None], axis=2) <= 0.1 + 1e-9
        assert any(np.all(near[i] | near[j]) for i in range(20) for j in range(20))
        one = patch_input(points, candidates, 20, 1, 0.05, np.random.default_rng(seed))
        assert np.linalg.norm(one[:, None] - one[None], axis=2).max() <= 0.1 + 1e-9  # one 5 cm ball
    # Patches too small for n points grow until they hold n (a batch shares one input size).
    sparse = patch_input(points, candidates, 200, 1, 0.01, np.random.default_rng(0))
    assert sparse.shape == (200, 3) and len(np.unique(sparse, axis=0)) == 200 and np.all(sparse[:, 0] < 0.5)


@pytest.mark.parametrize("n, patches, radius_m, points, error", [
    (20, 0, 0.05, 100, "at least one patch"),
    (0, 2, 0.05, 100, "at least one patch"),
    (20, 2, 0.0, 100, "patch radius"),
    (20, 2, float("nan"), 100, "patch radius"),
    (200, 2, 0.05, 100, "at least as many"),
])
def test_patch_inputs_name_bad_arguments_instead_of_looping_or_failing_deep_inside(n, patches, radius_m, points, error):
    from actor_drake.errors import ActorError

    cloud = np.random.default_rng(0).uniform(0.0, 0.1, (points, 3))
    with pytest.raises(ActorError, match=error):
        patch_input(cloud, np.ones(points, dtype=bool), n, patches, radius_m, np.random.default_rng(0))


def test_the_patch_share_of_tactile_inputs_is_a_draw_per_input_and_off_by_default():
    import trimesh

    assert DatasetConfig().tactile_patch_fraction == 0.0  # the shipped weights' training had none
    mesh = trimesh.creation.cylinder(radius=0.05, height=0.2)
    mesh.apply_translation([0, 0, 0.1])
    points, normals = sample_surface(mesh, 2048, seed=1, return_normals=True)
    mask = reachable_mask(mesh, points, normals, 0.004, -0.5)
    config = replace(DatasetConfig(), input_noise_m=0.0, random_yaw=False, tactile_patch_fraction=1.0,
                     tactile_patch_count_range=(2, 2), tactile_patch_radius_range_m=(0.02, 0.02))
    plain = replace(config, tactile_patch_fraction=0.0)
    for seed in range(4):
        x, _, normalization = make_input(points, mask, 60, True, config, np.random.default_rng(seed))
        # Two 2 cm patches: each a clique at a 4 cm gap, so at most two groups.
        assert _clusters(normalization.invert(x), 0.04).max() + 1 <= 2
        x, _, normalization = make_input(points, mask, 60, True, plain, np.random.default_rng(seed))
        # Spread evenly over the reachable surface (about 3 cm apart): scattered at a 1.5 cm gap.
        assert _clusters(normalization.invert(x), 0.015).max() + 1 >= 20


def test_learning_rate_drops_by_the_factor_at_each_drop_step():
    assert learning_rate_at(10**6, TrainConfig()) == 1e-4  # the paper's: constant
    config = TrainConfig(learning_rate=1e-3, lr_drop_steps=(100, 200), lr_drop_factor=0.5)
    rates = [learning_rate_at(step, config) for step in (0, 99, 100, 199, 200, 10**6)]
    assert rates == pytest.approx([1e-3, 1e-3, 5e-4, 5e-4, 2.5e-4, 2.5e-4])
    assert TrainConfig.from_dict(config.to_dict()) == config


@pytest.mark.slow
def test_resumed_training_equals_uninterrupted_training(tmp_path):
    # The first part runs with a constant rate and is resumed with a schedule that drops it
    # from step 3: the resumed run must follow the new schedule, not the optimiser's saved rate.
    dropping = replace(TINY, learning_rate=1e-3, lr_drop_steps=(3,))
    straight = train(dropping, tmp_path / "a", factory=primitive_factory, cache_dir=tmp_path / "cache",
                     progress=False)
    train(replace(TINY, learning_rate=1e-3, steps=3), tmp_path / "b", factory=primitive_factory,
          cache_dir=tmp_path / "cache", progress=False)
    resumed = train(dropping, tmp_path / "b", resume=True, factory=primitive_factory,
                    cache_dir=tmp_path / "cache", progress=False)
    assert straight.step == resumed.step == 6
    for (name, a), b in zip(straight.model.state_dict().items(), resumed.model.state_dict().values()):
        assert torch.equal(a, b), name
    records = [json.loads(line) for line in (tmp_path / "a" / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in records if r["kind"] == "train"] == [2, 4, 6]
    assert [r["lr"] for r in records if r["kind"] == "train"] == pytest.approx([1e-3, 1e-4, 1e-4])
    constant = train(replace(TINY, learning_rate=1e-3), tmp_path / "c", factory=primitive_factory,
                     cache_dir=tmp_path / "cache", progress=False)
    assert not all(torch.equal(a, b) for a, b in zip(constant.model.parameters(), straight.model.parameters()))
    validation = [r for r in records if r["kind"] == "val"]
    assert [r["step"] for r in validation] == [3, 6]
    assert set(validation[-1]["chamfer_m"]) == {"cylinder", "cone"}
    assert all(np.isfinite(v) for v in validation[-1]["chamfer_m"].values())

    weights = export_weights(tmp_path / "a" / "checkpoint.pt", tmp_path / "w.pt", factory=primitive_factory,
                             cache_dir=tmp_path / "cache")
    assert all(v.dtype == torch.float16 for v in weights["state_dict"].values() if v.is_floating_point())
    checkpoint = torch.load(tmp_path / "a" / "checkpoint.pt", weights_only=False)
    assert weights["metadata"]["train_elapsed_s"] == checkpoint["elapsed_s"] > 0
    assert weights["metadata"]["recalibration_batches"] == checkpoint["config"]["recalibration_batches"] > 0


@pytest.mark.slow
def test_two_gloo_processes_end_with_identical_weights(tmp_path):
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH=str(REPO))
    command = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2",
               str(REPO / "tests" / "reconstruction_ddp_worker.py"), str(tmp_path)]
    completed = subprocess.run(command, env=env, capture_output=True, text=True, timeout=120)
    assert completed.returncode == 0, completed.stderr[-2000:]
    rank0 = torch.load(tmp_path / "rank0.pt")
    rank1 = torch.load(tmp_path / "rank1.pt")
    checkpoint = torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=False)
    assert checkpoint["step"] == 4
    for name, value in rank0.items():
        assert torch.equal(value, rank1[name]), name
    torch.manual_seed(0)
    fresh = ActorNet(NetworkConfig.tiny()).state_dict()
    assert any(not torch.equal(fresh[k], rank0[k]) for k in fresh if fresh[k].is_floating_point())


@pytest.mark.parametrize("arguments, message", [
    (["--steps", "0"], "steps must be positive"),
    (["--categories", "teapot"], "unknown categories"),
    (["--lr-drop-at", "0"], "lr-drop-at steps must be positive"),
    (["--lr-drop-factor", "1.5"], "lr-drop-factor must be in (0, 1]"),
    (["--tactile-top-only", "1.5", "0.3", "0.6"], "--tactile-top-only needs"),
    (["--tactile-top-only", "0.2", "0.6", "0.3"], "--tactile-top-only needs"),
    (["--tactile-patches", "1.5"], "--tactile-patches needs"),
    (["--tactile-patches", "nan"], "--tactile-patches"),
    (["--category-dropout", "0.5"], "--category-dropout needs --category-conditioning"),
    (["--category-conditioning", "--category-dropout", "1.5"], "--category-dropout needs 0 <= SHARE <= 1"),
    (["--category-lr-factor", "10"], "--category-lr-factor needs --category-conditioning"),
    (["--category-conditioning", "--category-lr-factor", "0"], "--category-lr-factor must be positive"),
])
def test_train_cli_rejects_bad_arguments(tmp_path, capsys, arguments, message):
    assert cli_main(["train", "--out", str(tmp_path / "run")] + arguments) == 2
    assert message in capsys.readouterr().err


@pytest.mark.slow
def test_resume_after_a_kill_mid_checkpoint_write_equals_uninterrupted_training(tmp_path):
    every_two_steps = replace(TINY, checkpoint_every_s=0.0)  # a checkpoint at every log step (2, 4, 6)
    (tmp_path / "config.json").write_text(json.dumps(every_two_steps.to_dict()))
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH=str(REPO))
    command = [sys.executable, str(REPO / "tests" / "reconstruction_kill_worker.py"), str(tmp_path / "config.json"),
               str(tmp_path)]
    completed = subprocess.run(command, env=env, capture_output=True, text=True, timeout=120)
    assert completed.returncode == -9, completed.stderr[-2000:]
    run = tmp_path / "run"
    assert [p.name for p in run.glob(".checkpoint.pt.*.tmp")], "the kill should leave a half-written temporary"
    assert torch.load(run / "checkpoint.pt", weights_only=False)["step"] == 2  # the last complete save
    resumed = train(every_two_steps, run, resume=True, factory=primitive_factory, cache_dir=tmp_path / "cache",
                    progress=False)
    assert not list(run.glob(".checkpoint.pt.*.tmp"))
    straight = train(every_two_steps, tmp_path / "straight", factory=primitive_factory, cache_dir=tmp_path / "cache",
                     progress=False)
    assert resumed.step == straight.step == 6
    for (name, a), b in zip(straight.model.state_dict().items(), resumed.model.state_dict().values()):
        assert torch.equal(a, b), name


def _one_line_exit_2(capsys, argv, needle):
    assert cli_main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err and "Traceback" not in err, err


def test_bad_checkpoints_and_paths_fail_before_the_dataset_is_built(tmp_path, capsys, monkeypatch):
    import actor_drake.reconstruction.train as train_module

    def no_dataset(*args, **kwargs):
        raise AssertionError("the dataset must not be built for bad input")

    monkeypatch.setattr(train_module, "train_and_validation_clouds", no_dataset)
    run = tmp_path / "run"
    run.mkdir()
    (run / "checkpoint.pt").write_bytes(b"\x00garbage" * 100)
    _one_line_exit_2(capsys, ["train", "--out", str(run), "--resume"], "not a readable checkpoint")
    real = tmp_path / "real.pt"
    torch.save({"model": {}, "step": 1}, real)
    (run / "checkpoint.pt").write_bytes(real.read_bytes()[:-40])  # truncated
    _one_line_exit_2(capsys, ["train", "--out", str(run), "--resume"], "not a readable checkpoint")
    (run / "checkpoint.pt").write_bytes(real.read_bytes())  # a torch file, not a checkpoint
    _one_line_exit_2(capsys, ["train", "--out", str(run), "--resume"], "missing optimiser")
    (tmp_path / "file").write_text("x")
    _one_line_exit_2(capsys, ["train", "--out", str(tmp_path / "file")], "is a file; a folder is expected")
    _one_line_exit_2(capsys, ["train", "--out", str(tmp_path / "b"), "--export", str(tmp_path)], "is a folder")
    _one_line_exit_2(capsys, ["train", "--out", str(tmp_path / "c"), "--lr", "-1"], "argument --lr")
    _one_line_exit_2(capsys, ["train", "--out", str(tmp_path / "c"), "--lr", "nan"], "finite")
    _one_line_exit_2(capsys, ["train", "--out", str(tmp_path / "c"), "--seed", "-1"], "non-negative")
    assert not (tmp_path / "b").exists() and not (tmp_path / "c").exists()
    assert not list(tmp_path.rglob("*.tmp"))


@pytest.mark.slow
def test_resume_without_a_checkpoint_says_so_and_export_to_a_folder_leaves_nothing(tmp_path, recwarn):
    from actor_drake.errors import InputWarning, PathError

    result = train(replace(TINY, steps=2), tmp_path / "run", resume=True, factory=primitive_factory,
                   cache_dir=tmp_path / "cache", progress=False)
    assert result.step == 2
    assert any(issubclass(w.category, InputWarning) and "no checkpoint" in str(w.message) for w in recwarn)
    (tmp_path / "weights").mkdir()
    with pytest.raises(PathError, match="is a folder"):
        export_weights(tmp_path / "run" / "checkpoint.pt", tmp_path / "weights", factory=primitive_factory,
                       cache_dir=tmp_path / "cache", recalibrate=False)
    assert not list(tmp_path.glob("*.tmp")) and not list(tmp_path.glob(".*.tmp"))


def test_coverage_terms_are_off_by_default_and_resume_identically(tmp_path):
    from actor_drake.reconstruction.train import training_loss

    x, y = torch.rand(2, 256, 3), torch.rand(2, 256, 3)
    assert set(training_loss(x, y, TINY, 0)) == {"chamfer", "total"}  # the paper's loss
    covered = replace(TINY, sliced_wasserstein_weight=1.0, repulsion_weight=0.5, learning_rate=1e-3,
                      dataset=replace(TINY_DATA, anisotropic_scale_range=(0.9, 1.1), max_tilt_rad=0.05))
    terms = training_loss(x, y, covered, 0)
    assert set(terms) == {"chamfer", "sliced_wasserstein", "repulsion", "total"}
    assert float(terms["total"]) == pytest.approx(sum(float(v) for k, v in terms.items() if k != "total"))
    straight = train(covered, tmp_path / "a", factory=primitive_factory, cache_dir=tmp_path / "cache", progress=False)
    train(replace(covered, steps=3), tmp_path / "b", factory=primitive_factory, cache_dir=tmp_path / "cache",
          progress=False)
    resumed = train(covered, tmp_path / "b", resume=True, factory=primitive_factory, cache_dir=tmp_path / "cache",
                    progress=False)
    for (name, a), b in zip(straight.model.state_dict().items(), resumed.model.state_dict().values()):
        assert torch.equal(a, b), name
    record = json.loads((tmp_path / "a" / "metrics.jsonl").read_text().splitlines()[0])
    assert set(record["terms"]) == {"chamfer", "sliced_wasserstein", "repulsion"}


def test_a_fresh_run_can_start_from_exported_weights_and_validate_on_held_out_families(tmp_path):
    first = train(TINY, tmp_path / "a", factory=primitive_factory, cache_dir=tmp_path / "cache", progress=False)
    export_weights(tmp_path / "a" / "checkpoint.pt", tmp_path / "w.pt", factory=primitive_factory,
                   cache_dir=tmp_path / "cache", recalibrate=False)
    data = replace(TINY_DATA, family_val_instances_per_category=1)
    started = replace(TINY, steps=1, init_weights=str(tmp_path / "w.pt"), learning_rate=0.0, val_every_steps=1,
                      dataset=data)
    second = train(started, tmp_path / "b", factory=primitive_factory, cache_dir=tmp_path / "cache", progress=False,
                   family_factory=lambda category, seed: primitive_factory(category[::-1], seed))
    exported = {k: v.float() for k, v in torch.load(tmp_path / "w.pt", weights_only=False)["state_dict"].items()}
    for name, value in second.model.named_parameters():  # learning rate 0: the loaded weights
        assert torch.allclose(value, exported[name]), name
    assert not torch.equal(next(first.model.parameters()), next(ActorNet(NetworkConfig.tiny()).parameters()))
    validation = [json.loads(line) for line in (tmp_path / "b" / "metrics.jsonl").read_text().splitlines()
                  if json.loads(line)["kind"] == "val"][-1]
    assert set(validation["held_out_families"]["chamfer_m"]) == {"cylinder", "cone"}


def test_category_codes_are_index_plus_one_with_the_dropout_share_unknown_and_none_unconditioned():
    conditioned = replace(TINY, network=replace(NetworkConfig.tiny(), category_count=3))
    indices = np.array([0, 1, 2, 2] * 50)
    np.testing.assert_array_equal(category_codes(indices, replace(conditioned, category_dropout=0.0),
                                                 np.random.default_rng(0)), indices + 1)
    assert not category_codes(indices, replace(conditioned, category_dropout=1.0), np.random.default_rng(0)).any()
    codes = category_codes(indices, replace(conditioned, category_dropout=0.25), np.random.default_rng(0))
    assert 0.15 < np.mean(codes == 0) < 0.35 and np.all((codes == 0) | (codes == indices + 1))
    rng = np.random.default_rng(0)
    assert category_codes(indices, TINY, rng) is None
    assert rng.random() == np.random.default_rng(0).random()  # an unconditioned run's batches are untouched


def test_a_conditioned_run_starts_from_unconditioned_weights_and_reconstruct_tells_it_the_category(tmp_path):
    from actor_drake.errors import ConfigError, WeightsError
    from actor_drake.reconstruction.inference import reconstruct
    from actor_drake.reconstruction.train import save_weights

    data = replace(TINY_DATA, categories=("can", "cup"))
    plain = replace(TINY, dataset=data)
    train(plain, tmp_path / "a", factory=primitive_factory, cache_dir=tmp_path / "cache", progress=False)
    export_weights(tmp_path / "a" / "checkpoint.pt", tmp_path / "a.pt", factory=primitive_factory,
                   cache_dir=tmp_path / "cache")
    conditioned = replace(plain, init_weights=str(tmp_path / "a.pt"), steps=4,
                          network=replace(NetworkConfig.tiny(), category_count=2))
    result = train(conditioned, tmp_path / "b", factory=primitive_factory, cache_dir=tmp_path / "cache",
                   progress=False)
    vectors = result.model.category_embedding.weight.detach()
    assert vectors[1:].abs().sum(dim=1).min() > 0  # both categories' vectors learned from zero
    slow = train(replace(conditioned, category_lr_factor=1.0), tmp_path / "slow", factory=primitive_factory,
                 cache_dir=tmp_path / "cache", progress=False).model.category_embedding.weight.detach()
    assert vectors.abs().max() > 5 * slow.abs().max()  # the vectors' own, higher learning rate
    export_weights(tmp_path / "b" / "checkpoint.pt", tmp_path / "b.pt", factory=primitive_factory,
                   cache_dir=tmp_path / "cache")
    angle = np.random.default_rng(0).uniform(0, 2 * np.pi, 60)
    cloud = np.c_[0.03 * np.cos(angle), 0.03 * np.sin(angle), np.linspace(0.01, 0.1, 60)]
    answers = {c: reconstruct(cloud, c, weights=tmp_path / "b.pt", snap=False, merge=False)
               for c in ("can", "cup", None)}
    assert not np.allclose(answers["can"], answers["cup"]) and not np.allclose(answers["can"], answers[None])
    with pytest.raises(ConfigError, match="different network config"):
        train(replace(conditioned, network=replace(NetworkConfig.tiny(), category_count=2, fc_width=64)),
              tmp_path / "c", factory=primitive_factory, cache_dir=tmp_path / "cache", progress=False)
    net = ActorNet(replace(NetworkConfig.tiny(), category_count=2))
    save_weights(net, tmp_path / "bad.pt", categories=("can",))
    with pytest.raises(WeightsError, match="conditioned on 2 categories names 1"):
        reconstruct(cloud, weights=tmp_path / "bad.pt")


def test_a_resumed_conditioned_run_equals_an_uninterrupted_one(tmp_path):
    conditioned = replace(TINY, network=replace(NetworkConfig.tiny(), category_count=2), category_lr_factor=5.0)
    straight = train(conditioned, tmp_path / "a", factory=primitive_factory, cache_dir=tmp_path / "cache",
                     progress=False)
    train(replace(conditioned, steps=3), tmp_path / "b", factory=primitive_factory, cache_dir=tmp_path / "cache",
          progress=False)
    resumed = train(conditioned, tmp_path / "b", resume=True, factory=primitive_factory,
                    cache_dir=tmp_path / "cache", progress=False)
    for (name, a), b in zip(straight.model.state_dict().items(), resumed.model.state_dict().values()):
        assert torch.equal(a, b), name


@pytest.mark.slow
@pytest.mark.parametrize("signal_name", ["SIGINT", "SIGTERM"])
def test_an_interrupted_run_checkpoints_the_step_it_finished_and_resumes_as_if_uninterrupted(
        tmp_path, monkeypatch, signal_name):
    """A Ctrl-C or a kill arriving mid-step (here while step 4's loss is computed): the step is
    finished and checkpointed before the run stops, and resuming it gives the uninterrupted run."""
    import signal

    import actor_drake.reconstruction.train as train_module

    config = replace(TINY, learning_rate=1e-3, checkpoint_every_s=1e9)  # no periodic checkpoint
    straight = train(config, tmp_path / "a", factory=primitive_factory, cache_dir=tmp_path / "cache", progress=False)
    loss = train_module.training_loss

    def interrupted_at_step_4(prediction, target, config, step):
        if step == 4:
            os.kill(os.getpid(), getattr(signal, signal_name))
        return loss(prediction, target, config, step)

    def stop_here(signum, frame):  # what a stray SIGTERM does to this test process instead of killing it
        raise RuntimeError("the signal reached the process's own handler mid-step")

    monkeypatch.setattr(train_module, "training_loss", interrupted_at_step_4)
    # (a test run started in the background has SIGINT ignored: give both signals a handler)
    previous = {number: signal.signal(number, stop_here) for number in (signal.SIGINT, signal.SIGTERM)}
    try:
        with pytest.raises(KeyboardInterrupt):
            train(config, tmp_path / "b", factory=primitive_factory, cache_dir=tmp_path / "cache", progress=False)
        for number in previous:
            assert signal.getsignal(number) is stop_here  # the handlers are given back
        # An ignored signal (SIGINT under `nohup ... &`) stays ignored: the run goes on to its end.
        signal.signal(getattr(signal, signal_name), signal.SIG_IGN)
        assert train(config, tmp_path / "ignored", factory=primitive_factory, cache_dir=tmp_path / "cache",
                     progress=False).step == 6
        assert signal.getsignal(getattr(signal, signal_name)) is signal.SIG_IGN
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
    assert torch.load(tmp_path / "b" / "checkpoint.pt", weights_only=False)["step"] == 5
    from actor_drake.cli.train import _kept_checkpoint  # what `actor-drake train` says when interrupted

    assert _kept_checkpoint(tmp_path / "b" / "checkpoint.pt").startswith("kept step 5 in ")
    assert _kept_checkpoint(tmp_path / "none" / "checkpoint.pt") == f"no checkpoint in {tmp_path / 'none'}/"
    monkeypatch.setattr(train_module, "training_loss", loss)
    resumed = train(config, tmp_path / "b", resume=True, factory=primitive_factory, cache_dir=tmp_path / "cache",
                    progress=False)
    assert resumed.step == straight.step == 6
    for (name, a), b in zip(straight.model.state_dict().items(), resumed.model.state_dict().values()):
        assert torch.equal(a, b), name
