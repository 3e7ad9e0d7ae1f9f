from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("pydrake")

from pydrake.common.value import AbstractValue  # noqa: E402
from pydrake.systems.analysis import Simulator  # noqa: E402
from pydrake.systems.framework import DiagramBuilder  # noqa: E402
from pydrake.systems.primitives import ConstantValueSource  # noqa: E402

from actor_drake.actions.types import TouchAction, stamped  # noqa: E402
from actor_drake.planning.occupancy import OccupancyGrid, make_grid  # noqa: E402
from actor_drake.planning.planner import PlannerConfig, make_planner  # noqa: E402
from actor_drake.planning.system import NbtPlanner  # noqa: E402
from actor_drake.planning.visualization import OccupancyGridVisualizer, draw_occupancy_grid, occupancy_colors  # noqa: E402
from actor_drake.planning.voxel_world import VoxelWorld  # noqa: E402

BOX = [[-0.04, -0.04], [0.04, 0.04]]


def _result_for(action):
    world = make_grid(BOX)
    return VoxelWorld.cylinder(world.geometry, radius_m=0.035, height_m=0.12).execute(action)


def test_ports_are_declared_by_name():
    system = NbtPlanner(PlannerConfig(), BOX)
    assert system.GetInputPort("action_result").get_name() == "action_result"
    for name in ("next_action", "occupancy", "num_decisions"):
        assert system.GetOutputPort(name).get_name() == name


def test_first_action_comes_from_initialization_and_matches_the_pure_planner():
    config = PlannerConfig(strategy="nbt", seed=4)
    system = NbtPlanner(config, BOX)
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    system.GetInputPort("action_result").FixValue(context, AbstractValue.Make(None))
    simulator.Initialize()
    action = system.GetOutputPort("next_action").Eval(context)
    expected = make_planner(config, BOX).next_action(np.random.default_rng(4))
    assert action.kind == "pinch" and action.to_dict() == stamped(expected, 1).to_dict()  # the top probe
    assert action.action_id == 1
    assert system.GetOutputPort("num_decisions").Eval(context)[0] == 1
    simulator.AdvanceTo(0.1)  # no result yet: nothing changes
    assert system.GetOutputPort("num_decisions").Eval(context)[0] == 1


def test_each_result_is_consumed_once_and_updates_the_grid():
    config = PlannerConfig(strategy="random", seed=2)
    system = NbtPlanner(config, BOX, update_period_s=0.01)
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    port = system.GetInputPort("action_result")
    port.FixValue(context, AbstractValue.Make(None))
    simulator.Initialize()
    first = system.GetOutputPort("next_action").Eval(context)
    result = _result_for(first)
    port.FixValue(context, AbstractValue.Make(result))
    simulator.AdvanceTo(0.2)  # twenty periodic updates see the same result
    assert system.GetOutputPort("num_decisions").Eval(context)[0] == 2

    reference = make_planner(config, BOX)
    rng = np.random.default_rng(2)
    reference.next_action(rng)
    reference.update(result)
    second = system.GetOutputPort("next_action").Eval(context)
    assert second.to_dict() == stamped(reference.next_action(rng), 2).to_dict()
    grid = system.GetOutputPort("occupancy").Eval(context)
    assert isinstance(grid, OccupancyGrid)
    np.testing.assert_array_equal(grid.log_odds, reference.grid.log_odds)
    assert grid.entropy_bits() < grid.num_cells

    port.FixValue(context, AbstractValue.Make(_result_for(second)))  # a new result
    simulator.AdvanceTo(0.3)
    assert system.GetOutputPort("num_decisions").Eval(context)[0] == 3


def test_a_result_equal_by_value_to_the_last_is_consumed_when_its_decision_is_new():
    """Results are recognised by the action_id they echo, not by value."""
    system = NbtPlanner(PlannerConfig(strategy="uniform"), BOX, update_period_s=0.01)
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    port = system.GetInputPort("action_result")
    port.FixValue(context, AbstractValue.Make(None))
    simulator.Initialize()
    first = system.GetOutputPort("next_action").Eval(context)
    result = _result_for(first)
    port.FixValue(context, AbstractValue.Make(result))
    simulator.AdvanceTo(0.1)
    assert system.GetOutputPort("num_decisions").Eval(context)[0] == 2
    # The same measurement again, but from decision 2: a new result.
    port.FixValue(context, AbstractValue.Make(replace(result, action=stamped(first, 2))))
    simulator.AdvanceTo(0.2)
    assert system.GetOutputPort("num_decisions").Eval(context)[0] == 3
    assert system.GetOutputPort("next_action").Eval(context).action_id == 3


def test_state_lives_in_the_context():
    system = NbtPlanner(PlannerConfig(strategy="uniform"), BOX)
    builder = DiagramBuilder()
    planner = builder.AddSystem(system)
    source = builder.AddSystem(ConstantValueSource(AbstractValue.Make(None)))
    builder.Connect(source.get_output_port(0), planner.GetInputPort("action_result"))
    diagram = builder.Build()
    contexts = []
    for _ in range(2):
        simulator = Simulator(diagram)
        simulator.Initialize()
        contexts.append(planner.GetMyContextFromRoot(simulator.get_context()))
    a, b = (planner.GetOutputPort("next_action").Eval(c) for c in contexts)
    assert a.to_dict() == b.to_dict()  # two contexts, independent state, same first action
    assert planner.get_state(contexts[0]) is not planner.get_state(contexts[1])


def test_occupancy_colors_run_blue_grey_red():
    colors = occupancy_colors(np.array([0.0, 0.5, 1.0]))
    assert colors[0, 2] > colors[0, 0] and colors[2, 0] > colors[2, 2]
    assert colors[1, 0] == colors[1, 1] == colors[1, 2]


def _meshcat_or_skip():
    from pydrake.geometry import Meshcat

    try:
        return Meshcat()
    except RuntimeError as error:  # no free local port to serve on
        pytest.skip(f"Meshcat could not start a local server: {error}")


def test_draw_occupancy_grid_in_meshcat():
    meshcat = _meshcat_or_skip()
    grid = make_grid(BOX)
    assert draw_occupancy_grid(meshcat, grid) == 0
    assert not meshcat.HasPath("occupancy_grid/observed")
    assert draw_occupancy_grid(meshcat, grid, show_unknown=True) == grid.num_cells
    assert meshcat.HasPath("occupancy_grid/unknown")
    grid.integrate_result(_result_for(TouchAction([-0.07, 0.0, 0.05], [1.0, 0.0, 0.0], max_travel_m=0.14)))
    p = grid.probabilities()
    assert draw_occupancy_grid(meshcat, grid) == np.count_nonzero(p != 0.5)
    assert meshcat.HasPath("occupancy_grid/observed") and not meshcat.HasPath("occupancy_grid/unknown")
    occupied, unknown = np.count_nonzero(p > 0.5), np.count_nonzero(p == 0.5)
    assert draw_occupancy_grid(meshcat, grid, show_free=False, show_unknown=True) == occupied + unknown
    assert occupied > 0


def test_visualizer_keeps_a_snapshot_per_grid_version():
    meshcat = _meshcat_or_skip()
    builder = DiagramBuilder()
    planner = builder.AddSystem(NbtPlanner(PlannerConfig(strategy="uniform"), BOX))
    visualizer = builder.AddSystem(OccupancyGridVisualizer(meshcat, period_s=0.05, path="/grid"))
    builder.Connect(planner.GetOutputPort("occupancy"), visualizer.GetInputPort("occupancy"))
    builder.ExportInput(planner.GetInputPort("action_result"), "action_result")
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    diagram.GetInputPort("action_result").FixValue(context, AbstractValue.Make(None))
    meshcat.StartRecording(frames_per_second=20)
    simulator.AdvanceTo(0.2)
    assert visualizer.num_snapshots == 1  # the unknown grid, drawn once
    first = planner.GetOutputPort("next_action").Eval(planner.GetMyContextFromRoot(context))
    diagram.GetInputPort("action_result").FixValue(context, AbstractValue.Make(_result_for(first)))
    simulator.AdvanceTo(0.4)
    meshcat.StopRecording()
    assert visualizer.num_snapshots == 2
    assert meshcat.HasPath("/grid/1")
