"""The arm's command chain as one system of the project's own: :class:`ArmCommand`.

Every ``period_s`` (the UR5 controller's 125 Hz) it integrates differential IK on the
control plant of the arm (:class:`~actor_drake.actions.arm_kinematics.ArmKinematics`,
limits from :func:`~actor_drake.actions.arm_kinematics.diff_ik_parameters`) towards the
executor's gripper pose, and takes a discrete derivative of the joint positions it
commands. The math is that of Drake's ``DifferentialInverseKinematicsIntegrator`` (its
positions, fed only its own state, never the plant's) followed by
``StateInterpolatorWithDiscreteDerivative(suppress_initial_transient=True)``, which this
system replaces, so that the free-space shortcut (:mod:`actor_drake.actions.free_space`)
can read the chain's state from an output and set it through a method of the system,
instead of reaching into the layout of three Drake systems.

Ports:

- input ``X_WG_desired`` (abstract RigidTransform): the gripper pose to move towards.
- output ``desired_state``: ``[q, v]`` (12) for the plant's joint PD: ``q`` the
  integrated joint positions, ``v = (u[n] - u[n-1]) / period_s`` from the derivative's
  last two samples of ``q`` (zero until it has two).
- output ``command_state`` (abstract :class:`ArmCommandState`): the chain's whole state.

An update is the pure :meth:`ArmCommand.step` (``ArmCommandState`` and a pose to the next
``ArmCommandState``), which the shortcut also runs to look ahead on a free motion;
:meth:`ArmCommand.set_command_state` puts the chain where such a look-ahead ended (the
only way other code changes this system's state, besides :meth:`set_initial_position`).
Only this class knows how the state is laid out in the context.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.inverse_kinematics import (DifferentialInverseKinematicsParameters,
                                                  DifferentialInverseKinematicsStatus,
                                                  DoDifferentialInverseKinematics)
from pydrake.systems.framework import BasicVector, LeafSystem

from actor_drake.actions.arm_kinematics import ArmKinematics

_log = logging.getLogger(__name__)
_SOLVED = DifferentialInverseKinematicsStatus.kSolutionFound
_NO_SOLUTION = DifferentialInverseKinematicsStatus.kNoSolutionFound


@dataclass(frozen=True, eq=False)
class ArmCommandState:
    """The command chain's state (arrays not to be changed in place)."""

    #: The integrated joint positions (what the next update starts from).
    q: np.ndarray
    #: The derivative's samples of ``q``: the latest one and the one before it.
    u_n: np.ndarray
    u_n1: np.ndarray
    #: How many samples the derivative holds (it outputs zero velocity below two).
    samples: float
    #: The status of the latest differential-IK solve.
    status: DifferentialInverseKinematicsStatus = _SOLVED


class ArmCommand(LeafSystem):
    """Differential IK to joint positions and their discrete derivative (see the module
    docstring)."""

    def __init__(self, kinematics: ArmKinematics, period_s: float, parameters: DifferentialInverseKinematicsParameters):
        super().__init__()
        self._plant = kinematics.plant
        self._frame_G = kinematics.frame_G
        self._robot_context = self._plant.CreateDefaultContext()  # positions set per solve; velocities zero
        self._params = parameters
        self._params.set_time_step(period_s)
        self._period_s = float(period_s)
        n = self._n = self._plant.num_positions()
        self._pose_port = self.DeclareAbstractInputPort("X_WG_desired", AbstractValue.Make(RigidTransform()))
        # [q, u_n, u_n1, samples, status]: read and written only by the methods below.
        self._state_index = self.DeclareDiscreteState(
            np.concatenate([np.zeros(3 * n), [0.0, float(int(_SOLVED))]]))
        self.DeclareVectorOutputPort("desired_state", 2 * n, self._calc_desired_state,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareAbstractOutputPort("command_state", lambda: AbstractValue.Make(self._unpack(
            np.concatenate([np.zeros(3 * n), [0.0, float(int(_SOLVED))]]))), self._calc_command_state,
            prerequisites_of_calc={self.xd_ticket()})
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)

    @property
    def period_s(self) -> float:
        return self._period_s

    # -- the math ---------------------------------------------------------------------

    def step(self, state: ArmCommandState, X_WG_desired: RigidTransform) -> ArmCommandState:
        """One update of the chain: a differential-IK step from ``state.q`` towards
        ``X_WG_desired`` (no move if the solver finds no solution), and the derivative's
        sample of ``state.q``."""
        self._plant.SetPositions(self._robot_context, state.q)
        result = DoDifferentialInverseKinematics(self._plant, self._robot_context, X_WG_desired,
                                                 self._plant.world_frame(), self._frame_G, self._params)
        if result.status == _NO_SOLUTION:
            q = state.q.copy()
        else:
            q = state.q + self._period_s * np.asarray(result.joint_velocities).reshape(-1)
        return ArmCommandState(q, state.q.copy(), state.u_n, state.samples + 1.0, result.status)

    def velocity(self, state: ArmCommandState) -> np.ndarray:
        """The derivative's output: the commanded joint velocities."""
        if state.samples < 2.0:
            return np.zeros(self._n)
        return (state.u_n - state.u_n1) / self._period_s

    # -- the state --------------------------------------------------------------------

    def set_initial_position(self, context, q: np.ndarray) -> None:
        """Start at rest at joint positions ``q``."""
        q = np.asarray(q, dtype=float)
        self.set_command_state(context, ArmCommandState(q, q, q, 2.0))

    def set_command_state(self, context, state: ArmCommandState) -> None:
        """Put the chain at ``state`` (this system's own context, or a root context's)."""
        context.SetDiscreteState(self._state_index, self._pack(state))

    def _pack(self, state: ArmCommandState) -> np.ndarray:
        return np.concatenate([state.q, state.u_n, state.u_n1, [state.samples, float(int(state.status))]])

    def _unpack(self, x: np.ndarray) -> ArmCommandState:
        n = self._n
        x = np.array(x, dtype=float)
        return ArmCommandState(x[:n], x[n:2 * n], x[2 * n:3 * n], float(x[3 * n]),
                               DifferentialInverseKinematicsStatus(int(x[3 * n + 1])))

    # -- Drake adapters ---------------------------------------------------------------

    def _state(self, context) -> ArmCommandState:
        return self._unpack(context.get_discrete_state(self._state_index).value())

    def _update(self, context, discrete_state):
        before = self._state(context)
        after = self.step(before, self._pose_port.Eval(context))
        if after.status != before.status:  # as Drake's integrator logs it
            _log.warning("differential IK %s at time %.3f s", {
                _SOLVED: "started finding solutions again",
                _NO_SOLUTION: "started returning status: no solution"}.get(
                    after.status, "started returning status: stuck"), context.get_time())
        discrete_state.set_value(self._state_index, self._pack(after))

    def _calc_desired_state(self, context, output: BasicVector):
        state = self._state(context)
        output.SetFromVector(np.concatenate([state.q, self.velocity(state)]))

    def _calc_command_state(self, context, output):
        output.set_value(self._state(context))


__all__ = ["ArmCommand", "ArmCommandState"]
