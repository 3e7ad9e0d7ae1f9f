"""The reconstruction network and its loss: shapes, invariances, KD-tree vs brute-force
Chamfer, and an overfit sanity check."""

import numpy as np
import pytest
import torch
import trimesh

from actor_drake.metrics import chamfer
from actor_drake.pointcloud import UnitCubeNormalization, sample_surface, voxel_subsample_to_count
from actor_drake.reconstruction.losses import chamfer_brute_force, chamfer_kdtree, chamfer_loss
from actor_drake.reconstruction.network import ActorNet, NetworkConfig, count_parameters


@pytest.fixture(scope="module")
def paper_net():
    torch.manual_seed(0)
    return ActorNet().eval()


@pytest.mark.parametrize("n", [20, 57, 120, 500])
def test_paper_network_maps_any_input_size_to_2048_points(paper_net, n):
    with torch.no_grad():
        out = paper_net(torch.rand(2, n, 3))
    assert out.shape == (2, 2048, 3)
    assert torch.isfinite(out).all()


def test_paper_network_size_and_layers():
    net = ActorNet()
    convs = [m for m in net.encoder.point_layers.modules() if isinstance(m, torch.nn.Conv1d)]
    assert [c.out_channels for c in convs] == [64, 64, 128, 1024]
    assert convs[0].in_channels == 3
    deconvs = [m for m in net.decoder.modules() if isinstance(m, torch.nn.ConvTranspose1d)]
    assert len(deconvs) == 5 and deconvs[-1].out_channels == 3
    assert net.decoder.fc[0].out_features == 1024
    assert 2e6 < count_parameters(net) < 6e6  # fp16 weights stay far below 25 MB


def test_eval_output_is_invariant_to_point_order(paper_net):
    x = torch.rand(3, 80, 3, generator=torch.Generator().manual_seed(1))
    permutation = torch.randperm(80, generator=torch.Generator().manual_seed(2))
    with torch.no_grad():
        assert torch.allclose(paper_net(x), paper_net(x[:, permutation]), atol=1e-5)


def test_bad_shapes_and_configs_are_rejected():
    with pytest.raises(ValueError):
        ActorNet(NetworkConfig.tiny())(torch.rand(2, 30, 2))
    with pytest.raises(ValueError):
        NetworkConfig(decoder_channels=(512, 256, 128, 64, 4))
    with pytest.raises(ValueError):
        NetworkConfig(n_out=1000)
    assert NetworkConfig.from_dict(NetworkConfig().to_dict()) == NetworkConfig()


def test_kdtree_chamfer_equals_brute_force_in_value_and_gradient():
    generator = torch.Generator().manual_seed(3)
    prediction = torch.rand(3, 500, 3, generator=generator, dtype=torch.float64, requires_grad=True)
    target = torch.rand(3, 700, 3, generator=generator, dtype=torch.float64)
    fast = chamfer_loss(prediction, target, method="kdtree")
    (fast_grad,) = torch.autograd.grad(fast, prediction)
    slow = chamfer_loss(prediction, target, method="cdist")
    (slow_grad,) = torch.autograd.grad(slow, prediction)
    assert fast.item() == pytest.approx(slow.item(), rel=1e-12)
    assert torch.allclose(fast_grad, slow_grad, atol=1e-12)
    assert chamfer_loss(prediction, target).item() == pytest.approx(fast.item())  # auto -> kdtree on CPU


def test_chamfer_is_the_papers_form_times_alpha():
    rng = np.random.default_rng(4)
    a, b = rng.random((300, 3)), rng.random((400, 3))
    ta, tb = torch.tensor(a)[None], torch.tensor(b)[None]
    assert chamfer_kdtree(ta, tb).item() == pytest.approx(chamfer(a, b), rel=1e-9)
    assert chamfer_brute_force(ta, tb).item() == pytest.approx(chamfer(a, b), rel=1e-9)
    assert chamfer_loss(ta, tb).item() == pytest.approx(100 * chamfer(a, b), rel=1e-9)
    with pytest.raises(ValueError):
        chamfer_loss(ta, tb, method="exact")


@pytest.mark.slow
def test_small_network_overfits_one_shape():
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    mesh = trimesh.creation.cylinder(radius=0.04, height=0.15, sections=32)
    full = sample_surface(mesh, 256, seed=0)
    inputs, targets = [], []
    for _ in range(8):  # distinct subsamples: identical ones would zero the batch variance
        sparse = voxel_subsample_to_count(full, 60, rng)
        normalization = UnitCubeNormalization.fit(sparse)
        inputs.append(normalization.apply(sparse))
        targets.append(normalization.apply(full))
    x = torch.tensor(np.stack(inputs), dtype=torch.float32)
    y = torch.tensor(np.stack(targets), dtype=torch.float32)
    net = ActorNet(NetworkConfig.tiny())
    optimiser = torch.optim.Adam(net.parameters(), lr=3e-3)
    with torch.no_grad():
        initial = chamfer_kdtree(net.eval()(x), y).mean().item()
    net.train()
    for _ in range(200):
        loss = chamfer_loss(net(x), y)
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
    with torch.no_grad():
        final = chamfer_kdtree(net.eval()(x), y).mean().item()
    # Two independent 256-point samples of this cylinder are ~0.03 apart in this metric.
    assert final < 0.08
    assert final < initial / 4


def test_sliced_wasserstein_sees_density_that_chamfer_misses():
    from actor_drake.reconstruction.losses import random_directions, sliced_wasserstein

    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 1.0, 512)
    even = np.column_stack([np.zeros(512), np.zeros(512), t])
    bunched = np.column_stack([np.zeros(512), np.zeros(512), t ** 3])  # same segment, crowded at 0
    a, b = torch.tensor(even[None]), torch.tensor(bunched[None])
    directions = random_directions(16, torch.Generator().manual_seed(0)).double()
    assert float(sliced_wasserstein(a, a, directions)) == pytest.approx(0.0, abs=1e-12)
    assert float(chamfer_brute_force(a, b)) < 0.01  # Chamfer: almost the same cloud
    assert float(sliced_wasserstein(a, b, directions)) > 0.05
    # Permuting a cloud changes nothing; the gradient moves points towards the even spread.
    perm = torch.tensor(rng.permutation(512))
    assert float(sliced_wasserstein(a, b[:, perm], directions)) == pytest.approx(float(sliced_wasserstein(a, b, directions)))
    moving = b.clone().requires_grad_(True)
    sliced_wasserstein(moving, a, directions).sum().backward()
    stepped = moving.detach() - 0.01 * moving.grad / moving.grad.abs().max()
    assert float(sliced_wasserstein(stepped, a, directions)) < float(sliced_wasserstein(b, a, directions))
    with pytest.raises(ValueError, match="equal size"):
        sliced_wasserstein(a, b[:, :100], directions)


def test_sliced_wasserstein_value_and_gradient_are_those_of_torch_sorted_projections():
    """The CPU path sorts with NumPy and gathers by its order: the same value and gradient as
    sorting the projections with torch (the definition), with and without a gradient."""
    from actor_drake.reconstruction.losses import random_directions, sliced_wasserstein

    generator = torch.Generator().manual_seed(3)
    prediction = torch.rand(3, 300, 3, generator=generator, requires_grad=True)
    target = torch.rand(3, 300, 3, generator=generator)
    directions = random_directions(8, generator)
    sorted_prediction = torch.sort(prediction @ directions, dim=1).values
    expected = (sorted_prediction - torch.sort(target @ directions, dim=1).values).abs().mean(dim=(1, 2))
    expected.sum().backward()
    expected_gradient, prediction.grad = prediction.grad.clone(), None
    value = sliced_wasserstein(prediction, target, directions)
    value.sum().backward()
    torch.testing.assert_close(value, expected, rtol=1e-6, atol=1e-9)
    torch.testing.assert_close(prediction.grad, expected_gradient, rtol=1e-6, atol=1e-9)
    with torch.no_grad():
        torch.testing.assert_close(sliced_wasserstein(prediction, target, directions), expected, rtol=1e-6, atol=1e-9)


def test_repulsion_pushes_crowded_points_apart():
    from actor_drake.reconstruction.losses import repulsion

    rng = np.random.default_rng(1)
    crowded = torch.tensor(rng.normal(0.5, 0.005, (1, 200, 3)), requires_grad=True)
    spread = torch.tensor(rng.uniform(0.0, 1.0, (1, 200, 3)))
    # Lowest for neighbours near radius / sqrt(2); points farther apart than the radius do not interact.
    assert float(repulsion(crowded.detach(), 0.03)) < float(repulsion(spread, 0.03)) <= 0.0
    repulsion(crowded, 0.03).sum().backward()
    stepped = crowded.detach() - 1e-3 * crowded.grad / crowded.grad.abs().max()
    assert float(repulsion(stepped, 0.03)) < float(repulsion(crowded.detach(), 0.03))
    spacing = [float(torch.cdist(c[0].detach(), c[0].detach()).topk(2, largest=False).values[:, 1].mean()) for c in (crowded, stepped)]
    assert spacing[1] > spacing[0]


def test_a_category_conditioned_network_starts_as_the_unconditioned_one_and_then_tells_categories_apart():
    from dataclasses import replace

    torch.manual_seed(0)
    plain = ActorNet(NetworkConfig.tiny()).eval()
    conditioned = ActorNet(replace(NetworkConfig.tiny(), category_count=2)).eval()
    missing, unexpected = conditioned.load_state_dict(plain.state_dict(), strict=False)
    assert missing == ["category_embedding.weight"] and not unexpected
    x = torch.rand(3, 40, 3)
    with torch.no_grad():
        reference = plain(x)
        for codes in (None, torch.tensor([0, 1, 2])):  # zero vectors: the same answer for every code
            assert torch.equal(conditioned(x, codes), reference)
        conditioned.category_embedding.weight[1:].normal_()
        told = conditioned(x, torch.tensor([1, 2, 0]))
    assert not torch.allclose(told[0], reference[0]) and not torch.allclose(told[1], reference[1])
    assert torch.equal(told[2], reference[2])  # code 0 (unknown) keeps its zero vector
    assert NetworkConfig.from_dict(conditioned.config.to_dict()).category_count == 2
    assert NetworkConfig.from_dict({k: v for k, v in plain.config.to_dict().items()
                                    if k != "category_count"}).category_count == 0  # files from before
    with pytest.raises(ValueError, match="not conditioned"):
        plain(x, torch.tensor([1, 1, 1]))
    with pytest.raises(ValueError, match="category codes"):
        conditioned(x, torch.tensor([1, 1]))
    with pytest.raises(ValueError, match="category_count"):
        replace(NetworkConfig.tiny(), category_count=-1)
