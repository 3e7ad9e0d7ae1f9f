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
