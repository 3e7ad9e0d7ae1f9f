"""A touch presses until the soft pad conforms: several taxels, each its own point, the object still.

Simulated on the UR5 (slow). The numbers over all test objects and the planners' actions are
in ``benchmarks/bench_actions.py``; these are the cases the issue names.
"""

import numpy as np
import pytest

pytest.importorskip("pydrake")

from actor_drake import objects  # noqa: E402
from actor_drake.actions.episode import Episode  # noqa: E402
from actor_drake.actions.types import Outcome, TouchAction  # noqa: E402
from actor_drake.world.scenario import Scenario  # noqa: E402

pytestmark = pytest.mark.slow


def _episode(name: str, tmp_path) -> Episode:
    mesh, category = objects.load_object(name)
    path = tmp_path / f"{name}.obj"
    mesh.export(path)
    scenario = Scenario()
    scenario.object.mesh, scenario.object.category = str(path), category
    episode = Episode(scenario)
    episode.simulator.AdvanceTo(0.3)  # let the object settle into the table first
    return episode, mesh


def _surface_distance(mesh, points_W):
    import trimesh

    return trimesh.proximity.closest_point(mesh, points_W)[1]


@pytest.mark.parametrize("name, height_m", [("can", 0.06), ("bottle_1", 0.13)], ids=["can wall", "bottle shoulder"])
def test_a_touch_records_several_taxels_and_leaves_the_object_still(tmp_path, name, height_m):
    episode, mesh = _episode(name, tmp_path)
    action = TouchAction(start_W=[-0.11, 0.0, height_m], direction_W=[1, 0, 0], max_travel_m=0.15)
    result = episode.run(action)
    assert result.outcome == Outcome.CONTACT, result.reason
    points, normals = result.contact_points_W, result.contact_normals_W
    assert len(points) >= 4
    # One point per taxel, all on the surface, normals facing the pad.
    assert len(np.unique(np.round(points, 4), axis=0)) == len(points)
    assert _surface_distance(mesh, points).max() < 2e-3
    assert (normals @ -action.direction_W > 0.3).all()
    # The rays of the taxels that touched end at their points.
    np.testing.assert_allclose(np.sort(result.ray_ends_W[result.ray_hit], axis=0), np.sort(points, axis=0))
    assert episode.last_action_peak_displacement_m < 1e-3


def test_the_first_three_touches_of_an_nbt_episode_on_the_can_give_twenty_points(golden_explore):
    """The first three touches of the suite's golden NBT episode on the can (seed 0, simulated
    once: conftest's golden_explore), after its top probe (a pinch). NBT's choices do not
    depend on the budget, so they are the touches, and the points, of a short episode at
    that seed."""
    episode = golden_explore({"object": "can", "strategy": "nbt", "actions": 6, "seed": 0})
    executed = [r for r in episode["results"] if r["outcome"] != Outcome.REJECTED.value]
    assert executed[0]["action"]["kind"] == "pinch"  # the top probe
    touches = [r for r in executed if r["action"]["kind"] == "touch"][:3]
    assert len(touches) == 3 and sum(r["num_points"] for r in touches) >= 20
    assert episode["num_tactile_points"] == sum(r["num_points"] for r in episode["results"])  # the cloud: all points
