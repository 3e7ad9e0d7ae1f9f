"""Episodes that cannot do anything (issue 47): an object out of the arm's reach or too
tall for the gripper to pass over is refused before anything is simulated, and an episode
whose every attempt is rejected is a failure that says why, in explore and evaluate."""

import json

import numpy as np
import pytest
import trimesh

pytest.importorskip("pydrake")

from actor_drake.cli import main  # noqa: E402
from actor_drake.errors import ConfigError  # noqa: E402
from actor_drake.pipeline.reach import ArmReach, ReachCheck, check_reachable, reach_problem  # noqa: E402


def one_line_error(capsys, argv, needle):
    assert main([str(a) for a in argv]) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if "Meshcat listening" not in line]
    assert len(err) == 1 and needle in err[0] and "Traceback" not in err[0], err
    return err[0]


def cylinder_within(radius_m: float, height_m: float):
    """``reachable`` of an idealised arm: within ``radius_m`` of the origin, up to ``height_m``."""
    return lambda p: bool(np.hypot(p[0], p[1]) <= radius_m and p[2] <= height_m)


def test_reach_problem_names_the_corner_out_of_reach_and_the_height_too_tall():
    reach = cylinder_within(0.3, 0.4)
    assert reach_problem([-0.05, -0.05, 0.0], [0.05, 0.05, 0.2], reach) is None
    far = reach_problem([0.25, -0.05, 0.0], [0.35, 0.05, 0.2], reach)
    assert far.startswith("the object is out of the arm's reach: its bounding box's corner at (0.35, -0.05) m")
    tall = reach_problem([-0.05, -0.05, 0.0], [0.05, 0.05, 1.0], reach, ReachCheck(height_tolerance_m=0.001))
    assert tall.startswith("the object is too tall for the gripper to pass over: its top is 1.00 m above the table, "
                           "a pass over it needs the fingertips at 1.02 m, and the arm reaches 0.40 m")
    assert "objects up to about 0.38 m tall" in tall
    # a pass over a box just under the arm's height is still possible
    assert reach_problem([-0.05, -0.05, 0.0], [0.05, 0.05, 0.379], reach) is None


def test_the_ur5_reaches_every_test_object_and_the_shipped_scenario():
    from actor_drake.objects import TEST_OBJECTS
    from actor_drake.pipeline.config import explore_config
    from actor_drake.pipeline.explore import scenario_for
    from actor_drake.pipeline.scenario import load_actor_scenario

    reach = ArmReach()
    for name in sorted(TEST_OBJECTS):
        check_reachable(scenario_for(explore_config(object=name)), reachable=reach)
    check_reachable(load_actor_scenario("diagrams/actor_bottle.yaml").world, reachable=reach)
    assert reach(np.array([0.0, 0.0, 0.5])) and not reach(np.array([0.0, 0.0, 0.6]))


def test_explore_refuses_an_object_out_of_reach_before_building_anything(tmp_path, capsys, monkeypatch):
    import actor_drake.pipeline.diagram as diagram

    def no_build(*args, **kwargs):
        raise AssertionError("explore must not build the diagram for an object out of reach")

    monkeypatch.setattr(diagram, "build_for_explore", no_build)
    scenario = tmp_path / "far.yaml"
    scenario.write_text("world:\n  object: {name: can, position_m: [0.6, 0.0, 0.0]}\nexplore: {actions: 2}\n")
    line = one_line_error(capsys, ["explore", "--scenario", scenario, "--out", tmp_path / "run"],
                          "the object is out of the arm's reach: its bounding box's corner at (0.57, -0.03) m")
    assert "the arm's base is at (-0.40, 0.00) m" in line
    assert not (tmp_path / "run").exists()


def test_explore_refuses_a_mesh_too_tall_to_pass_over(tmp_path, capsys, monkeypatch):
    import actor_drake.pipeline.diagram as diagram

    monkeypatch.setattr(diagram, "build_for_explore", lambda *a, **k: pytest.fail("built the diagram"))
    mesh = trimesh.creation.cylinder(radius=0.04, height=1.0, sections=32)
    mesh.apply_translation([0.0, 0.0, 0.5])
    mesh.export(tmp_path / "pole.obj")
    one_line_error(capsys, ["explore", "--object", tmp_path / "pole.obj", "--category", "bottle", "--out",
                            tmp_path / "run"],
                   "the object is too tall for the gripper to pass over: its top is 1.00 m above the table")
    assert not (tmp_path / "run").exists()


def _reject_everything(monkeypatch):
    """Every action's plan is refused, as an object that the pre-check lets through but no
    motion reaches would have it (in both contact modes: each plans with plan_action)."""
    import actor_drake.actions.quasi_static as quasi_static
    import actor_drake.actions.sequencer as sequencer
    from actor_drake.actions.motion import MotionRejected

    def refuse(*args, **kwargs):
        raise MotionRejected("no collision-free transit: the vertical approach to the start passes through "
                             "the object's bounding box")

    monkeypatch.setattr(sequencer, "plan_action", refuse)
    monkeypatch.setattr(quasi_static, "plan_action", refuse)


def test_an_episode_that_executes_no_action_fails_and_says_why(tmp_path, capsys, monkeypatch):
    _reject_everything(monkeypatch)
    out = tmp_path / "run"
    line = one_line_error(capsys, ["explore", "--object", "can", "--strategy", "uniform", "--actions", "2",
                                   "--no-html", "--out", out],
                          "no action was executed: all 6 attempts were rejected (6 of them: no collision-free transit")
    assert f"the attempts are in {out}/actions.json" in line
    attempts = json.loads((out / "actions.json").read_text())["actions"]
    assert len(attempts) == 6 and {a["outcome"] for a in attempts} == {"rejected"}
    assert not (out / "metrics.json").exists() and not (out / "reconstruction.ply").exists()


def test_evaluate_reports_an_episode_without_actions_as_failed_with_the_reason(monkeypatch):
    from actor_drake.pipeline.evaluate import evaluation_config, format_outcome, run_evaluation

    _reject_everything(monkeypatch)
    config = evaluation_config(objects=("can",), seeds=1, strategies=("nbt",), actions=4, pose_point_counts=(20,),
                               pose_trials=1, pose_methods=("tiqf",), workers=1)
    lines = []
    evaluation = run_evaluation(config, progress=lines.append)
    (failed,) = evaluation.failures
    assert failed["error"].startswith("EpisodeError: no action was executed: all 12 attempts were rejected "
                                      "(12 of them: no collision-free transit")
    assert "FAILED" in lines[-1] and "no action was executed" in lines[-1]
    assert format_outcome(evaluation.outcomes[0]) in lines[-1]


def test_check_reachable_raises_a_config_error():
    from actor_drake.world.scenario import Scenario

    scenario = Scenario()
    scenario.object.name = "can"
    scenario.object.position_m = [0.0, 0.9, 0.0]
    with pytest.raises(ConfigError, match="out of the arm's reach"):
        check_reachable(scenario)
