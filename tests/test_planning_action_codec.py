"""Normalised touches and pinches: the planner's candidates survive a round trip through the
numbers an agent outputs, and every number in [-1, 1] decodes into the action space."""

import numpy as np
import pytest

from actor_drake.actions.types import PinchAction, TouchAction
from actor_drake.planning.action_codec import ActionCodec
from actor_drake.planning.action_space import ActionSpaceConfig
from actor_drake.planning.candidate_features import FEATURES_PER_CANDIDATE, view_candidates
from actor_drake.planning.nbt import sample_candidates
from actor_drake.planning.occupancy import BoundingBox2D
from actor_drake.planning.planner import GridTrackingStrategy, PlannerConfig

BOX = BoundingBox2D((-0.0325, -0.0325), (0.0325, 0.0325))
SPACE = ActionSpaceConfig(box_height_m=0.205)
CODEC = ActionCodec(BOX, 0.235, SPACE)


def test_candidates_survive_the_round_trip_through_float32_numbers():
    candidates = sample_candidates(np.random.default_rng(0), BOX, 60, 0.235, SPACE)
    rows = CODEC.encode_candidates(candidates).astype(np.float32)
    assert rows.min() >= -1.0 and rows.max() <= 1.0
    for row, original in zip(rows, candidates):
        decoded = CODEC.decode(int(row[0]), row[1:4], row[4:])
        assert decoded.kind == original.kind
        np.testing.assert_allclose(decoded.start_W, original.start_W, atol=1e-6)
        if isinstance(original, TouchAction):
            np.testing.assert_allclose(decoded.direction_W, original.direction_W, atol=1e-6)
            assert decoded.max_travel_m == pytest.approx(original.max_travel_m, abs=1e-6)
        else:
            assert decoded.yaw_rad == pytest.approx(original.yaw_rad, abs=1e-6)
            assert decoded.depth_m == pytest.approx(original.depth_m, abs=1e-6)
    # The environment's inner action of one candidate says the same.
    inner = CODEC.encode(candidates.action(len(candidates) - 1))
    assert inner["kind"] == 1 and not inner["touch"].any()


@pytest.mark.parametrize("corner", [-1.0, 1.0])
def test_every_number_decodes_inside_the_action_space(corner):
    touch = CODEC.decode_touch([corner, corner, corner])
    radius = np.linalg.norm(touch.start_W[:2] - BOX.center_xy_m)
    assert radius == pytest.approx(CODEC.ring_radius_m)
    assert touch.start_W[2] == pytest.approx(CODEC.touch_heights_m[0 if corner < 0 else 1])
    toward_centre = (BOX.center_xy_m - touch.start_W[:2]) / radius
    assert np.arccos(np.clip(toward_centre @ touch.direction_W[:2], -1, 1)) == pytest.approx(SPACE.touch_jitter_rad)
    pinch = CODEC.decode_pinch([corner] * 4)
    assert isinstance(pinch, PinchAction) and pinch.start_W[2] == pytest.approx(0.235)
    assert CODEC.pinch_depths_m[0] - 1e-9 <= pinch.depth_m <= CODEC.pinch_depths_m[1] + 1e-9
    # Out-of-range numbers are clipped, not extrapolated.
    np.testing.assert_allclose(CODEC.decode_touch([3 * corner] * 3).start_W, touch.start_W)


def test_candidate_features_show_nbts_gain_and_its_mask():
    config = PlannerConfig(grid_height_m=0.235, action_space=SPACE)
    tracker = GridTrackingStrategy(config, BOX)
    candidates = sample_candidates(np.random.default_rng(1), BOX, 30, 0.235, SPACE)
    view = view_candidates(candidates, tracker.grid, CODEC, planner_config=config)
    assert view.features.shape == (30, FEATURES_PER_CANDIDATE) and view.mask.all()
    assert view.features[:, -2].max() == pytest.approx(1.0)  # gain relative to the best
    assert view.nbt_choice() == int(np.argmax(view.gains_bits))
    blocked = [candidates.action(view.nbt_choice())]
    again = view_candidates(candidates, tracker.grid, CODEC, planner_config=config, blocked=blocked)
    assert not again.mask[view.nbt_choice()] and again.nbt_choice() != view.nbt_choice()
