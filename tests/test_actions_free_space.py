"""Free space without the contact solver (actions.free_space): the commanded speeds it
bounds the robot's motion by, and on the UR5 a touch whose transit and retreat are driven
kinematically and whose object is held still while the robot is away gives the full
physics' result, with the object free whenever a pad touches it."""

import numpy as np
import pytest

from actor_drake.actions.motion import CartesianPath, GripperPose, MotionConfig

CONFIG = MotionConfig()


def test_peak_speeds_are_those_of_the_segments_running_in_the_window():
    start = GripperPose([0.0, 0.0, 0.3])
    path = CartesianPath.through(start, [(start.moved([0.1, 0.0, 0.0]), 0.25),
                                         (start.moved([0.1, 0.0, -0.05], yaw_rad=1.0), 0.05)], CONFIG, t0_s=1.0)
    fast_end = 1.0 + 0.1 / 0.25
    assert path.peak_speeds(0.0, 0.9) == (0.0, 0.0)  # before the path: holding
    assert path.peak_speeds(1.1, 1.2) == pytest.approx((0.25, 0.0))
    slow_duration = path.segments[1].duration_s
    linear, angular = path.peak_speeds(fast_end + 0.1, fast_end + 0.2)
    assert linear == pytest.approx(0.05 / slow_duration) and angular == pytest.approx(1.0 / slow_duration)
    assert path.peak_speeds(fast_end - 0.01, fast_end + 0.01)[0] == pytest.approx(0.25)
    assert path.peak_speeds(path.end_time_s + 0.1, path.end_time_s + 1.0) == (0.0, 0.0)


@pytest.mark.slow
def test_a_touch_through_free_space_matches_the_full_physics(monkeypatch):
    pytest.importorskip("pydrake")
    from actor_drake.actions.episode import Episode, EpisodeConfig
    from actor_drake.actions.free_space import FreeSpaceConfig, FreeSpaceShortcut
    from actor_drake.actions.types import Outcome, TouchAction
    from actor_drake.pipeline.explore import scenario_for
    from actor_drake.pipeline.results import ExploreConfig

    touch = TouchAction(start_W=[0.0, -0.09, 0.05], direction_W=[0, 1, 0], max_travel_m=0.1)
    scenario = scenario_for(ExploreConfig(object="can"))
    full = Episode(scenario, EpisodeConfig(free_space=FreeSpaceConfig(enabled=False))).run(touch)

    touching_while_held = []
    advance = FreeSpaceShortcut.advance

    def checked(self, simulator, duration_s):
        advance(self, simulator, duration_s)
        frame = self._stack.world.sensor.GetOutputPort("tactile_frame").Eval(
            self._stack.world.sensor.GetMyContextFromRoot(simulator.get_context()))
        touching_while_held.append(frame.in_contact and self._hold is not None)

    monkeypatch.setattr(FreeSpaceShortcut, "advance", checked)
    episode = Episode(scenario)
    fast = episode.run(touch)
    free_space = episode.stack.free_space
    assert full.outcome == fast.outcome == Outcome.CONTACT
    assert fast.sim_duration_s == pytest.approx(full.sim_duration_s, abs=0.01)  # the real robot's time
    np.testing.assert_allclose(fast.contact_points_W, full.contact_points_W, atol=1e-4)
    np.testing.assert_allclose(fast.ray_ends_W, full.ray_ends_W, atol=1e-4)
    # Most of the transit and the retreat went kinematically; the object was held still at
    # times, but never while a pad touched it.
    assert free_space.skipped_s > 0.5 * fast.sim_duration_s
    assert not any(touching_while_held) and len(touching_while_held) > 10
    assert episode.object_displacement_m() < 1e-3
