"""Actions that the planners propose are executable: on a test object, most run and touch it."""

import numpy as np
import pytest

from actor_drake import objects
from actor_drake.actions.episode import Episode
from actor_drake.actions.types import Outcome, TouchAction
from actor_drake.planning.planner import PlannerConfig, make_planner
from actor_drake.world.scenario import Scenario

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def bottle_scenario(tmp_path_factory):
    mesh, category = objects.load_object("bottle_1")
    path = tmp_path_factory.mktemp("objects") / "bottle_1.obj"
    mesh.export(path)
    scenario = Scenario()
    scenario.object.mesh = str(path)
    scenario.object.category = category
    return scenario


@pytest.mark.parametrize("strategy, n", [("nbt", 4), ("uniform", 3)])
def test_planned_actions_are_executed_and_touch_the_object(bottle_scenario, strategy, n):
    episode = Episode(bottle_scenario)
    box = episode.obstacle
    planner = make_planner(PlannerConfig(strategy=strategy, seed=3, grid_height_m=round(box.upper[2] + 0.03, 3)),
                           (box.lower[:2], box.upper[:2]))
    rng = np.random.default_rng(3)
    outcomes = []
    for _ in range(n):
        action = planner.next_action(rng)
        before = episode.object_position_W()
        result = episode.run(action)
        planner.update(result)
        outcomes.append(result.outcome)
        assert result.outcome != Outcome.REJECTED, result.reason
        if isinstance(action, TouchAction):
            assert np.linalg.norm(episode.object_position_W() - before) < 0.002
    assert outcomes.count(Outcome.CONTACT) >= n - 1
