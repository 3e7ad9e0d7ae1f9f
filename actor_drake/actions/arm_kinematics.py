"""The arm's kinematic model for planning and for the arm's command chain (actions.arm_command).

A control plant holds the UR5 alone: the gripper is rigid on the flange and its frame
G coincides with ``ur5_flange`` (the world builder welds it there), so G is the
end-effector frame. :func:`diff_ik_parameters` gives the limits that both the
simulated command chain and the pre-execution check use: joint position and velocity
limits, and the tool's translational speed capped at the paper's 250 mm/s.

:meth:`ArmKinematics.track` runs differential IK kinematically along a planned
:class:`~actor_drake.actions.motion.CartesianPath` (coarser step than the
simulation) and reports whether it stays on the line: the reachability check an
action must pass before it is executed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import (DifferentialInverseKinematicsParameters,
                                                  DifferentialInverseKinematicsStatus,
                                                  DoDifferentialInverseKinematics)
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from actor_drake.actions.motion import CartesianPath, GripperPose, MotionConfig
from actor_drake.world.ur5 import (UR5_FLANGE_FRAME, UR5_HOME_Q, UR5_VELOCITY_LIMITS_RAD_S,
                                   add_ur5)


def to_rigid_transform(pose: GripperPose) -> RigidTransform:
    return RigidTransform(RotationMatrix(pose.rotation), pose.p_WG)


def diff_ik_parameters(plant: MultibodyPlant, time_step_s: float,
                       config: MotionConfig = MotionConfig()) -> DifferentialInverseKinematicsParameters:
    """Differential-IK limits of the UR5 control ``plant`` (see the module docstring)."""
    n = plant.num_positions()
    params = DifferentialInverseKinematicsParameters(n, plant.num_velocities())
    params.set_time_step(time_step_s)
    params.set_nominal_joint_position(UR5_HOME_Q)
    # Keep a small margin inside the joint ranges so that the PD never rides a limit.
    margin = 0.02
    params.set_joint_position_limits((plant.GetPositionLowerLimits() + margin,
                                      plant.GetPositionUpperLimits() - margin))
    params.set_joint_velocity_limits((-UR5_VELOCITY_LIMITS_RAD_S, UR5_VELOCITY_LIMITS_RAD_S))
    speed = config.max_speed_m_per_s
    params.set_end_effector_translational_velocity_limits(np.full(3, -speed), np.full(3, speed))
    params.set_end_effector_angular_speed_limit(config.max_yaw_rate_rad_per_s)
    return params


@dataclass(frozen=True)
class TrackResult:
    ok: bool
    reason: str
    q_end: np.ndarray
    #: Largest distance between the planned and the tracked tool position (metres).
    max_error_m: float


class ArmKinematics:
    """UR5 control plant with the gripper frame G on the flange (see the module docstring)."""

    def __init__(self, X_WBase: RigidTransform | None = None, config: MotionConfig = MotionConfig()):
        self.plant = MultibodyPlant(time_step=0.0)
        self.model_instance = add_ur5(self.plant, Parser(self.plant), X_WBase)
        self.plant.Finalize()
        self.frame_G = self.plant.GetFrameByName(UR5_FLANGE_FRAME)
        self.config = config
        self._context = self.plant.CreateDefaultContext()

    def X_WG(self, q: np.ndarray) -> np.ndarray:
        """Forward kinematics: the 4x4 pose of G for joint angles ``q``."""
        self.plant.SetPositions(self._context, q)
        return self.frame_G.CalcPoseInWorld(self._context).GetAsMatrix4()

    def track(self, q0: np.ndarray, path: CartesianPath, time_step_s: float = 0.01,
              tolerance_m: float = 0.003, *, samples: list | None = None) -> TrackResult:
        """Follow ``path`` by differential IK from ``q0``; fail if it strays by ``tolerance_m``
        or if the solver reports no solution or gets stuck (a limit or a singularity).
        ``samples``, if given, receives ``(time after the path's start, q)`` at every step,
        the start included (the joint path a kinematic execution follows)."""
        params = diff_ik_parameters(self.plant, time_step_s, self.config)
        q = np.asarray(q0, dtype=float).copy()
        v = np.zeros_like(q)
        max_error = 0.0
        steps = int(np.ceil(path.duration_s / time_step_s)) + 1
        if samples is not None:
            samples.append((0.0, q.copy()))
        for k in range(1, steps + 1):
            target = path.pose_at(path.t0_s + min(k * time_step_s, path.duration_s))
            self.plant.SetPositions(self._context, q)
            self.plant.SetVelocities(self._context, v)
            result = DoDifferentialInverseKinematics(
                self.plant, self._context, to_rigid_transform(target), self.frame_G, params)
            if result.status != DifferentialInverseKinematicsStatus.kSolutionFound:
                return TrackResult(False, f"differential IK {result.status.name[1:]} on the way to "
                                   f"{np.round(target.p_WG, 3).tolist()}", q, max_error)
            v = np.asarray(result.joint_velocities).reshape(-1)
            q = q + v * time_step_s
            if samples is not None:
                samples.append((min(k * time_step_s, path.duration_s), q.copy()))
            p = self.X_WG(q)[:3, 3]
            max_error = max(max_error, float(np.linalg.norm(p - target.p_WG)))
            if max_error > tolerance_m and k * time_step_s >= 0.05:
                return TrackResult(False, f"the arm cannot follow the line near "
                                   f"{np.round(target.p_WG, 3).tolist()} (off by "
                                   f"{1000 * max_error:.0f} mm: out of reach or near a singularity)",
                                   q, max_error)
        return TrackResult(True, "", q, max_error)
