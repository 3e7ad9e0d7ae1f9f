"""TactileSensor and TaxelPublisher as systems alone, with fixed inputs."""

from pathlib import Path

import numpy as np
import pytest
from pydrake.geometry import GeometryId
from pydrake.math import RigidTransform
from pydrake.multibody.plant import ContactResults

from actor_drake.tactile.layout import DEFAULT_GRIPPER, FINGERS, PADS
from actor_drake.tactile.sensor import PadSpec, TactileSensor, TactileSensorConfig

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"
PORTS = ("taxel_forces", "taxel_signal", "contact", "contact_points_W", "contact_normals_W")


def _pads():
    frames = DEFAULT_GRIPPER.pad_frames_G(0.0)
    return [PadSpec(finger, pad, body_index=1 + f, X_BP=RigidTransform(frames[(finger, pad.name)]),
                    geometry_id=GeometryId.get_new_id())
            for f, finger in enumerate(FINGERS) for pad in PADS]


def test_ports_are_declared_up_front_with_their_sizes():
    sensor = TactileSensor(_pads())
    n = 2 * (16 + 9 + 6)
    assert sensor.num_input_ports() == 2
    assert {sensor.get_input_port(i).get_name() for i in range(2)} == {"contact_results", "body_poses"}
    sizes = {name: sensor.GetOutputPort(name).size() for name in PORTS}
    assert sizes == {"taxel_forces": 3 * n, "taxel_signal": n, "contact": n,
                     "contact_points_W": 3 * n, "contact_normals_W": 3 * n}
    assert sensor.HasOutputPort("tactile_frame")
    assert sensor.GetUniquePeriodicDiscreteUpdateAttribute().period_sec() == pytest.approx(0.01)


def test_no_contacts_read_as_rest():
    sensor = TactileSensor(_pads(), TactileSensorConfig(update_rate_hz=50.0))
    context = sensor.CreateDefaultContext()
    sensor.GetInputPort("contact_results").FixValue(context, ContactResults())
    sensor.GetInputPort("body_poses").FixValue(context, [RigidTransform()] * 3)
    state = sensor.EvalUniquePeriodicDiscreteUpdate(context)
    context.SetDiscreteState(state.get_vector().get_value())
    np.testing.assert_array_equal(sensor.GetOutputPort("taxel_signal").Eval(context), 1.0)
    for name in ("taxel_forces", "contact", "contact_points_W", "contact_normals_W"):
        assert not sensor.GetOutputPort(name).Eval(context).any(), name
    frame = sensor.GetOutputPort("tactile_frame").Eval(context)
    assert frame.pad_keys[0] == ("left", "inner") and not frame.in_contact


def test_standalone_sensor_on_a_simulated_contact_matches_the_one_in_the_diagram():
    """Feed a fresh sensor the plant's contact results and poses from a pressed pad."""
    from pydrake.systems.analysis import Simulator

    from actor_drake.world.scenario import load_scenario
    from actor_drake.world.simulation import build_simulation, read_tactile

    scenario = load_scenario(DIAGRAMS / "press_pad.yaml")
    diagram, world = build_simulation(scenario)
    simulator = Simulator(diagram)
    simulator.Initialize()
    simulator.AdvanceTo(0.3)
    root = simulator.get_context()
    plant_context = world.plant.GetMyContextFromRoot(root)
    results = world.plant.get_contact_results_output_port().Eval(plant_context)
    poses = world.plant.get_body_poses_output_port().Eval(plant_context)

    sensor = TactileSensor(world.pads, world.sensor.config)
    context = sensor.CreateDefaultContext()
    sensor.GetInputPort("contact_results").FixValue(context, results)
    sensor.GetInputPort("body_poses").FixValue(context, poses)
    state = sensor.EvalUniquePeriodicDiscreteUpdate(context).get_vector().get_value()
    context.SetDiscreteState(state)
    alone = sensor.GetOutputPort("tactile_frame").Eval(context)
    assert alone.contact.sum() >= 3
    # The same update, computed by the sensor inside the diagram from its connected inputs.
    inside = world.sensor.EvalUniquePeriodicDiscreteUpdate(world.sensor.GetMyContextFromRoot(root))
    np.testing.assert_allclose(state, inside.get_vector().get_value(), atol=1e-12)
    # And the diagram's latest reading (its 0.29 s tick) is close to it: the press is steady.
    latest = read_tactile(world, root)
    np.testing.assert_allclose(latest.forces_P, alone.forces_P, atol=0.05 * np.abs(alone.forces_P).max())
    # The vector ports are views of the same reading.
    np.testing.assert_allclose(sensor.GetOutputPort("taxel_forces").Eval(context), alone.forces_P.ravel())
    np.testing.assert_array_equal(sensor.GetOutputPort("contact").Eval(context), alone.contact)


def test_taxel_publisher_draws_every_taxel_and_colours_by_force():
    from pydrake.geometry import Meshcat

    from actor_drake.world.visualization import TaxelPublisher, taxel_colors, taxel_levels

    levels = taxel_levels(np.array([0.5, 0.1, 0.9, 1.5, 9.0]), np.array([False, True, True, True, True]), 2.0)
    np.testing.assert_array_equal(levels, [0, 1, 2, 3, 3])  # no marker without contact
    colors = taxel_colors(np.array([0.0, 1.0, 5.0]), full_scale_n=2.0)
    np.testing.assert_allclose(colors[0], [0.6, 0.6, 0.62])
    np.testing.assert_allclose(colors[2], [0.95, 0.1, 0.05])
    assert colors[0, 0] < colors[1, 0] < colors[2, 0]

    meshcat = Meshcat()
    pads = _pads()
    publisher = TaxelPublisher(meshcat, pads)
    sensor = TactileSensor(pads)
    context = publisher.CreateDefaultContext()
    frame = sensor.GetOutputPort("tactile_frame").Eval(sensor.CreateDefaultContext())
    frame.forces_P[3] = [0.0, 0.0, 2.0]
    frame.contact[3] = True
    frame.points_W[3] = [0.1, 0.2, 0.3]
    publisher.GetInputPort("tactile_frame").FixValue(context, frame)
    publisher.GetInputPort("body_poses").FixValue(context, [RigidTransform()] * 3)
    publisher.ForcedPublish(context)
    assert meshcat.HasPath("taxels/right_tip/taxel_5") and meshcat.HasPath("taxels/right_tip/contact_5/level_3")
    assert meshcat.HasPath("tactile_points/p0") and not meshcat.HasPath("tactile_points/p1")
