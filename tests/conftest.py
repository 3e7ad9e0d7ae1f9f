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


def shared_once(tmp_path_factory, name: str, produce):
    """``produce(folder)`` run once per test session, its folder shared by every module and
    every xdist worker that asks for ``name``: the first to ask runs it under a file lock in
    the session's base temp dir, the others wait for it and read the same folder. A run that
    raised leaves no result (the next to ask runs it again). Returns the folder."""
    from filelock import FileLock

    base = tmp_path_factory.getbasetemp()
    # Under xdist each worker has its own base temp dir (popen-gwN) in the session's one.
    root = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "shared"
    root.mkdir(exist_ok=True)
    folder, done = root / name, root / f"{name}.done"
    with FileLock(str(root / f"{name}.lock")):
        if not done.exists():
            if folder.exists():
                import shutil

                shutil.rmtree(folder)
            folder.mkdir()
            produce(folder)
            done.touch()
    return folder


@pytest.fixture(scope="session")
def quick_evaluation(tmp_path_factory):
    """``actor-drake evaluate --quick`` (the CI protocol), run once for the whole suite on one
    worker process (``--workers 1``: the suite's own workers have the cores): its exit code,
    what it printed, and its folder (read it; copy it to change it)."""
    import json

    from cli_run import run_cli

    def produce(folder):
        code, printed = run_cli(["evaluate", "--quick", "--workers", "1", "--out", str(folder / "evaluation")])
        (folder / "run.json").write_text(json.dumps({"code": code, "printed": printed}))

    folder = shared_once(tmp_path_factory, "quick_evaluation", produce)
    run = json.loads((folder / "run.json").read_text())
    return run["code"], run["printed"], folder / "evaluation"


@pytest.fixture(scope="session")
def golden_explore(tmp_path_factory):
    """``golden_explore(explore)``: the summary of a golden explore episode on the default path
    (``golden_episodes.run_explore_episode``), simulated once for the whole suite per entry of
    ``golden_episodes.EXPLORES``."""
    import golden_episodes as golden

    def summary(explore: dict) -> dict:
        assert explore in golden.EXPLORES, explore
        name = f"golden_explore_{explore['object']}_{explore['strategy']}"
        folder = shared_once(tmp_path_factory, name,
                             lambda f: golden.write(f / "summary.json", golden.run_explore_episode(explore)))
        return golden.read(folder / "summary.json")

    return summary
