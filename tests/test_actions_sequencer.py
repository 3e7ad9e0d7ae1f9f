"""The executor's phase logic on its own: no plant, no Simulator, no differential IK. A
stand-in arm whose joint vector is the gripper's pose ([x, y, z, yaw, 0, 0]) follows the
commanded line exactly; the test steps the sequencer one control period at a time."""

from dataclasses import dataclass

import numpy as np
import pytest

from actor_drake.actions.motion import Aabb, GripperEnvelope, GripperPose, MotionConfig, touch_pose
from actor_drake.actions.sequencer import ActionSequencer, ExecutorConfig, ExecutorInputs, Phase
from actor_drake.actions.types import Outcome, TouchAction, stamped
from actor_drake.errors import ConfigError
from actor_drake.tactile.layout import FINGERS, PADS
from actor_drake.tactile.taxels import TaxelGrid

CAN = Aabb([-0.033, -0.033, 0.0], [0.033, 0.033, 0.115])
ENVELOPE = GripperEnvelope([-0.091, -0.032, 0.0], [0.091, 0.032, 0.125])
KEYS = tuple((finger, pad.name) for finger in FINGERS for pad in PADS)
GRID = TaxelGrid(tuple(pad for _ in FINGERS for pad in PADS))


@dataclass
class Tracked:
    ok: bool = True
    reason: str = ""


class PoseArm:
    """Forward kinematics of a stand-in arm: its joints are the gripper's pose."""

    def X_WG(self, q):
        return GripperPose(np.asarray(q[:3], dtype=float), float(q[3])).matrix()

    def track(self, q0, path):
        return Tracked()


def frame(touched=None):
    pytest.importorskip("pydrake")
    from actor_drake.tactile.sensor import TactileFrame

    n = GRID.num_taxels
    reading = TactileFrame(0.0, KEYS, tuple(GRID.pad_slice(i) for i in range(len(KEYS))), np.zeros((n, 3)),
                           np.zeros((n, 3)), np.ones(n), np.zeros(n, bool), np.zeros((n, 3)), np.zeros((n, 3)))
    for taxel, (point, normal, force) in (touched or {}).items():
        i = reading.pad("left", "outer").start + taxel
        reading.contact[i], reading.points_W[i], reading.normals_W[i] = True, point, normal
        reading.forces_P[i] = [0.0, 0.0, force]
        reading.forces_W[i] = -np.asarray(normal) * force
    return reading


def run_until(sequencer, state, t, reading, action, phases, limit_s=20.0, unsensed_force_n=0.0):
    """Step until the state's phase is one of ``phases``; the arm on the commanded line and
    the fingers at their commands."""
    period = sequencer.settings.period_s
    end = t + limit_s
    while state.phase not in phases:
        assert t < end, f"never reached {phases} (in {state.phase})"
        t = round(t + period, 9)
        pose = state.motion.pose_at(t)
        q_fingers = np.array([ramp.at(t)[0] for ramp in state.fingers])
        inputs = ExecutorInputs(t, action, reading, np.array([*pose.p_WG, pose.yaw_rad, 0.0, 0.0]), q_fingers,
                                unsensed_force_n=unsensed_force_n)
        state = sequencer.step(state, inputs)
    return state, t


def test_a_touch_runs_its_phases_and_records_the_taxels_that_touched():
    motion = MotionConfig()
    sequencer = ActionSequencer(CAN, ENVELOPE, PoseArm(), motion=motion)
    home = GripperPose(np.array([0.0, -0.3, 0.4]))
    state = sequencer.initial_state(0.0, np.array([*home.p_WG, 0.0, 0.0, 0.0]), np.full(2, 0.07))
    action = stamped(TouchAction(start_W=[-0.1, 0.0, 0.1], direction_W=[1, 0, 0], max_travel_m=0.15), 1)
    state, t = run_until(sequencer, state, 0.0, frame(), action, (Phase.TRANSIT,))
    state, t = run_until(sequencer, state, t, frame(), action, (Phase.GUARDED,))
    np.testing.assert_allclose(state.motion.pose_at(t).p_WG, touch_pose(action, motion).p_WG, atol=1e-9)
    normal, limit = np.array([-1.0, 0.0, 0.0]), motion.touch_force_limit_n(0.1)
    light = frame({4: (np.array([-0.033, 0.0, 0.1]), normal, 0.2 * limit)})
    state, t = run_until(sequencer, state, t + 0.2, light, action, (Phase.PRESS,))
    pressed = frame({4: (np.array([-0.0332, 0.0, 0.1]), normal, 0.6 * limit),
                     3: (np.array([-0.0325, -0.009, 0.1]), normal, 0.4 * limit)})
    state, t = run_until(sequencer, state, t, pressed, action, (Phase.SETTLE,))
    state, t = run_until(sequencer, state, t, pressed, action, (Phase.DONE,))
    result = state.result
    assert result.outcome == Outcome.CONTACT and result.action.action_id == 1
    np.testing.assert_allclose(result.contact_points_W, [[-0.0325, -0.009, 0.1], [-0.0332, 0.0, 0.1]])
    assert result.ray_hit.sum() == 2 and result.sim_duration_s > 0


def test_a_transit_contact_after_the_grace_time_aborts_the_action():
    settings = ExecutorConfig(transit_contact_grace_s=0.02)
    sequencer = ActionSequencer(CAN, ENVELOPE, PoseArm(), settings=settings)
    home = GripperPose(np.array([0.0, -0.3, 0.4]))
    state = sequencer.initial_state(0.0, np.array([*home.p_WG, 0.0, 0.0, 0.0]), np.full(2, 0.07))
    action = stamped(TouchAction(start_W=[-0.1, 0.0, 0.1], direction_W=[1, 0, 0], max_travel_m=0.15), 1)
    touching = frame({0: (np.zeros(3), np.array([0.0, 0.0, 1.0]), 0.5)})
    state, t = run_until(sequencer, state, 0.0, touching, action, (Phase.TRANSIT,))
    state, t = run_until(sequencer, state, t, touching, action, (Phase.DONE,), limit_s=0.1)
    assert t == pytest.approx(settings.transit_contact_grace_s + 2 * settings.period_s, abs=1e-9)
    assert state.result.outcome == Outcome.REJECTED and "unexpected taxel contact" in state.result.reason


def test_executor_settings_are_checked():
    with pytest.raises(ConfigError, match="period_s"):
        ExecutorConfig(period_s=0.0)
    with pytest.raises(ConfigError, match="tracking_tolerance_m"):
        ExecutorConfig(tracking_tolerance_m=-1.0)


def _pinch_frame(*, tip_W=(0.0, 0.0, 0.0), inner_n=None, height_m=0.1):
    """A reading during a pinch: the left fingertip strip's first taxel pushing the object
    with ``tip_W`` (newtons, in W), and per finger (``inner_n``: {finger: force}) the first
    taxel of its inner pad pressed with that normal force, the two pushing against each other."""
    reading = frame()
    if np.any(tip_W):
        i = reading.pad("left", "tip").start
        reading.contact[i], reading.points_W[i], reading.normals_W[i] = True, [0.0, 0.0, height_m], [0.0, 0.0, 1.0]
        reading.forces_P[i] = [0.0, 0.0, float(np.linalg.norm(tip_W))]
        reading.forces_W[i] = tip_W
    for finger, force_n in (inner_n or {}).items():
        i = reading.pad(finger, "inner").start
        side = 1.0 if finger == "left" else -1.0
        reading.contact[i], reading.points_W[i], reading.normals_W[i] = True, [-side * 0.03, 0.0, height_m], [side, 0.0, 0.0]
        reading.forces_P[i] = [0.0, 0.0, force_n]
        reading.forces_W[i] = [side * force_n, 0.0, 0.0]
    return reading


def _closing_pinch():
    """A sequencer and its state at the start of a pinch's closing."""
    from actor_drake.actions.types import PinchAction

    sequencer = ActionSequencer(CAN, ENVELOPE, PoseArm())
    home = GripperPose(np.array([0.0, -0.3, 0.4]))
    state = sequencer.initial_state(0.0, np.array([*home.p_WG, 0.0, 0.0, 0.0]), np.full(2, 0.07))
    action = stamped(PinchAction(start_W=[0.0, 0.0, 0.2], yaw_rad=0.0, depth_m=0.1), 1)
    state, t = run_until(sequencer, state, 0.0, frame(), action, (Phase.GUARDED,))
    state, t = run_until(sequencer, state, t, _pinch_frame(tip_W=(0.0, 0.0, -0.3)), action, (Phase.CLOSING,))
    return sequencer, state, t, action


@pytest.mark.parametrize("tip_W, stops", [((0.3, 0.0, 0.0), False), ((0.0, 0.0, -2.0), False),
                                          ((0.5, 0.0, 0.0), True)],
                         ids=["light push", "pressing down", "push over the limit"])
def test_a_pinch_whose_pads_push_the_object_sideways_stops_both_fingers(tip_W, stops):
    """A descent that ends on a fingertip leaves the tip on the object; if the closing then
    drags it sideways harder than the touch's limit at that height (0.4 N at 10 cm), both
    fingers stop at once and the taxels' reading is kept; a lighter push, or the tip
    pressing down, lets it close on."""
    sequencer, state, t, action = _closing_pinch()
    reading = _pinch_frame(tip_W=tip_W)
    state, t = run_until(sequencer, state, t, reading, action, (Phase.SETTLE,), limit_s=0.01 if stops else 4.0)
    assert state.finger_stopped == (True, True)
    assert ("pushed the object sideways" in state.note) == stops


@pytest.mark.parametrize("on_tip", [True, False], ids=["stopped on a fingertip", "stopped on an inner pad"])
def test_a_pinch_whose_descent_stopped_on_a_fingertip_rises_off_it_before_closing(on_tip):
    """A tip left pressed on the object would be dragged across it by the closing (random
    cup_1 seed 1: on the rim, beside the foot, it tipped the cup 1.5 mm under a push below
    the limit): the gripper first rises tip_lift_m at the descent speed, and the fingers
    start closing when it is up. A descent stopped by an inner pad closes at once."""
    from actor_drake.actions.types import PinchAction

    sequencer = ActionSequencer(CAN, ENVELOPE, PoseArm())
    config = sequencer.motion_config
    home = GripperPose(np.array([0.0, -0.3, 0.4]))
    state = sequencer.initial_state(0.0, np.array([*home.p_WG, 0.0, 0.0, 0.0]), np.full(2, 0.07))
    action = stamped(PinchAction(start_W=[0.0, 0.0, 0.2], yaw_rad=0.0, depth_m=0.1), 1)
    state, t = run_until(sequencer, state, 0.0, frame(), action, (Phase.GUARDED,))
    stopping = _pinch_frame(tip_W=(0.0, 0.0, -0.3)) if on_tip else _pinch_frame(inner_n={"left": 0.05})
    state, t = run_until(sequencer, state, t, stopping, action, (Phase.CLOSING,))
    stop, end = state.motion.pose_at(t), state.motion.end
    lift = config.tip_lift_m if on_tip else 0.0
    np.testing.assert_allclose(end.p_WG - stop.p_WG, [0.0, 0.0, lift], atol=1e-12)
    t_up = t + lift / config.descent_speed_m_per_s
    for ramp in state.fingers:
        assert ramp.t0_s == pytest.approx(t_up if on_tip else t, abs=1e-9)
        assert ramp.at(t_up)[0] == ramp.q0_m and ramp.at(t_up + 0.01)[0] < ramp.q0_m
    # The inner pads' closing sweeps start where the lift ends.
    start = state.recording.sweep_start_W[("left", "inner")]
    lifted = sequencer.taxels_W(ExecutorInputs(t, action, stopping, np.array([*end.p_WG, end.yaw_rad, 0.0, 0.0]),
                                                np.full(2, state.fingers[0].q0_m)), ("left", "inner"))
    np.testing.assert_allclose(start, lifted, atol=1e-12)


def test_a_pinch_closes_at_the_guarded_speed_from_the_box_margin_on():
    """Fast to guard_margin_m before the box, then slowly across it: a finger link that meets
    the object before the pads is stopped by the unsensed-force limit at the guarded speed,
    not at the closing speed (a random pinch off a cup's axis slid it 8.6 mm that way)."""
    sequencer, state, t, action = _closing_pinch()
    config = sequencer.motion_config
    reach_q = 0.033 + config.guard_margin_m  # the can's box half-width plus the margin
    left, right = state.fingers
    assert left.speed_m_per_s == pytest.approx(config.closing_speed_m_per_s / 2)
    assert left.q1_m == pytest.approx(reach_q) and right.q1_m == pytest.approx(reach_q)
    nothing = _pinch_frame()
    while t < left.end_time_s + 0.004:  # past the margin, nothing touched
        t = round(t + sequencer.settings.period_s, 9)
        q_fingers = np.array([ramp.at(t)[0] for ramp in state.fingers])
        state = sequencer.step(state, ExecutorInputs(t, action, nothing, np.array([0.0, 0.0, 0.2, 0.0, 0.0, 0.0]),
                                                     q_fingers))
    for ramp in state.fingers:
        assert ramp.speed_m_per_s == pytest.approx(config.guarded_closing_speed_m_per_s / 2) and ramp.q1_m == 0.0
    assert state.phase == Phase.CLOSING and state.phase_deadline_s > state.fingers[0].end_time_s
    state, t = run_until(sequencer, state, t, nothing, action, (Phase.SETTLE,), unsensed_force_n=1.5)
    assert state.blocked and "no taxel senses" in state.note


def test_a_pinch_holds_the_first_finger_on_contact_and_squeezes_with_both():
    """The finger that meets the object first holds there (it would push a light object
    across the gap alone) until the other meets it; then both squeeze, slowly, until each
    pad carries pinch_force_n, and an even squeeze is no sideways push."""
    sequencer, state, t, action = _closing_pinch()
    force = sequencer.motion_config.pinch_force_n
    state = sequencer.step(state, ExecutorInputs(t + 0.002, action, _pinch_frame(inner_n={"left": 0.05}),
                                                 np.array([0.0, 0.0, 0.2, 0.0, 0.0, 0.0]), np.full(2, 0.05)))
    t += 0.002
    left, right = state.fingers
    assert state.finger_touching == (True, False) and not state.squeezing
    assert left.at(t + 0.1)[0] == left.at(t)[0]          # the left finger holds...
    assert right.at(t + 0.1)[0] < right.at(t)[0]         # ...while the right one closes on
    both = _pinch_frame(inner_n={"left": 0.05, "right": 0.05})
    state = sequencer.step(state, ExecutorInputs(t + 0.002, action, both, np.array([0.0, 0.0, 0.2, 0.0, 0.0, 0.0]),
                                                 np.full(2, 0.05)))
    t += 0.002
    assert state.squeezing and state.phase == Phase.CLOSING
    speed = sequencer.motion_config.press_speed_m_per_s
    for ramp in state.fingers:
        assert ramp.speed_m_per_s == speed and ramp.q1_m < ramp.q0_m
    squeezed = _pinch_frame(inner_n={"left": force, "right": force})
    state, t = run_until(sequencer, state, t, squeezed, action, (Phase.SETTLE,), limit_s=0.01)
    assert state.note == ""


def test_a_pinch_that_meets_the_object_with_one_finger_only_does_not_squeeze():
    sequencer, state, t, action = _closing_pinch()
    state, t = run_until(sequencer, state, t, _pinch_frame(inner_n={"left": 0.05}), action, (Phase.SETTLE,))
    assert state.finger_touching == (True, False) and not state.squeezing


@pytest.mark.parametrize("stop_at_m, rays", [(0.025, 8), (0.05, 0)], ids=["inside the box", "outside the box"])
def test_a_pinch_whose_finger_side_meets_the_object_ends_blocked_and_empty(stop_at_m, rays):
    """Something no taxel senses (a finger's side on a shoulder) stops the closing: the
    result says so, so the planner does not choose the same pinch again."""
    from actor_drake.actions.types import PinchAction

    sequencer = ActionSequencer(CAN, ENVELOPE, PoseArm())
    home = GripperPose(np.array([0.0, -0.3, 0.4]))
    state = sequencer.initial_state(0.0, np.array([*home.p_WG, 0.0, 0.0, 0.0]), np.full(2, 0.07))
    action = stamped(PinchAction(start_W=[0.0, 0.0, 0.2], yaw_rad=0.0, depth_m=0.1), 1)
    state, t = run_until(sequencer, state, 0.0, frame(), action, (Phase.CLOSING,))  # nothing under the tips
    q_arm = np.array([*state.motion.pose_at(t).p_WG, 0.0, 0.0, 0.0])
    period = sequencer.settings.period_s
    while state.fingers[0].at(t)[0] > stop_at_m:  # the fingers close on nothing so far
        t = round(t + period, 9)
        state = sequencer.step(state, ExecutorInputs(t, action, frame(), q_arm,
                                                     np.array([ramp.at(t)[0] for ramp in state.fingers])))
    q_fingers = np.array([ramp.at(t + period)[0] for ramp in state.fingers])
    state = sequencer.step(state, ExecutorInputs(t + period, action, frame(), q_arm, q_fingers, unsensed_force_n=5.0))
    assert state.phase == Phase.SETTLE and state.blocked and "no taxel senses" in state.note
    state, t = run_until(sequencer, state, t + period, frame(), action, (Phase.DONE,))
    result = state.result
    assert result.outcome == Outcome.MISS and result.blocked and result.to_dict()["blocked"] is True
    # Where it was blocked: along both inner pads' lower edges (4 taxels a row), from the
    # open fingers to where they stopped (inside the object's box) and a little past,
    # below every taxel ray.
    assert result.blocked_ray_origins_W.shape == result.blocked_ray_ends_W.shape == (rays, 3)
    if not rays:
        return  # stopped outside the object's box: not what met the object
    assert result.blocked_ray_ends_W[:, 2].max() < result.ray_origins_W[:, 2].min()
    inward = np.abs(result.blocked_ray_ends_W[:, 0]) < np.abs(result.blocked_ray_origins_W[:, 0])
    assert inward.all()


@pytest.mark.parametrize("builds", [False, True], ids=["the closing's press, relieved", "a back catching"])
def test_a_pinch_opening_stops_on_a_force_it_builds_not_on_the_press_the_closing_left(builds):
    """A finger's side that stopped the closing still presses on the object when the
    fingers begin to open (bottle_2 NBT seed 1: 3.7 N on the neck); leaving on it, with the
    fingers closed, dragged the tall bottle 1.6 mm. The opening goes on while that press
    falls, and stops (the gripper leaves at once) only on a force it builds itself, by more
    than unsensed_force_n above the least since it began (a finger's back catching a wall)."""
    from actor_drake.actions.types import PinchAction

    sequencer = ActionSequencer(CAN, ENVELOPE, PoseArm())
    limit_n = sequencer.motion_config.unsensed_force_n
    home = GripperPose(np.array([0.0, -0.3, 0.4]))
    state = sequencer.initial_state(0.0, np.array([*home.p_WG, 0.0, 0.0, 0.0]), np.full(2, 0.07))
    action = stamped(PinchAction(start_W=[0.0, 0.0, 0.2], yaw_rad=0.0, depth_m=0.1), 1)
    state, t = run_until(sequencer, state, 0.0, frame(), action, (Phase.CLOSING,))
    q_arm = np.array([*state.motion.pose_at(t).p_WG, 0.0, 0.0, 0.0])
    period = sequencer.settings.period_s
    while state.fingers[0].at(t)[0] > 0.03:  # the fingers close on nothing so far
        t = round(t + period, 9)
        state = sequencer.step(state, ExecutorInputs(t, action, frame(), q_arm,
                                                     np.array([ramp.at(t)[0] for ramp in state.fingers])))
    pressed_n = 3.7 * limit_n
    state, t = run_until(sequencer, state, t, frame(), action, (Phase.OPENING,), unsensed_force_n=pressed_n)
    assert state.blocked
    closed_q = state.fingers[0].at(t)[0]
    open_q = state.fingers[0].q1_m
    while state.phase == Phase.OPENING:
        t = round(t + period, 9)
        q_fingers = np.array([ramp.at(t)[0] for ramp in state.fingers])
        opened = (q_fingers[0] - closed_q) / (open_q - closed_q)
        # The closing's press falls to zero a quarter of the way open; a catching back
        # pushes from a third of the way on, harder the wider they open, and passes the
        # limit halfway.
        relieved_n = max(0.0, pressed_n * (1.0 - 4.0 * opened))
        caught_n = 6.0 * limit_n * max(0.0, opened - 1 / 3) if builds else 0.0
        force_n = relieved_n + caught_n
        state = sequencer.step(state, ExecutorInputs(t, action, frame(), q_arm, q_fingers, unsensed_force_n=force_n))
    assert state.phase == Phase.RETREAT
    left_open = state.fingers[0].at(t)[0]
    if builds:
        assert closed_q < left_open < open_q - 1e-3  # stopped on the way
        assert opened == pytest.approx(0.5, abs=0.05)
    else:
        assert left_open == pytest.approx(open_q)  # opened fully before leaving


def test_a_touch_that_meets_its_object_is_not_blocked():
    sequencer = ActionSequencer(CAN, ENVELOPE, PoseArm())
    home = GripperPose(np.array([0.0, -0.3, 0.4]))
    state = sequencer.initial_state(0.0, np.array([*home.p_WG, 0.0, 0.0, 0.0]), np.full(2, 0.07))
    action = stamped(TouchAction(start_W=[-0.1, 0.0, 0.1], direction_W=[1, 0, 0], max_travel_m=0.15), 1)
    state, t = run_until(sequencer, state, 0.0, frame(), action, (Phase.DONE,))
    assert state.result.outcome == Outcome.MISS and not state.result.blocked


def _touch_in_guarded_move(height_m=0.1):
    motion = MotionConfig()
    sequencer = ActionSequencer(CAN, ENVELOPE, PoseArm(), motion=motion)
    home = GripperPose(np.array([0.0, -0.3, 0.4]))
    state = sequencer.initial_state(0.0, np.array([*home.p_WG, 0.0, 0.0, 0.0]), np.full(2, 0.07))
    action = stamped(TouchAction(start_W=[-0.1, 0.0, height_m], direction_W=[1, 0, 0], max_travel_m=0.15), 1)
    state, t = run_until(sequencer, state, 0.0, frame(), action, (Phase.GUARDED,))
    return sequencer, state, t, action, motion.touch_force_limit_n(height_m)


def test_a_touch_press_counts_a_finger_link_against_the_object_in_its_push():
    """cup_1 tipped 2.2 mm under a press whose pads read 0.15 N while the fingertip's link
    pushed it with 0.9 N: the press stops once pads and links together reach the limit, and
    keeps what the taxels read."""
    sequencer, state, t, action, limit = _touch_in_guarded_move()
    normal = np.array([-1.0, 0.0, 0.0])
    light = frame({4: (np.array([-0.033, 0.0, 0.1]), normal, 0.3 * limit)})
    state, t = run_until(sequencer, state, t + 0.2, light, action, (Phase.PRESS,))
    state, t = run_until(sequencer, state, t, light, action, (Phase.PRESS, Phase.SETTLE), limit_s=0.1)
    assert state.phase == Phase.PRESS  # the pads alone push less than the limit: press on
    state, t_stop = run_until(sequencer, state, t, light, action, (Phase.SETTLE,), limit_s=0.1,
                              unsensed_force_n=0.8 * limit)
    period = sequencer.settings.period_s
    assert t_stop == pytest.approx(t + period) and not state.blocked
    state, t = run_until(sequencer, state, t_stop, light, action, (Phase.DONE,))
    assert state.result.outcome == Outcome.CONTACT and len(state.result.contact_points_W) == 1


def test_a_touch_guarded_move_stops_blocked_at_the_touch_limit_and_a_pinch_at_the_unsensed_limit():
    from actor_drake.actions.types import PinchAction

    sequencer, state, t, action, limit = _touch_in_guarded_move()
    assert limit < MotionConfig().unsensed_force_n
    pushed = 0.5 * (limit + MotionConfig().unsensed_force_n)  # above the touch's limit, below the pinch's
    state, t = run_until(sequencer, state, t + 0.05, frame(), action, (Phase.SETTLE, Phase.DONE), limit_s=0.1,
                         unsensed_force_n=pushed)
    assert state.blocked and "no taxel senses" in state.note

    home = GripperPose(np.array([0.0, -0.3, 0.4]))
    state = sequencer.initial_state(0.0, np.array([*home.p_WG, 0.0, 0.0, 0.0]), np.full(2, 0.07))
    pinch = stamped(PinchAction(start_W=[0.0, 0.0, 0.2], yaw_rad=0.0, depth_m=0.1), 2)
    state, t = run_until(sequencer, state, 0.0, frame(), pinch, (Phase.GUARDED,))
    state, t = run_until(sequencer, state, t, frame(), pinch, (Phase.GUARDED,), unsensed_force_n=pushed)
    state, t = run_until(sequencer, state, t, frame(), pinch, (Phase.CLOSING, Phase.SETTLE, Phase.DONE),
                         unsensed_force_n=pushed)
    assert not state.blocked
