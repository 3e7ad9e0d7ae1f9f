"""Short simulations of the world with the tactile sensor (the rig, and the UR5 at rest)."""

from pathlib import Path

import numpy as np
import pytest
import trimesh

from actor_drake.world.scenario import Keyframe, load_scenario

pytestmark = pytest.mark.slow
DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"


def _run(scenario, until_s, meshcat=None):
    from pydrake.systems.analysis import Simulator

    from actor_drake.world.simulation import build_simulation

    diagram, world = build_simulation(scenario, meshcat)
    simulator = Simulator(diagram)
    simulator.Initialize()
    simulator.AdvanceTo(until_s)
    root = simulator.get_context()
    return world, root


def _frame(world, root):
    from actor_drake.world.simulation import read_tactile

    return read_tactile(world, root)


def _drake_force_on_pads(world, root):
    """Drake's hydroelastic force on each pad, by pad key, from its contact results."""
    plant_context = world.plant.GetMyContextFromRoot(root)
    results = world.plant.get_contact_results_output_port().Eval(plant_context)
    key_of = {pad.geometry_id: pad.key for pad in world.pads}
    forces = {}
    for i in range(results.num_hydroelastic_contacts()):
        info = results.hydroelastic_contact_info(i)
        surface = info.contact_surface()
        F = info.F_Ac_W().translational()
        for geometry, sign in ((surface.id_M(), 1.0), (surface.id_N(), -1.0)):
            if geometry in key_of:
                forces[key_of[geometry]] = forces.get(key_of[geometry], 0.0) + sign * F
    return forces


def _distance_to_object(world, root, points_W):
    X_WO = world.X_WO(world.plant.GetMyContextFromRoot(root))
    points_O = (points_W - X_WO.translation()) @ X_WO.rotation().matrix()
    _, distance, _ = trimesh.proximity.closest_point(world.scene_object.mesh, points_O)
    return distance


@pytest.fixture(scope="module")
def press():
    """The left fingertip pad pressed on the edge of a glass block (diagrams/press_pad.yaml)."""
    scenario = load_scenario(DIAGRAMS / "press_pad.yaml")
    world, root = _run(scenario, 0.33)
    return world, root, _frame(world, root)


@pytest.fixture(scope="module")
def squeeze():
    """The gripper closed on the test can at 2 N (diagrams/squeeze_can.yaml, before the lift)."""
    scenario = load_scenario(DIAGRAMS / "squeeze_can.yaml")
    scenario.keyframes = scenario.keyframes[:2]
    scenario.keyframes[1] = Keyframe(time_s=0.3, position_m=scenario.keyframes[0].position_m,
                                     opening_m=0.0)
    world, root = _run(scenario, 0.45)
    return world, root, _frame(world, root)


def test_taxel_forces_of_each_pad_sum_to_drakes_contact_force(press, squeeze):
    for world, root, frame in (press, squeeze):
        drake = _drake_force_on_pads(world, root)
        assert drake, "expected pad contact"
        for key, span in zip(frame.pad_keys, frame.pad_slices):
            # The frame holds the force the pad applies to the object: minus the force on the pad.
            taxel_sum = -frame.forces_W[span].sum(axis=0)
            expected = drake.get(key, np.zeros(3))
            assert np.linalg.norm(taxel_sum - expected) <= 0.02 * max(np.linalg.norm(expected), 1e-3), key


def test_pressure_field_alone_explains_drakes_force_on_a_squeezed_can(squeeze):
    """Before matching Drake's total, the pressure integral is already within 2.5 % of it
    (1.8 % on the soft inner pads, whose patch on the can is wide and curved)."""
    from actor_drake.tactile.sensor import gather_faces

    world, root, _ = squeeze
    plant_context = world.plant.GetMyContextFromRoot(root)
    results = world.plant.get_contact_results_output_port().Eval(plant_context)
    faces = gather_faces(results, {pad.geometry_id: i for i, pad in enumerate(world.pads)})
    face_pad, contact, area, _, normal, pressure, slope, contact_pad, F_pad = faces
    weight = np.where(slope > 0, pressure * area, 0.0)
    for c in range(len(contact_pad)):
        mine = (weight[contact == c, None] * normal[contact == c]).sum(axis=0)
        assert mine @ F_pad[c] / (F_pad[c] @ F_pad[c]) == pytest.approx(1.0, abs=0.025)


def test_contact_points_lie_on_the_object_and_normals_point_out_of_it(press, squeeze):
    for world, root, frame in (press, squeeze):
        points, normals = frame.touched_points_W()
        assert len(points) >= 3
        assert _distance_to_object(world, root, points).max() < 0.002
        np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-9)
    # The block's top face: the force on the pad points up, out of the block.
    world, root, frame = press
    _, normals = frame.touched_points_W()
    assert (normals[:, 2] > 0.9).all()


def test_a_pad_pressed_on_an_edge_lights_only_the_taxels_over_the_object(press):
    world, root, frame = press
    tip = frame.pad("left", "tip")
    lit = frame.contact[tip]
    # Taxels 0-1 hang beyond the edge, 3-5 rest on the block; the edge crosses taxel 2.
    assert not lit[:2].any() and lit[3:].all()
    np.testing.assert_array_equal(frame.forces_P[tip][:2], 0.0)
    assert (frame.forces_P[tip][3:, 2] > 0.3).all()  # compressive normal force
    others = np.ones(len(frame.contact), bool)
    others[tip] = False
    assert not frame.contact[others].any() and not frame.forces_P[others].any()
    # The block stays put under the press.
    p_WO = world.X_WO(world.plant.GetMyContextFromRoot(root)).translation()
    assert np.linalg.norm(p_WO) < 1e-3


def test_a_squeeze_is_stable_and_holds_the_can_with_the_grip_force(squeeze):
    world, root, frame = squeeze
    plant_context = world.plant.GetMyContextFromRoot(root)
    assert np.all(np.isfinite(plant_context.get_discrete_state_vector().CopyToVector()))
    # Not pushed, not ejected: the can sits where it was, upright.
    X_WO = world.X_WO(plant_context)
    assert np.linalg.norm(X_WO.translation()) < 0.003
    assert X_WO.rotation().matrix()[2, 2] > 0.999
    grip = world.scenario.gripper.max_grip_force_n
    for finger, sign in (("left", -1.0), ("right", 1.0)):
        span = frame.pad(finger, "inner")
        force = frame.forces_W[span].sum(axis=0)
        # Each inner pad pushes the can towards the other finger with about the grip force.
        R_WG = world.X_WG(plant_context).rotation().matrix()
        along_x = sign * force @ R_WG[:, 0]
        assert along_x == pytest.approx(grip, rel=0.1), finger
        assert frame.contact[span].sum() >= 4
    assert frame.signal.min() >= 1.0


def test_no_contact_gives_zero_force_and_no_points():
    scenario = load_scenario(DIAGRAMS / "press_pad.yaml")
    scenario.keyframes = [Keyframe(time_s=0.0, position_m=[0.0, 0.3, 0.4], opening_m=0.1)]
    world, root = _run(scenario, 0.05)
    frame = _frame(world, root)
    assert not frame.forces_P.any() and not frame.contact.any()
    np.testing.assert_array_equal(frame.signal, 1.0)
    points, normals = frame.touched_points_W()
    assert points.shape == (0, 3) and normals.shape == (0, 3)
    for port in ("taxel_forces", "contact_points_W", "contact_normals_W", "contact"):
        value = world.sensor.GetOutputPort(port).Eval(world.sensor.GetMyContextFromRoot(root))
        assert not np.any(value), port


def test_the_world_builds_on_the_ur5_with_the_gripper_on_its_flange():
    from actor_drake.world.ur5 import P_W_FLANGE_HOME

    scenario = load_scenario(DIAGRAMS / "press_pad.yaml")
    scenario.robot = "ur5"
    scenario.keyframes = [Keyframe(time_s=0.0, opening_m=0.1)]
    world, root = _run(scenario, 0.05)
    X_WG = world.X_WG(world.plant.GetMyContextFromRoot(root))
    np.testing.assert_allclose(X_WG.translation(), P_W_FLANGE_HOME, atol=2e-3)
    np.testing.assert_allclose(X_WG.rotation().matrix()[:, 2], [0, 0, -1], atol=1e-2)  # fingers down
    assert not _frame(world, root).contact.any()


def test_a_recorded_run_saves_a_self_contained_html_replay(tmp_path):
    from pydrake.geometry import Meshcat

    from actor_drake.world.simulation import run_scenario

    scenario = load_scenario(DIAGRAMS / "press_pad.yaml")
    out = tmp_path / "replay.html"
    meshcat = Meshcat()
    summary = run_scenario(scenario, duration_s=0.3, meshcat=meshcat, html_path=out)
    text = out.read_text()
    assert out.stat().st_size > 200_000 and "<html" in text.lower()
    assert summary.max_taxels_in_contact >= 3 and summary.num_contact_points >= 3
    assert summary.max_pad_force_n["left_tip"] > 1.0
    # The taxel boxes and the accrued points were sent to Meshcat.
    assert meshcat.HasPath("taxels/left_tip/taxel_5") and meshcat.HasPath("tactile_points/p0")


def test_fingertips_pressed_on_the_table_feel_it_across_the_pad():
    scenario = load_scenario(DIAGRAMS / "press_pad.yaml")
    from actor_drake.tactile.layout import DEFAULT_GRIPPER

    tcp = DEFAULT_GRIPPER.tcp_z_m
    scenario.keyframes = [Keyframe(0.0, [0.0, 0.3, tcp + 0.005], 0.0, 0.14),
                          Keyframe(0.2, [0.0, 0.3, tcp - 0.0005], 0.0, 0.14)]  # tips 0.5 mm into the table
    world, root = _run(scenario, 0.3)
    frame = _frame(world, root)
    drake = _drake_force_on_pads(world, root)
    for finger in ("left", "right"):
        span = frame.pad(finger, "tip")
        assert frame.contact[span].all()
        expected = drake[(finger, "tip")]
        assert np.linalg.norm(-frame.forces_W[span].sum(axis=0) - expected) <= 0.02 * np.linalg.norm(expected)
        points, _ = frame.touched_points_W()
        assert np.abs(points[:, 2]).max() < 0.002  # on the table top


def test_point_contact_on_a_pad_is_sensed_too():
    """With Drake's point contact model the pad still reports the force where it acts."""
    scenario = load_scenario(DIAGRAMS / "press_pad.yaml")
    scenario.plant_config.contact_model = "point"
    world, root = _run(scenario, 0.33)
    frame = _frame(world, root)
    plant_context = world.plant.GetMyContextFromRoot(root)
    results = world.plant.get_contact_results_output_port().Eval(plant_context)
    tip = next(pad for pad in world.pads if pad.key == ("left", "tip"))
    on_pad = np.zeros(3)
    for i in range(results.num_point_pair_contacts()):
        info = results.point_pair_contact_info(i)
        if info.point_pair().id_B == tip.geometry_id:
            on_pad += info.contact_force()
        elif info.point_pair().id_A == tip.geometry_id:
            on_pad -= info.contact_force()
    assert np.linalg.norm(on_pad) > 0.5
    span = frame.pad("left", "tip")
    assert frame.contact[span].any()
    # Point contact rocks the block, so compare with the sensor's update at this instant.
    n = world.sensor.grid.num_taxels
    state = world.sensor.EvalUniquePeriodicDiscreteUpdate(world.sensor.GetMyContextFromRoot(root))
    forces_W = state.get_vector().get_value()[3 * n:6 * n].reshape(n, 3)
    np.testing.assert_allclose(-forces_W[span].sum(axis=0), on_pad, atol=1e-9)
