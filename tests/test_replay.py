"""What the explore job adds to its replay: the camera on the object, per-action labels."""

import numpy as np
import pytest

from actor_drake.actions.types import ActionResult, Outcome, TouchAction, stamped
from actor_drake.pipeline.results import ActionRecord


def _record(index, outcome, points, duration_s, end_s, total):
    action = stamped(TouchAction([0.1, 0.0, 0.05], [-1.0, 0.0, 0.0]), index + 1)
    result = ActionResult(action, outcome, contact_points_W=np.zeros((points, 3)),
                          contact_normals_W=np.zeros((points, 3)), sim_duration_s=duration_s)
    return ActionRecord(index=index, result=result, num_points=total, end_time_s=end_s)


RECORDS = [_record(0, Outcome.CONTACT, 5, 2.0, 2.0, 5), _record(1, Outcome.REJECTED, 0, 0.0, 2.02, 5),
           _record(2, Outcome.MISS, 0, 1.5, 3.6, 5)]


def test_labels_name_the_action_as_actions_json_does():
    from actor_drake.pipeline.replay import action_label

    assert action_label(RECORDS[0]) == "action 1  touch  contact  +5 pts (5)"
    assert action_label(RECORDS[1]) == "action 2  touch  rejected"


def test_each_label_shows_from_its_action_start_to_the_next_start():
    from actor_drake.pipeline.replay import action_windows

    windows = action_windows(RECORDS, end_time_s=4.0)
    np.testing.assert_allclose(windows, [(0.0, 2.02), (2.02, 2.1), (2.1, 4.0)])


def test_the_camera_looks_at_the_box_from_a_distance_set_by_its_size():
    from actor_drake.world.visualization import camera_pose_for_box

    small = camera_pose_for_box([-0.03, -0.03, 0.0], [0.03, 0.03, 0.1])
    tall = camera_pose_for_box([-0.05, -0.05, 0.0], [0.05, 0.05, 0.3])
    np.testing.assert_allclose(small[1], [0.0, 0.0, 0.05])
    assert np.linalg.norm(tall[0] - tall[1]) > np.linalg.norm(small[0] - small[1])
    camera, target = small
    assert camera[2] > target[2] and camera[0] > 0 > camera[1]  # from above, front right (the UR5 is at -x)


def test_labels_are_drawn_in_the_actions_layer():
    pytest.importorskip("pydrake")
    from pydrake.geometry import Meshcat

    from actor_drake.pipeline.replay import draw_action_labels

    meshcat = Meshcat()
    assert draw_action_labels(meshcat, RECORDS, [-0.03, -0.03, 0.0], [0.03, 0.03, 0.1], 4.0) == 3
    assert meshcat.HasPath("actions/action_001") and meshcat.HasPath("actions/action_003")
