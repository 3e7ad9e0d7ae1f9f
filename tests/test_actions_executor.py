"""The ActionExecutor's state machine with fixed input ports (no simulated plant)."""

import numpy as np
import pytest

pytest.importorskip("pydrake")
from pydrake.systems.analysis import Simulator  # noqa: E402

from actor_drake.actions.arm_kinematics import ArmKinematics  # noqa: E402
from actor_drake.actions.executor import ActionExecutor, Phase  # noqa: E402
from actor_drake.actions.motion import Aabb, GripperEnvelope, MotionConfig, touch_pose  # noqa: E402
from actor_drake.actions.sequencer import ExecutorConfig  # noqa: E402
from actor_drake.actions.types import Outcome, PinchAction, TouchAction, stamped  # noqa: E402
from actor_drake.tactile.layout import FINGERS, PADS  # noqa: E402
from actor_drake.tactile.sensor import TactileFrame  # noqa: E402
from actor_drake.tactile.taxels import TaxelGrid  # noqa: E402
from actor_drake.world.ur5 import UR5_HOME_Q  # noqa: E402

CAN = Aabb([-0.033, -0.033, 0.0], [0.033, 0.033, 0.115])
ENVELOPE = GripperEnvelope([-0.091, -0.032, 0.0], [0.091, 0.032, 0.125])
KEYS = tuple((finger, pad.name) for finger in FINGERS for pad in PADS)
GRID = TaxelGrid(tuple(pad for _ in FINGERS for pad in PADS))


def make_frame(touched=None) -> TactileFrame:
    """A sensor reading; ``touched`` maps a pad key to (taxel, point, normal, force_n)."""
    n = GRID.num_taxels
    frame = TactileFrame(0.0, KEYS, tuple(GRID.pad_slice(i) for i in range(len(KEYS))),
                         np.zeros((n, 3)), np.zeros((n, 3)), np.ones(n), np.zeros(n, bool),
                         np.zeros((n, 3)), np.zeros((n, 3)))
    for key, (taxel, point, normal, force) in (touched or {}).items():
        i = frame.pad(*key).start + taxel
        frame.contact[i] = True
        frame.points_W[i] = point
        frame.normals_W[i] = normal
        frame.forces_P[i] = [0.0, 0.0, force]
        frame.forces_W[i] = -np.asarray(normal, dtype=float) * force  # the pad pushes the object
    return frame


@pytest.fixture(scope="module")
def kinematics():
    return ArmKinematics()


@pytest.fixture
def rig(kinematics):
    # No arm follows the commands here, so the tracking and blocked-line checks are off.
    executor = ActionExecutor(CAN, ENVELOPE, kinematics, MotionConfig(blocked_tolerance_m=np.inf),
                              settings=ExecutorConfig(tracking_tolerance_m=np.inf))
    simulator = Simulator(executor)
    context = simulator.get_mutable_context()
    executor.GetInputPort("action").FixValue(context, None)
    executor.GetInputPort("arm_state").FixValue(context, np.concatenate([UR5_HOME_Q, np.zeros(6)]))
    executor.GetInputPort("gripper_state").FixValue(context, np.zeros(4))
    executor.GetInputPort("tactile_frame").FixValue(context, make_frame())
    simulator.Initialize()
    return executor, simulator, context


_decisions = iter(range(1, 10**6))


def send(executor, context, action):
    """Command ``action`` as a new decision (stamped with a fresh action_id)."""
    executor.GetInputPort("action").FixValue(context, stamped(action, next(_decisions)))


def status(executor, context):
    return executor.GetOutputPort("status").Eval(context)


def pose(executor, context):
    return executor.GetOutputPort("X_WG_desired").Eval(context).GetAsMatrix4()


def advance_until(simulator, executor, context, phase, limit_s=20.0):
    end = context.get_time() + limit_s
    while status(executor, context).phase != phase:
        assert context.get_time() < end, f"never reached {phase}"
        simulator.AdvanceTo(context.get_time() + 0.01)


def test_idle_holds_the_current_pose(rig, kinematics):
    executor, simulator, context = rig
    simulator.AdvanceTo(0.1)
    assert status(executor, context).phase == Phase.IDLE
    np.testing.assert_allclose(pose(executor, context), kinematics.X_WG(UR5_HOME_Q), atol=1e-5)
    np.testing.assert_allclose(executor.GetOutputPort("gripper_desired_state").Eval(context), 0.0)


def test_touch_presses_after_the_first_contact_until_the_touch_force(rig):
    """The first taxel contact starts a slow press; the pads pushing with its force limit
    end it; then the gripper holds and records every taxel in contact."""
    executor, simulator, context = rig
    config = MotionConfig()
    action = TouchAction(start_W=[-0.1, 0.0, 0.1], direction_W=[1, 0, 0], max_travel_m=0.15)
    send(executor, context, action)
    simulator.AdvanceTo(context.get_time() + 0.01)
    assert status(executor, context).phase == Phase.TRANSIT
    advance_until(simulator, executor, context, Phase.GUARDED)
    start = touch_pose(action, config)
    np.testing.assert_allclose(pose(executor, context)[:3, 3], start.p_WG, atol=3e-3)
    simulator.AdvanceTo(context.get_time() + 0.2)
    moved = pose(executor, context)[:3, 3] - start.p_WG
    assert moved[0] > 0.02 and abs(moved[1]) < 1e-9 and abs(moved[2]) < 1e-9
    normal = np.array([-1.0, 0.0, 0.0])
    first = np.array([-0.033, 0.0, 0.1])
    limit = config.touch_force_limit_n(action.start_W[2])  # the force at this height
    light = 0.2 * limit
    executor.GetInputPort("tactile_frame").FixValue(
        context, make_frame({("left", "outer"): (4, first, normal, light)}))
    simulator.AdvanceTo(context.get_time() + 0.004)
    assert status(executor, context).phase == Phase.PRESS
    x_contact = pose(executor, context)[0, 3]
    simulator.AdvanceTo(context.get_time() + 0.1)
    assert status(executor, context).phase == Phase.PRESS
    pressed = pose(executor, context)[0, 3] - x_contact  # on along the line, slowly
    assert pressed == pytest.approx(0.1 * config.press_speed_m_per_s, rel=0.1)
    # The pad conforms: more taxels read the surface; the force reaches the limit.
    contacts = {4: (np.array([-0.0332, 0.0, 0.1]), 0.6), 3: (np.array([-0.0325, -0.009, 0.1]), 0.2),
                5: (np.array([-0.0325, 0.009, 0.1]), 0.2)}
    frame = make_frame()
    for taxel, (point, share) in contacts.items():
        i = frame.pad("left", "outer").start + taxel
        frame.contact[i], frame.points_W[i], frame.normals_W[i] = True, point, normal
        frame.forces_P[i] = [0.0, 0.0, share * limit]
        frame.forces_W[i] = -normal * share * limit
    executor.GetInputPort("tactile_frame").FixValue(context, frame)
    simulator.AdvanceTo(context.get_time() + 0.004)
    assert status(executor, context).phase == Phase.SETTLE
    stopped = pose(executor, context)
    simulator.AdvanceTo(context.get_time() + 0.01)
    np.testing.assert_allclose(pose(executor, context), stopped)  # holds still
    advance_until(simulator, executor, context, Phase.DONE)
    result = status(executor, context).result
    assert result.outcome == Outcome.CONTACT
    # One point per taxel in contact, from the settled reading (taxel 4's first reading is superseded).
    np.testing.assert_allclose(result.contact_points_W, [contacts[i][0] for i in (3, 4, 5)])
    np.testing.assert_allclose(result.contact_normals_W, [normal] * 3)
    assert result.ray_origins_W.shape == (9, 3) and result.ray_hit.tolist() == [i in contacts for i in range(9)]
    # A taxel that touched ends its ray where it touched; the others sweep on, free.
    np.testing.assert_allclose(result.ray_ends_W[[3, 4, 5]], [contacts[i][0] for i in (3, 4, 5)])
    assert result.sim_duration_s > 0
    # The retreat ends back at the start pose; the finished result is published.
    np.testing.assert_allclose(pose(executor, context)[:3, 3], start.p_WG, atol=1e-9)
    assert executor.GetOutputPort("action_result").Eval(context) is not None


def test_a_press_that_never_reaches_the_force_ends_at_the_indentation_cap(rig):
    executor, simulator, context = rig
    config = MotionConfig()
    action = TouchAction(start_W=[-0.1, 0.0, 0.1], direction_W=[1, 0, 0], max_travel_m=0.15)
    send(executor, context, action)
    advance_until(simulator, executor, context, Phase.GUARDED)
    simulator.AdvanceTo(context.get_time() + 0.2)
    point, normal = np.array([-0.033, 0.0, 0.1]), np.array([-1.0, 0.0, 0.0])
    executor.GetInputPort("tactile_frame").FixValue(
        context, make_frame({("left", "outer"): (4, point, normal, 0.2 * config.touch_force_limit_n(0.1))}))
    simulator.AdvanceTo(context.get_time() + 0.004)
    assert status(executor, context).phase == Phase.PRESS
    x_contact = pose(executor, context)[0, 3]
    advance_until(simulator, executor, context, Phase.SETTLE, limit_s=2.0)
    pressed = pose(executor, context)[0, 3] - x_contact
    assert pressed == pytest.approx(config.touch_indentation_cap_m, abs=2.5e-3 * config.press_speed_m_per_s + 1e-6)
    advance_until(simulator, executor, context, Phase.DONE)
    result = status(executor, context).result
    assert result.outcome == Outcome.CONTACT and len(result.contact_points_W) == 1


def test_touch_without_contact_is_a_miss_with_free_rays(rig):
    executor, simulator, context = rig
    action = TouchAction(start_W=[-0.1, 0.2, 0.1], direction_W=[1, 0, 0], max_travel_m=0.05)
    send(executor, context, action)
    advance_until(simulator, executor, context, Phase.DONE)
    result = status(executor, context).result
    assert result.outcome == Outcome.MISS and len(result.contact_points_W) == 0
    assert result.ray_origins_W.shape == (9, 3) and not result.ray_hit.any()
    # The arm here never moved, so the rays' ends are where it stands, not the plan.
    assert np.all(np.isfinite(result.ray_ends_W))


def test_force_outside_the_pads_stops_a_touch(rig):
    executor, simulator, context = rig
    action = TouchAction(start_W=[-0.1, 0.0, 0.1], direction_W=[1, 0, 0], max_travel_m=0.15)
    executor.GetInputPort("unsensed_force").FixValue(context, [0.0])
    send(executor, context, action)
    advance_until(simulator, executor, context, Phase.GUARDED)
    simulator.AdvanceTo(context.get_time() + 0.1)
    assert status(executor, context).phase == Phase.GUARDED
    executor.GetInputPort("unsensed_force").FixValue(context, [5.0])  # a finger link meets the object
    simulator.AdvanceTo(context.get_time() + 0.004)
    assert status(executor, context).phase == Phase.SETTLE
    advance_until(simulator, executor, context, Phase.DONE)
    result = status(executor, context).result
    assert result.outcome == Outcome.MISS and len(result.contact_points_W) == 0
    assert "no taxel senses" in result.reason


def test_force_outside_the_pads_aborts_a_transit(rig):
    executor, simulator, context = rig
    executor.GetInputPort("unsensed_force").FixValue(context, [5.0])
    action = TouchAction(start_W=[-0.1, 0.0, 0.1], direction_W=[1, 0, 0], max_travel_m=0.15)
    send(executor, context, action)
    advance_until(simulator, executor, context, Phase.DONE)
    result = status(executor, context).result
    assert result.outcome == Outcome.REJECTED and "outside its pads" in result.reason


def test_rejected_action_finishes_at_once_with_a_reason(rig):
    executor, simulator, context = rig
    send(executor, context, TouchAction(start_W=[0.0, 0.0, 0.05], direction_W=[1, 0, 0]))
    simulator.AdvanceTo(context.get_time() + 0.004)
    result = status(executor, context).result
    assert result.outcome == Outcome.REJECTED and "inside" in result.reason
    send(executor, context, TouchAction(start_W=[0.9, 0.6, 0.05], direction_W=[1, 0, 0]))
    simulator.AdvanceTo(context.get_time() + 0.004)
    result = status(executor, context).result
    assert result.outcome == Outcome.REJECTED and "unreachable" in result.reason


def test_pinch_closes_each_finger_until_its_pad_pushes(rig):
    executor, simulator, context = rig
    action = PinchAction(start_W=[0.0, 0.0, 0.2], yaw_rad=0.0, depth_m=0.1)
    send(executor, context, action)
    advance_until(simulator, executor, context, Phase.CLOSING)
    fingers = executor.GetOutputPort("gripper_desired_state").Eval(context)
    assert fingers[0] == pytest.approx(0.07, abs=2e-3) and fingers[2] < 0  # closing from fully open
    left = (5, [0.033, 0.0, 0.07], [1.0, 0.0, 0.0], 2.0)
    executor.GetInputPort("tactile_frame").FixValue(context, make_frame({("left", "inner"): left}))
    simulator.AdvanceTo(context.get_time() + 0.006)
    fingers = executor.GetOutputPort("gripper_desired_state").Eval(context)
    assert fingers[2] == 0.0 and fingers[3] < 0  # left holds, right still closes
    right = (6, [-0.033, 0.0, 0.07], [-1.0, 0.0, 0.0], 2.0)
    executor.GetInputPort("tactile_frame").FixValue(
        context, make_frame({("left", "inner"): left, ("right", "inner"): right}))
    advance_until(simulator, executor, context, Phase.DONE)
    np.testing.assert_allclose(executor.GetOutputPort("gripper_desired_state").Eval(context)[:2], 0.07)
    result = status(executor, context).result
    assert result.outcome == Outcome.CONTACT and len(result.contact_points_W) == 2
    # Tip rays (2 x 6) for the descent and inner rays (2 x 16) for the closing.
    assert result.ray_origins_W.shape == (44, 3) and result.ray_hit.sum() == 2


def test_an_equal_action_with_a_new_id_runs_again(rig):
    executor, simulator, context = rig
    action = TouchAction(start_W=[0.0, 0.0, 0.05], direction_W=[1, 0, 0])  # rejected at once
    executor.GetInputPort("action").FixValue(context, stamped(action, 41))
    simulator.AdvanceTo(context.get_time() + 0.004)
    assert status(executor, context).result.action.action_id == 41
    executor.GetInputPort("action").FixValue(context, stamped(action, 42))
    simulator.AdvanceTo(context.get_time() + 0.004)
    result = status(executor, context).result
    assert result.action.action_id == 42 and result.outcome == Outcome.REJECTED


def test_an_action_without_an_id_is_refused(rig):
    executor, simulator, context = rig
    executor.GetInputPort("action").FixValue(context, TouchAction(start_W=[-0.1, 0.0, 0.1], direction_W=[1, 0, 0]))
    with pytest.raises(ValueError, match="action_id"):
        simulator.AdvanceTo(context.get_time() + 0.004)


def test_a_closing_that_never_ends_is_aborted_then_the_fingers_open_and_retreat(rig, kinematics):
    executor, simulator, context = rig
    executor.sequencer._during_closing = lambda state, inputs: state  # a phase that cannot end
    send(executor, context, PinchAction(start_W=[0.0, 0.0, 0.2], yaw_rad=0.0, depth_m=0.1))
    advance_until(simulator, executor, context, Phase.CLOSING)
    t_closing = context.get_time()
    advance_until(simulator, executor, context, Phase.OPENING, limit_s=5.0)
    limit = executor.config.phase_overrun_limit_s
    assert context.get_time() - t_closing > limit
    advance_until(simulator, executor, context, Phase.DONE)
    result = status(executor, context).result
    assert result.outcome == Outcome.REJECTED and "closing phase did not end" in result.reason
    np.testing.assert_allclose(executor.GetOutputPort("gripper_desired_state").Eval(context)[:2], 0.07)
    # Back at the start of the descent, above the box.
    assert pose(executor, context)[2, 3] > CAN.top_z + 0.1
