"""The trace an evaluated episode leaves for a later analysis: keyed by the simulation's
settings and code only (the end-to-end re-analysis is in test_evaluate_quick)."""

from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("pydrake")

from pydrake.math import RigidTransform  # noqa: E402

from actor_drake.pipeline import episode_trace  # noqa: E402
from actor_drake.pipeline.config import explore_config  # noqa: E402
from actor_drake.pipeline.episode_trace import read_trace, simulation_key, trace_of, write_trace  # noqa: E402
from actor_drake.pipeline.results import ExploreResult  # noqa: E402


def _result(config):
    points = np.random.default_rng(0).normal(size=(30, 3))
    return ExploreResult(config=config, category="can", X_WO=RigidTransform([0.5, 0.0, 0.0]),
                         truth_points_W=points, model_points_O=points, tactile_points_W=points[:10],
                         tactile_normals_W=points[:10], reconstruction_W=points,
                         pose={"method": "tiqf", "instance": {"add": 0.004}, "category": {"adi": 0.01}},
                         metrics={"chamfer": 0.01}, sim_time_s=12.0)


def test_the_key_ignores_the_analysis_settings_and_keeps_the_simulations():
    config = explore_config(object="can")
    analysis = replace(config, html=False, reconstruction=replace(config.reconstruction, weights="other.pt"),
                       estimator=replace(config.estimator, method="icp"))
    assert simulation_key(analysis) == simulation_key(config)
    for simulated in (replace(config, actions=7), replace(config, seed=3),
                      replace(config, planner=replace(config.planner, strategy="random"))):
        assert simulation_key(simulated) != simulation_key(config)


def test_a_trace_is_read_back_only_under_the_settings_it_was_simulated_with(tmp_path):
    config = explore_config(object="can")
    trace = trace_of(_result(config))
    assert trace.reconstruction_W is None and trace.metrics == {}
    # The instance pose (no reconstruction in it) stays; the category pose goes.
    assert trace.pose == {"method": "tiqf", "instance": {"add": 0.004}}
    path = tmp_path / "episode.trace.pickle"
    write_trace(path, config, trace)
    back = read_trace(path, replace(config, reconstruction=replace(config.reconstruction, weights="other.pt")))
    np.testing.assert_array_equal(back.tactile_points_W, trace.tactile_points_W)
    assert back.sim_time_s == 12.0 and back.X_WO.translation()[0] == 0.5
    assert read_trace(path, replace(config, actions=7)) is None
    assert read_trace(tmp_path / "missing.pickle", config) is None
    path.write_bytes(path.read_bytes()[:50])  # cut short
    assert read_trace(path, config) is None


def test_the_simulation_digest_follows_the_simulation_code_not_the_networks(tmp_path, monkeypatch):
    root = tmp_path / "reconstruction"  # a checkout in a folder of that name: its models still count
    package, models = root / "actor_drake", root / "models"
    for relative in ("planning/nbt.py", "reconstruction/inference.py", "pipeline/evaluate.py",
                     "pipeline/explore.py"):
        (package / relative).parent.mkdir(parents=True, exist_ok=True)
        (package / relative).write_text("x = 1\n")
    (models / "reconstruction").mkdir(parents=True)
    (models / "reconstruction" / "actor_net.pt").write_bytes(b"weights")
    (models / "gripper.sdf").write_text("<sdf/>")
    monkeypatch.setattr(episode_trace, "PACKAGE_DIR", package)
    monkeypatch.setattr(episode_trace, "MODELS_DIR", models)

    def digest():
        episode_trace.simulation_digest.cache_clear()
        return episode_trace.simulation_digest()

    try:
        start = digest()
        for outside in ("reconstruction/inference.py", "pipeline/evaluate.py"):
            (package / outside).write_text("x = 2\n")
        (models / "reconstruction" / "actor_net.pt").write_bytes(b"other weights")
        assert digest() == start
        for inside in (package / "planning" / "nbt.py", package / "pipeline" / "explore.py", models / "gripper.sdf"):
            before = inside.read_text()
            inside.write_text(before + " ")
            assert digest() != start, inside
            inside.write_text(before)
            assert digest() == start
    finally:
        episode_trace.simulation_digest.cache_clear()


def test_a_replayed_trace_keeps_its_instance_pose_only_under_the_same_estimator_settings(monkeypatch):
    import actor_drake.pipeline.episode_trace as episode_trace
    import actor_drake.reconstruction.system as system

    config = explore_config(object="can")
    trace = trace_of(_result(config))
    monkeypatch.setattr(system, "reconstruct_cloud", lambda points, settings: np.zeros((0, 3)))
    other_weights = replace(config, reconstruction=replace(config.reconstruction, weights="other.pt"))
    assert episode_trace.replayed_result(trace, other_weights).pose == trace.pose
    other_estimator = replace(config, estimator=replace(config.estimator, method="icp"))
    assert episode_trace.replayed_result(trace, other_estimator).pose is None
