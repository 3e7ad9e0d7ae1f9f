"""The shipped reconstruction weights (models/reconstruction/actor_net.pt): they load, are what
the model card says, and beat GPIS and the convex hull of their input over the nine held-out
test objects."""

from pathlib import Path

import numpy as np
import pytest
import torch

from actor_drake.metrics import chamfer
from actor_drake.objects import CATEGORIES, TEST_OBJECTS, make_test_object
from actor_drake.pointcloud import sample_surface
from actor_drake.reconstruction.dataset import (ROBOT_REACH_FLOOR_M as REACH_FLOOR_M, reachable_mask,
                                                tactile_like_input, yaw_rotation)
from actor_drake.reconstruction.baselines import hull_reconstruct
from actor_drake.reconstruction.gpis import gpis_reconstruct
from actor_drake.reconstruction.inference import SHIPPED_WEIGHTS, load_model, reconstruct

#: The issue's budget for everything under models/ that the weights add.
MAX_WEIGHTS_BYTES = 25 * 1024 * 1024


def test_shipped_weights_load_as_the_paper_network_for_all_categories():
    assert SHIPPED_WEIGHTS.is_file(), f"shipped weights missing: {SHIPPED_WEIGHTS}"
    assert SHIPPED_WEIGHTS.stat().st_size <= MAX_WEIGHTS_BYTES
    model = load_model()
    assert model.categories == tuple(CATEGORIES)
    assert model.step and model.step >= 1000
    payload = torch.load(SHIPPED_WEIGHTS, map_location="cpu", weights_only=False)
    assert all(v.dtype == torch.float16 for v in payload["state_dict"].values() if v.is_floating_point())
    assert payload["metadata"]["recalibration_batches"] > 0
    assert payload["network"]["encoder_channels"] == [64, 64, 128, 1024] and payload["network"]["n_out"] == 2048


def _clouds(reach_floor_m: float):
    """Per test object: one tactile cloud of 110 points (reachable surface above
    ``reach_floor_m``, fixed seed, random yaw, off the origin) and the true surface."""
    for index, name in enumerate(TEST_OBJECTS):
        mesh = make_test_object(name)
        points, normals = sample_surface(mesh, 2048, seed=7, return_normals=True)
        rng = np.random.default_rng(7 + index)
        sparse = tactile_like_input(points, reachable_mask(mesh, points, normals, reach_floor_m, -0.5), 110, rng)
        X = yaw_rotation(rng.uniform(0.0, 2.0 * np.pi))
        offset = np.array([0.45, -0.12, 0.0])
        assert len(sparse) == 110
        yield name, points @ X.T + offset, sparse @ X.T + offset


@pytest.mark.slow
def test_shipped_weights_beat_gpis_over_the_test_objects():
    """Clouds as the explore job gathers them (above the robot's lowest contacts): ACTOR's
    mean Chamfer over the nine objects is lower than GPIS's."""
    actor, gpis = [], []
    for name, truth, sparse in _clouds(REACH_FLOOR_M):
        actor.append(chamfer(reconstruct(sparse, category=TEST_OBJECTS[name], floor_z_m=0.0), truth))
        gpis.append(chamfer(gpis_reconstruct(sparse, seed=0), truth))
    assert np.mean(actor) < np.mean(gpis), (f"ACTOR {1e3 * np.mean(actor):.2f} mm vs GPIS "
                                            f"{1e3 * np.mean(gpis):.2f} mm")


def test_shipped_weights_beat_the_hull_of_their_input_over_the_test_objects():
    """Clouds that reach down to 5 mm above the table, where the convex hull of the input
    is a strong baseline (it misses no base): ACTOR's mean Chamfer is still lower."""
    actor, hull = [], []
    for name, truth, sparse in _clouds(0.005):
        actor.append(chamfer(reconstruct(sparse, category=TEST_OBJECTS[name], floor_z_m=0.0), truth))
        hull.append(chamfer(hull_reconstruct(sparse, seed=0), truth))
    assert np.mean(actor) < np.mean(hull), (f"ACTOR {1e3 * np.mean(actor):.2f} mm vs hull "
                                            f"{1e3 * np.mean(hull):.2f} mm")


#: ``reconstruct``'s output with the shipped weights and its default options on the robot-reach
#: clouds of :func:`_clouds`, every GOLDEN_STRIDE-th point, pinned before speed-ups of the
#: refinements (which must pass unchanged). Regenerate ONLY for a deliberate change of what
#: ``reconstruct`` answers (new weights, a new refinement): ``pytest
#: tests/test_reconstruction_shipped.py --regenerate-golden``.
GOLDEN_RECONSTRUCTIONS = Path(__file__).parent / "golden" / "reconstructions.json"
GOLDEN_STRIDE = 16
#: Far below any refinement's effect (tenths of a millimetre) and above float32 differences
#: between CPUs' network kernels (about 1e-7 of the unit cube).
GOLDEN_TOLERANCE_M = 1e-6


def test_reconstruct_gives_the_golden_outputs_on_fixed_clouds(request):
    import json

    outputs = {name: reconstruct(sparse, category=TEST_OBJECTS[name], floor_z_m=0.0)[::GOLDEN_STRIDE]
               for name, _, sparse in _clouds(REACH_FLOOR_M)}
    if request.config.getoption("--regenerate-golden"):
        GOLDEN_RECONSTRUCTIONS.write_text(json.dumps(
            {"weights_sha256_prefix": _weights_digest(), "stride": GOLDEN_STRIDE,
             "points_m": {name: np.round(points, 10).tolist() for name, points in outputs.items()}}, indent=0))
        pytest.skip(f"regenerated {GOLDEN_RECONSTRUCTIONS}")
    golden = json.loads(GOLDEN_RECONSTRUCTIONS.read_text())
    assert golden["weights_sha256_prefix"] == _weights_digest(), "new weights: regenerate the golden outputs"
    assert golden["stride"] == GOLDEN_STRIDE and set(golden["points_m"]) == set(outputs)
    worst = {name: float(np.abs(np.asarray(golden["points_m"][name]) - points).max()) for name, points in outputs.items()}
    assert max(worst.values()) <= GOLDEN_TOLERANCE_M, {name: f"{1e3 * d:.4f} mm" for name, d in worst.items()}


def _weights_digest() -> str:
    import hashlib

    return hashlib.sha256(SHIPPED_WEIGHTS.read_bytes()).hexdigest()[:16]
