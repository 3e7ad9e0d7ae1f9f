"""The soak's episode draws and its failure classes (issue 47): refused before the
simulation, no action executed, stalled (the wall-time alarm, whatever error it left),
another exception; and its one-line summary (episodes, failures by class, data kept)."""

import time

import pytest

pytest.importorskip("pydrake")

from benchmarks import bench_soak  # noqa: E402
from benchmarks.bench_soak import SoakSettings, failure_classes, plan, run_one, summary_line  # noqa: E402


def test_episodes_draw_their_settings_and_placement_reproducibly():
    settings = SoakSettings(episodes=12, actions=3)
    episodes = plan(settings)
    assert episodes == plan(settings)
    assert {e["pose_method"] for e in episodes} == {"tiqf", "icp", "sparse-icp"}
    assert {e["reconstruction"] for e in episodes} == {"actor", "gpis"}
    for e in episodes:
        assert 1 <= e["reconstruct_from_action"] <= 3 and 0.0 <= e["yaw_deg"] < 360.0
        assert (e["position_m"][0] ** 2 + e["position_m"][1] ** 2) ** 0.5 <= bench_soak.PLACEMENT_RADIUS_M + 1e-9
        assert (e["canonical_aspect"] is None) == (e["reconstruction"] == "gpis")


def _item(**changes):
    return {**plan(SoakSettings(episodes=1, actions=2))[0], "object": "can", "strategy": "uniform",
            "reconstruction": "gpis", "canonical_aspect": None, **changes}


def test_an_object_out_of_reach_is_a_refused_episode_not_an_exception():
    record = run_one(_item(position_m=[0.0, 0.9, 0.0]), SoakSettings(episodes=1, actions=2))
    assert "out of the arm's reach" in record["refused"] and not record["exception"]
    assert failure_classes(record) == ["refused"] and record["attempts"] == 0


def test_an_episode_whose_every_attempt_is_rejected_is_a_no_action_episode(monkeypatch):
    import actor_drake.actions.sequencer as sequencer
    from actor_drake.actions.motion import MotionRejected

    def refuse(*args, **kwargs):
        raise MotionRejected("unreachable: stand-in")

    monkeypatch.setattr(sequencer, "plan_action", refuse)
    record = run_one(_item(), SoakSettings(episodes=1, actions=2))
    assert record["no_action"].startswith("no action was executed: all 6 attempts were rejected")
    assert failure_classes(record) == ["no_action"]


def test_the_wall_alarm_is_a_stall_even_when_it_surfaces_as_another_error(monkeypatch):
    """An alarm landing inside a Drake call comes back as pybind11's TypeError."""
    import actor_drake.pipeline.explore as explore

    def slow(*args, **kwargs):
        try:
            time.sleep(5.0)
        except bench_soak.EpisodeTimeout:
            raise TypeError("SetFromVector(): incompatible function arguments") from None

    monkeypatch.setattr(explore, "run_explore", slow)
    record = run_one(_item(), SoakSettings(episodes=1, actions=2, timeout_s=0.2))
    assert record["stall"].startswith("no result after 0 s of wall time (TypeError: SetFromVector()")
    assert failure_classes(record) == ["stall"]


def test_the_summary_line_counts_failures_by_class_and_the_data_kept():
    def record(index, **values):
        base = {"index": index, "max_displacement_mm": 0.1, "non_finite": [], "exception": "", "stall": "",
                "refused": "", "no_action": "", "kept": {}}
        return {**base, **values}

    records = [record(0, kept={"actions": 3, "tactile_points": 40, "reconstruction": True, "pose_estimates": 2}),
               record(1, kept={"actions": 2, "tactile_points": 11, "reconstruction": False, "pose_estimates": 1},
                      max_displacement_mm=7.0),
               record(2, refused="the object is out of the arm's reach"), record(3, no_action="no action was executed"),
               record(4, exception="ValueError: x", non_finite=["pose.instance.adi"]), record(0, repeat_of=0)]
    assert summary_line(records, SoakSettings(episodes=6)) == (
        "soak: 5 of 6 episodes, 1 clean; failures by class: refused 1, no-action 1, stall 0, exception 1, "
        "non-finite 1, moved 1; data kept: 5 actions, 51 tactile points, 1 reconstructions, 3 pose estimates")
