import os

import numpy as np
import pytest

# Keep tests deterministic and light on this 2-core machine.
os.environ.setdefault("OMP_NUM_THREADS", "1")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def pytest_addoption(parser):
    parser.addoption("--regenerate-golden", action="store_true", default=False,
                     help="rewrite tests/golden/ from the current code instead of checking against it "
                          "(only for a deliberate change of behaviour; see tests/golden_episodes.py)")


@pytest.fixture(scope="session")
def tiny_weights(tmp_path_factory):
    """An untrained tiny network with settled BN statistics, saved as a weights file (enough
    for frame, API and bad-input tests)."""
    torch = pytest.importorskip("torch")
    from actor_drake.objects import CATEGORIES
    from actor_drake.reconstruction.network import ActorNet, NetworkConfig
    from actor_drake.reconstruction.train import save_weights

    torch.manual_seed(0)
    net = ActorNet(NetworkConfig.tiny())
    with torch.no_grad():
        for _ in range(5):
            net(torch.rand(8, 50, 3))
    path = tmp_path_factory.mktemp("weights") / "tiny.pt"
    save_weights(net.eval(), path, categories=tuple(CATEGORIES))
    return path
