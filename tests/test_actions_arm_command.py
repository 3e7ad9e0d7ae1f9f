"""The arm's command chain (actions.arm_command): the same commands as Drake's
DifferentialInverseKinematicsIntegrator and StateInterpolatorWithDiscreteDerivative that it
replaced, its state read from an output and set through its own method; and the executor's
commanded_motion output, which the free-space shortcut reads."""

import numpy as np
import pytest

pytest.importorskip("pydrake")
from pydrake.common.value import AbstractValue  # noqa: E402
from pydrake.math import RigidTransform  # noqa: E402
from pydrake.systems.analysis import Simulator  # noqa: E402
from pydrake.systems.framework import DiagramBuilder, LeafSystem  # noqa: E402

from actor_drake.actions.arm_command import ArmCommand  # noqa: E402
from actor_drake.actions.arm_kinematics import ArmKinematics, diff_ik_parameters  # noqa: E402
from actor_drake.world.ur5 import UR5_HOME_Q  # noqa: E402

DT = 4e-3


@pytest.fixture(scope="module")
def kinematics():
    return ArmKinematics()


class _MovingTarget(LeafSystem):
    """A gripper pose moving away from home at a constant velocity."""

    def __init__(self, X0: RigidTransform, velocity):
        super().__init__()
        self._X0, self._v = X0, np.asarray(velocity, float)
        self.DeclareAbstractOutputPort("X", lambda: AbstractValue.Make(RigidTransform()), self._calc,
                                       prerequisites_of_calc={self.time_ticket()})

    def _calc(self, context, output):
        output.set_value(RigidTransform(self._X0.rotation(), self._X0.translation() + self._v * context.get_time()))


def _chain(kinematics, drake: bool):
    from pydrake.multibody.inverse_kinematics import DifferentialInverseKinematicsIntegrator
    from pydrake.systems.primitives import StateInterpolatorWithDiscreteDerivative

    q0 = np.asarray(UR5_HOME_Q, float)
    builder = DiagramBuilder()
    target = builder.AddSystem(_MovingTarget(RigidTransform(kinematics.X_WG(q0)), [0.2, -0.1, -0.15]))
    params = diff_ik_parameters(kinematics.plant, DT)
    if drake:
        diff_ik = builder.AddSystem(DifferentialInverseKinematicsIntegrator(kinematics.plant, kinematics.frame_G,
                                                                            DT, params))
        interpolator = builder.AddSystem(StateInterpolatorWithDiscreteDerivative(6, DT, True))
        builder.Connect(target.get_output_port(), diff_ik.GetInputPort("X_AE_desired"))
        builder.Connect(diff_ik.GetOutputPort("joint_positions"), interpolator.get_input_port())
        builder.ExportOutput(interpolator.get_output_port(), "desired_state")
        system = None
    else:
        system = builder.AddSystem(ArmCommand(kinematics, DT, params))
        builder.Connect(target.get_output_port(), system.GetInputPort("X_WG_desired"))
        builder.ExportOutput(system.GetOutputPort("desired_state"), "desired_state")
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    if drake:
        diff_ik.SetPositions(diff_ik.GetMyMutableContextFromRoot(context), q0)
        interpolator.set_initial_position(interpolator.GetMyMutableContextFromRoot(context), q0)
    else:
        system.set_initial_position(system.GetMyMutableContextFromRoot(context), q0)
    simulator.Initialize()
    return diagram, simulator, system


def test_the_command_chain_commands_what_drakes_integrator_and_interpolator_did(kinematics):
    drake, own = _chain(kinematics, drake=True), _chain(kinematics, drake=False)
    moved = False
    for t in np.arange(1, 101) * 0.01:
        outputs = []
        for diagram, simulator, _ in (drake, own):
            simulator.AdvanceTo(t)
            outputs.append(diagram.GetOutputPort("desired_state").Eval(simulator.get_context()).copy())
        np.testing.assert_array_equal(outputs[0], outputs[1])
        moved = moved or np.abs(outputs[1][6:]).max() > 0.1
    assert moved


def test_the_command_state_is_read_from_an_output_and_set_through_the_system(kinematics):
    diagram, simulator, arm = _chain(kinematics, drake=False)
    context = simulator.get_mutable_context()
    arm_context = arm.GetMyContextFromRoot(context)
    simulator.AdvanceTo(0.2)
    state = arm.GetOutputPort("command_state").Eval(arm_context)
    assert state.samples >= 2
    desired = diagram.GetOutputPort("desired_state").Eval(context)
    np.testing.assert_array_equal(desired[:6], state.q)
    np.testing.assert_array_equal(desired[6:], (state.u_n - state.u_n1) / DT)
    # One step of the pure update is what the Simulator's next tick does; setting the
    # state puts the chain there.
    pose = RigidTransform(kinematics.X_WG(state.q))
    ahead = arm.step(arm.step(state, pose), pose)
    arm.set_command_state(arm.GetMyMutableContextFromRoot(context), ahead)
    again = arm.GetOutputPort("command_state").Eval(arm_context)
    np.testing.assert_array_equal(again.q, ahead.q)
    np.testing.assert_array_equal(again.u_n, state.q)
    np.testing.assert_array_equal(diagram.GetOutputPort("desired_state").Eval(context)[6:], arm.velocity(ahead))


def test_the_executor_outputs_its_commanded_motion(kinematics):
    from actor_drake.actions.executor import ActionExecutor
    from actor_drake.actions.motion import Aabb, GripperEnvelope
    from actor_drake.actions.sequencer import Phase

    executor = ActionExecutor(Aabb([-0.03] * 2 + [0.0], [0.03, 0.03, 0.1]),
                              GripperEnvelope([-0.09, -0.03, 0.0], [0.09, 0.03, 0.12]), kinematics)
    simulator = Simulator(executor)
    context = simulator.get_mutable_context()
    executor.GetInputPort("action").FixValue(context, None)
    executor.GetInputPort("arm_state").FixValue(context, np.concatenate([UR5_HOME_Q, np.zeros(6)]))
    executor.GetInputPort("gripper_state").FixValue(context, np.zeros(4))
    simulator.Initialize()
    motion = executor.GetOutputPort("commanded_motion").Eval(context)
    state = executor.get_state(context)
    assert motion.phase == Phase.IDLE and not motion.planned and motion.action_id is None
    assert motion.motion is state.motion and motion.fingers == state.fingers
