"""The quasi-static contact mode: the search, a box's faces, a miss, a rejection,
determinism, and agreement with the dynamic mode on a short action list."""

import math

import numpy as np
import pytest

from actor_drake.actions.quasi_static import FingerSchedule, QuasiStaticConfig, first_event, first_sample
from actor_drake.errors import ConfigError

BOX_HALF_M = (0.03, 0.04, 0.05)  # half extents: 60 x 80 x 100 mm, standing on the table


def test_first_event_brackets_the_first_crossing_to_the_tolerance():
    calls = []

    def event(t):
        calls.append(t)
        return t >= 0.3137

    t = first_event(event, 0.0, 1.0, 0.05, 1e-4)
    assert 0.3137 <= t <= 0.3137 + 1e-4
    assert len(calls) < 7 + 12  # a scan to the bracket, then a bisection
    assert first_event(lambda t: False, 0.0, 1.0, 0.05, 1e-4) is None
    # An event past the scan's last step within the interval is found at the end.
    assert first_event(lambda t: t >= 0.999, 0.0, 1.0, 0.3, 1e-4) == pytest.approx(0.999, abs=1e-4)


@pytest.mark.parametrize("first", [None, 0, 1, 2, 7, 8, 9, 23, 24])
def test_first_sample_finds_what_a_look_at_every_sample_finds_and_reads_fewer(first):
    looked = []

    def event(i):
        looked.append(i)
        return first is not None and i >= first

    assert first_sample(event, 25, 8) == first
    every = []
    assert first_sample(lambda i: every.append(i) or (first is not None and i >= first), 25, 1) == first
    assert every == list(range(25 if first is None else first + 1))  # stride 1: each sample in turn
    assert len(set(looked)) <= 9  # strides 1, 2, 4, 8, 8, the last sample, then a bisection
    if first is None:
        assert 24 in looked  # the last sample is always looked at
    assert first_sample(event, 0, 8) is None


def test_first_sample_keeps_the_first_sample_of_a_stride_that_shows_the_event():
    # An event that comes and goes: a stride that lands where it holds is bisected back to
    # the first sample of the stride at which it holds, not past it.
    holds = {5, 6, 7}
    assert first_sample(lambda i: i in holds, 25, 8) == 5
    assert first_sample(lambda i: i in {2}, 25, 8) is None  # skipped by a stride: not seen


def test_finger_schedule_follows_its_steps_at_their_speeds():
    schedule = FingerSchedule(0.07, ((0.05, 0.1), (0.0, 0.02)))
    assert schedule.duration_s == pytest.approx(0.2 + 2.5)
    assert schedule.at(0.0) == pytest.approx(0.07)
    assert schedule.at(0.1) == pytest.approx(0.06)
    assert schedule.at(0.2 + 1.0) == pytest.approx(0.03)
    assert schedule.at(10.0) == pytest.approx(0.0)


def test_config_names_a_bad_setting():
    for bad in (0, 1.5, True):
        with pytest.raises(ConfigError, match="quasi_static.sample_stride_max"):
            QuasiStaticConfig(sample_stride_max=bad)
    with pytest.raises(ConfigError, match="quasi_static.scan_step_m"):
        QuasiStaticConfig(scan_step_m=0.0)
    with pytest.raises(ConfigError, match="tolerance_m must be smaller"):
        QuasiStaticConfig(scan_step_m=1e-3, tolerance_m=2e-3)
    with pytest.raises(ConfigError, match="point_stiffness"):
        QuasiStaticConfig(point_stiffness_n_per_m=math.nan)


pytest.importorskip("pydrake")


def _box_scenario(tmp_path_factory):
    import trimesh

    from actor_drake.world.scenario import ObjectSettings, Scenario

    hx, hy, hz = BOX_HALF_M
    mesh = trimesh.creation.box(extents=[2 * hx, 2 * hy, 2 * hz])
    mesh.apply_translation([0.0, 0.0, hz])
    path = tmp_path_factory.mktemp("box") / "box.obj"
    mesh.export(path)
    return Scenario(object=ObjectSettings(mesh=str(path), category="box"))


@pytest.fixture(scope="module")
def box_scenario(tmp_path_factory):
    return _box_scenario(tmp_path_factory)


def _actions():
    from actor_drake.actions.types import PinchAction, TouchAction

    return {
        "side_x": TouchAction(start_W=[-0.09, 0.0, 0.06], direction_W=[1, 0, 0], max_travel_m=0.1),
        "side_y": TouchAction(start_W=[0.0, 0.10, 0.05], direction_W=[0, -1, 0], max_travel_m=0.1),
        "miss": TouchAction(start_W=[-0.09, 0.13, 0.06], direction_W=[1, 0, 0], max_travel_m=0.1),
        "pinch": PinchAction(start_W=[0.0, 0.0, 0.15], yaw_rad=0.3, depth_m=0.1),
        "unreachable": TouchAction(start_W=[0.8, 0.6, 0.1], direction_W=[1, 0, 0]),
    }


def _run(scenario, contact: str):
    from actor_drake.actions.episode import Episode, EpisodeConfig

    episode = Episode(scenario, EpisodeConfig(contact=contact))
    return {name: episode.run(action) for name, action in _actions().items()}


@pytest.fixture(scope="module")
def quasi_static(box_scenario):
    return _run(box_scenario, "quasi_static")


@pytest.mark.slow
def test_a_touch_on_a_box_gives_points_on_the_face_it_meets(quasi_static):
    from actor_drake.actions.types import Outcome

    hx, hy, _ = BOX_HALF_M
    for name, axis, face in (("side_x", 0, -hx), ("side_y", 1, hy)):
        result = quasi_static[name]
        assert result.outcome == Outcome.CONTACT, result.reason
        points, normals = result.contact_points_W, result.contact_normals_W
        assert len(points) >= 4  # the soft pad pressed on a flat face: several taxels
        np.testing.assert_allclose(points[:, axis], face, atol=5e-4)
        expected = np.zeros(3)
        expected[axis] = np.sign(face)
        assert np.all(normals @ expected > 0.95)
        assert not result.blocked
        # The robot time it would have taken: a transit, the line, the press, the retreat.
        assert 1.0 < result.sim_duration_s < 10.0
        assert result.ray_origins_W.shape == (9, 3) and result.ray_hit.any()


@pytest.mark.slow
def test_a_pinch_closes_on_both_faces(quasi_static):
    from actor_drake.actions.types import Outcome

    hx = BOX_HALF_M[0]
    result = quasi_static["pinch"]
    assert result.outcome == Outcome.CONTACT, result.reason
    x = result.contact_points_W[:, 0]
    # Both inner pads on the two x faces (the top met by the tips, if at all, is z = 0.1).
    side = np.abs(np.abs(x) - hx) < 5e-4
    assert (x[side] > 0).any() and (x[side] < 0).any()


@pytest.mark.slow
def test_a_miss_is_a_miss_and_an_unreachable_pose_is_rejected(quasi_static):
    from actor_drake.actions.types import Outcome

    miss = quasi_static["miss"]
    assert miss.outcome == Outcome.MISS and len(miss.contact_points_W) == 0
    assert not miss.ray_hit.any() and len(miss.ray_origins_W) == 9
    rejected = quasi_static["unreachable"]
    assert rejected.outcome == Outcome.REJECTED and rejected.reason.startswith("unreachable")
    assert rejected.sim_duration_s == 0.0


@pytest.mark.slow
def test_the_strided_look_for_a_force_finds_what_every_sample_finds(box_scenario, quasi_static):
    from actor_drake.actions.episode import Episode, EpisodeConfig

    episode = Episode(box_scenario, EpisodeConfig(contact="quasi_static",
                                                  quasi_static=QuasiStaticConfig(sample_stride_max=1)))
    for name, action in _actions().items():
        every = episode.run(action)
        # The replay's keyframes run forward in time and end at the action's end.
        times = episode.executor.get_state(episode.simulator.get_context()).times_s
        assert np.all(np.diff(times) >= 0), name
        assert every.outcome == quasi_static[name].outcome, name
        np.testing.assert_array_equal(every.contact_points_W, quasi_static[name].contact_points_W)
        assert every.sim_duration_s == quasi_static[name].sim_duration_s


@pytest.mark.slow
def test_the_same_actions_give_the_same_points(box_scenario, quasi_static):
    again = _run(box_scenario, "quasi_static")
    for name, result in quasi_static.items():
        assert again[name].outcome == result.outcome
        np.testing.assert_array_equal(again[name].contact_points_W, result.contact_points_W)
        assert again[name].sim_duration_s == result.sim_duration_s


@pytest.mark.slow
def test_both_modes_agree_on_a_short_action_list(box_scenario, quasi_static):
    """The agreement the contact-mode benchmark measures on the test objects, here on a box:
    the same outcomes, the points of the contacts within 1 mm (median) and 3 mm (95th
    percentile) of the other mode's, and about the same robot time."""
    from actor_drake.metrics.agreement import agreement_distances

    dynamic = _run(box_scenario, "dynamic")
    distances = []
    for name, result in quasi_static.items():
        other = dynamic[name]
        assert other.outcome == result.outcome, name
        assert other.blocked == result.blocked, name
        if len(result.contact_points_W):
            distances.append(agreement_distances(result.contact_points_W, other.contact_points_W))
        assert abs(other.sim_duration_s - result.sim_duration_s) < 0.1, name
    distances = np.concatenate(distances)
    assert np.median(distances) < 1e-3 and np.percentile(distances, 95) < 3e-3
