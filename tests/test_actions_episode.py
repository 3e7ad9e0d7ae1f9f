"""Tactile actions simulated on the UR5: touches, a miss, a pinch, a rejection, determinism."""

import numpy as np
import pytest

pytest.importorskip("pydrake")
import trimesh  # noqa: E402

from actor_drake.actions.episode import Episode  # noqa: E402
from actor_drake.actions.types import Outcome, PinchAction, TouchAction  # noqa: E402
from actor_drake.world.scenario import ObjectSettings, Scenario  # noqa: E402

pytestmark = pytest.mark.slow

RADIUS_M, HEIGHT_M = 0.035, 0.12
TOUCHES = [
    TouchAction(start_W=[-0.09, 0.0, 0.10], direction_W=[1, 0, 0], max_travel_m=0.1),
    TouchAction(start_W=[0.0, 0.09, 0.095], direction_W=[0, -1, 0], max_travel_m=0.1),
    TouchAction(start_W=[0.065, -0.065, 0.10], direction_W=[-1, 1, 0], max_travel_m=0.1),
]
PAST = TouchAction(start_W=[-0.09, 0.12, 0.10], direction_W=[1, 0, 0], max_travel_m=0.1)
PINCH = PinchAction(start_W=[0.0, 0.0, 0.2], yaw_rad=0.5, depth_m=0.1)
UNREACHABLE = TouchAction(start_W=[0.8, 0.6, 0.1], direction_W=[1, 0, 0])


def cylinder_scenario(tmp_path_factory) -> Scenario:
    mesh = trimesh.creation.cylinder(radius=RADIUS_M, height=HEIGHT_M, sections=64)
    mesh.apply_translation([0, 0, HEIGHT_M / 2])
    path = tmp_path_factory.mktemp("cylinder") / "cylinder.obj"
    mesh.export(path)
    return Scenario(object=ObjectSettings(mesh=str(path), category="can"))


def surface_distance(points: np.ndarray) -> np.ndarray:
    """Distance of points to the cylinder's surface (side or top)."""
    radial = np.abs(np.linalg.norm(points[:, :2], axis=1) - RADIUS_M)
    top = np.abs(points[:, 2] - HEIGHT_M) + np.maximum(np.linalg.norm(points[:, :2], axis=1) - RADIUS_M, 0)
    return np.minimum(radial, top)


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    return cylinder_scenario(tmp_path_factory)


@pytest.fixture(scope="module")
def episode(scenario):
    episode = Episode(scenario)
    results = {"touches": [episode.run(a) for a in TOUCHES], "past": episode.run(PAST),
               "past_again": episode.run(PAST),
               "pinch": episode.run(PINCH), "unreachable": episode.run(UNREACHABLE)}
    results["displacement_m"] = episode.object_displacement_m()
    # A transit that can never end (forced here): the executor aborts it after its time limit.
    sequencer = episode.executor.sequencer
    sequencer._after_transit = lambda state, inputs: state
    results["stalled"] = episode.run(TOUCHES[0])
    del sequencer._after_transit
    results["after_stall"] = episode.run(TOUCHES[1])
    return episode, results


def test_touches_find_the_surface_from_every_side(episode):
    _, results = episode
    for action, result in zip(TOUCHES, results["touches"]):
        assert result.outcome == Outcome.CONTACT, result.reason
        points, normals = result.contact_points_W, result.contact_normals_W
        assert len(points) >= 1
        assert surface_distance(points).max() < 3e-3
        # The touch met the side it was aimed at, and the normals point back at the pad.
        outward = -action.direction_W
        mean_normal = normals.mean(axis=0) / np.linalg.norm(normals.mean(axis=0))
        assert mean_normal @ outward > 0.5
        # The 3x3 leading pad's rays end where it stopped, with a hit where it touched.
        assert result.ray_origins_W.shape == (9, 3) and result.ray_hit.any()
        swept = (result.ray_ends_W - result.ray_origins_W) @ action.direction_W
        assert np.all(swept > 0.01)
        assert 0 < result.sim_duration_s < 10 and result.wall_duration_s > 0


def test_a_touch_past_the_object_is_a_miss(episode):
    _, results = episode
    result = results["past"]
    assert result.outcome == Outcome.MISS and len(result.contact_points_W) == 0
    assert not result.ray_hit.any()
    swept = (result.ray_ends_W - result.ray_origins_W) @ PAST.direction_W
    np.testing.assert_allclose(swept, PAST.max_travel_m, atol=3e-3)


def test_a_pinch_finds_two_antipodal_point_sets(episode):
    _, results = episode
    result = results["pinch"]
    assert result.outcome == Outcome.CONTACT, result.reason
    axis = np.array([np.cos(PINCH.yaw_rad), np.sin(PINCH.yaw_rad), 0.0])
    side = result.contact_points_W @ axis
    left, right = result.contact_points_W[side > 0], result.contact_points_W[side < 0]
    # Both soft inner pads conform: each records its full patch, one point per taxel that
    # touched (two of its four 6.5 mm columns at least), and every such taxel's ray hits.
    assert len(left) >= 8 and len(right) >= 8
    assert result.ray_hit.sum() == len(result.contact_points_W)
    assert surface_distance(result.contact_points_W).max() < 3e-3
    # Opposite each other across the closing axis, normals facing apart.
    span = (left.mean(axis=0) - right.mean(axis=0)) @ axis
    assert span == pytest.approx(2 * RADIUS_M, abs=4e-3)
    normals = result.contact_normals_W
    assert normals[side > 0].mean(axis=0) @ axis > 0.8 and normals[side < 0].mean(axis=0) @ axis < -0.8
    # Tip rays for the descent (2 x 6) and inner-pad rays for the closing (2 x 16).
    assert result.ray_origins_W.shape == (44, 3)


def test_an_action_equal_to_the_previous_one_runs_again(episode):
    _, results = episode
    first, again = results["past"], results["past_again"]
    assert again.action.action_id == first.action.action_id + 1
    assert again.outcome == Outcome.MISS and again.sim_duration_s > 0.5
    np.testing.assert_allclose(again.ray_ends_W, first.ray_ends_W, atol=3e-3)


def test_a_stalled_phase_is_aborted_and_the_episode_goes_on(episode):
    _, results = episode
    stalled = results["stalled"]
    assert stalled.outcome == Outcome.REJECTED
    assert "transit phase did not end" in stalled.reason
    assert stalled.sim_duration_s < 10.0
    after = results["after_stall"]
    assert after.outcome == Outcome.CONTACT, after.reason


def test_unreachable_action_is_rejected_with_a_reason(episode):
    _, results = episode
    result = results["unreachable"]
    assert result.outcome == Outcome.REJECTED and "unreachable" in result.reason
    assert result.sim_duration_s == 0.0


def test_the_object_stays_put(episode):
    _, results = episode
    assert results["displacement_m"] < 2e-3


def test_the_same_actions_give_the_same_points(episode, scenario):
    _, results = episode
    again = Episode(scenario).run(TOUCHES[0])
    np.testing.assert_allclose(again.contact_points_W, results["touches"][0].contact_points_W, atol=1e-9)
    np.testing.assert_allclose(again.ray_ends_W, results["touches"][0].ray_ends_W, atol=1e-9)


def test_the_action_stack_is_one_sub_diagram_with_exported_ports(episode, scenario):
    episode, _ = episode
    stack = episode.diagram
    assert stack.get_name() == "action_stack" and stack is episode.stack.diagram
    assert [stack.get_input_port(i).get_name() for i in range(stack.num_input_ports())] == ["action"]
    assert [stack.get_output_port(i).get_name() for i in range(stack.num_output_ports())] == [
        "action_result", "status", "tactile_frame", "body_poses"]
    assert scenario.robot == "rig" and not scenario.ur5.initial_q_rad  # the caller's scenario is untouched
    assert set(episode.stack.derived) == {"robot", "ur5.initial_q_rad"}  # what the stack set in its copy
    assert episode.world.scenario.robot == "ur5"
