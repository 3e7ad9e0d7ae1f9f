"""Whether the arm can explore the object at all, known before any simulation from the
object's bounding box: every touch and pinch is planned with the gripper pointing down
around that box, and every transit that cannot go straight passes over it
(:func:`~actor_drake.actions.motion.safe_height`). An object whose box the arm cannot
reach, or that is too tall for the gripper to pass over, would have every proposed action
rejected ("unreachable", "no collision-free transit") after the world is built; here it is a
one-line :class:`~actor_drake.errors.ConfigError` instead.

The reach is the UR5's, by inverse kinematics with the gripper pointing down (at any of a
few yaws), at the corners of the box's footprint: at the lowest fingertip height of a
touch, and at the fingertip height of a pass over the box.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from actor_drake.actions.motion import MotionConfig
from actor_drake.errors import ConfigError
from actor_drake.planning.action_space import ActionSpaceConfig

#: The base of the arm on the table (world frame, metres), for messages.
_BASE_XY_M = (-0.40, 0.0)


@dataclass(frozen=True)
class ReachCheck:
    """What the pre-check asks of the arm (metres, radians; the executor's own rules).

    Attributes:
        lowest_tip_m: fingertip height of the lowest touches above the table
            (``ActionSpaceConfig.min_tip_height_m``).
        pass_over_clearance_m: fingertips above the box's top on a pass over it
            (``MotionConfig.clearance_m`` and ``safe_height``'s millimetre).
        yaws_rad: yaws of the gripper tried at each point; one that reaches counts.
        height_tolerance_m: resolution of the highest reachable height in messages.
    """

    lowest_tip_m: float = ActionSpaceConfig.min_tip_height_m
    pass_over_clearance_m: float = MotionConfig.clearance_m + 1e-3
    yaws_rad: tuple[float, ...] = (0.0, np.pi / 4, np.pi / 2, 3 * np.pi / 4)
    height_tolerance_m: float = 0.005


def footprint_corners(lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """The four (x, y) corners (4, 2) of a box's footprint."""
    return np.array([[x, y] for x in (lower[0], upper[0]) for y in (lower[1], upper[1])], dtype=float)


def reach_problem(lower, upper, reachable: Callable[[np.ndarray], bool], check: ReachCheck = ReachCheck()) -> str | None:
    """Why the arm cannot explore an object whose box in W is ``[lower, upper]``, or None.

    ``reachable(p_WT)``: whether the fingertips' centre can be at ``p_WT`` with the gripper
    pointing down. The footprint's corners must be reachable at the lowest touch height
    (else the object is out of reach) and at the height of a pass over its top (else it is
    too tall for the gripper to pass over)."""
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    corners = footprint_corners(lower, upper)
    low_z = lower[2] + check.lowest_tip_m
    for xy in corners:
        if not reachable(np.array([xy[0], xy[1], low_z])):
            return (f"the object is out of the arm's reach: its bounding box's corner at ({xy[0]:.2f}, {xy[1]:.2f}) m "
                    f"cannot be reached with the gripper pointing down (the arm's base is at "
                    f"({_BASE_XY_M[0]:.2f}, {_BASE_XY_M[1]:.2f}) m; objects within 0.25 m of the origin are in reach)")
    over_z = upper[2] + check.pass_over_clearance_m
    for xy in corners:
        if not reachable(np.array([xy[0], xy[1], over_z])):
            highest = highest_reachable_m(xy, reachable, low_z, over_z, check.height_tolerance_m)
            return (f"the object is too tall for the gripper to pass over: its top is {upper[2]:.2f} m above the "
                    f"table, a pass over it needs the fingertips at {over_z:.2f} m, and the arm reaches "
                    f"{highest:.2f} m at its bounding box's corner ({xy[0]:.2f}, {xy[1]:.2f}) m "
                    f"(objects up to about {highest - check.pass_over_clearance_m:.2f} m tall can be explored there)")
    return None


def highest_reachable_m(xy, reachable: Callable[[np.ndarray], bool], low_z: float, high_z: float,
                        tolerance_m: float) -> float:
    """The highest fingertip height reachable above ``xy`` between ``low_z`` (reachable)
    and ``high_z`` (not), by bisection to ``tolerance_m``."""
    while high_z - low_z > tolerance_m:
        middle = 0.5 * (low_z + high_z)
        if reachable(np.array([xy[0], xy[1], middle])):
            low_z = middle
        else:
            high_z = middle
    return low_z


class ArmReach:
    """``reachable(p_WT)`` of the UR5 (at its base in the explore world), by inverse
    kinematics: the fingertips' centre at ``p_WT`` with the gripper pointing down, at any
    of ``yaws_rad``, from the home configuration."""

    def __init__(self, yaws_rad=ReachCheck.yaws_rad):
        from actor_drake.actions.arm_kinematics import ArmKinematics
        from actor_drake.tactile.layout import DEFAULT_GRIPPER

        self._kinematics = ArmKinematics()
        self._context = self._kinematics.plant.CreateDefaultContext()
        self._tip_below_flange_m = DEFAULT_GRIPPER.tcp_z_m
        self._yaws_rad = tuple(yaws_rad)

    def __call__(self, p_WT) -> bool:
        return any(self._reaches(np.asarray(p_WT, dtype=float), yaw) for yaw in self._yaws_rad)

    def _reaches(self, p_WT: np.ndarray, yaw_rad: float) -> bool:
        from pydrake.math import RotationMatrix
        from pydrake.multibody.inverse_kinematics import InverseKinematics
        from pydrake.solvers import Solve

        from actor_drake.world.ur5 import UR5_HOME_Q

        plant, flange = self._kinematics.plant, self._kinematics.frame_G
        R_WF = RotationMatrix.MakeZRotation(yaw_rad) @ RotationMatrix.MakeXRotation(np.pi)  # pointing down
        p_WF = p_WT + R_WF.matrix() @ [0.0, 0.0, -self._tip_below_flange_m]
        ik = InverseKinematics(plant, self._context)
        ik.AddPositionConstraint(flange, np.zeros(3), plant.world_frame(), p_WF, p_WF)
        ik.AddOrientationConstraint(flange, RotationMatrix(), plant.world_frame(), R_WF, 1e-4)
        ik.prog().AddQuadraticErrorCost(np.eye(6), UR5_HOME_Q, ik.q())
        ik.prog().SetInitialGuess(ik.q(), UR5_HOME_Q)
        return bool(Solve(ik.prog()).is_success())


def scenario_object_box_W(scenario) -> tuple[np.ndarray, np.ndarray]:
    """The object's axis-aligned bounding box in W at the scenario's pose, from its mesh
    alone (before any world is built; ``World.object_box_W`` is the same box)."""
    from pydrake.math import RigidTransform, RollPitchYaw

    from actor_drake.world.scene_object import load_object_mesh

    mesh, _ = load_object_mesh(scenario.object)
    X_WO = RigidTransform(RollPitchYaw(np.radians(scenario.object.rpy_deg)), np.asarray(scenario.object.position_m, float))
    vertices = np.asarray(mesh.vertices, dtype=float) @ X_WO.rotation().matrix().T + X_WO.translation()
    return vertices.min(axis=0), vertices.max(axis=0)


def check_reachable(scenario, check: ReachCheck = ReachCheck(), reachable: Callable | None = None) -> None:
    """ConfigError naming why the arm cannot explore the scenario's object (out of reach,
    too tall to pass over), before anything is simulated."""
    lower, upper = scenario_object_box_W(scenario)
    problem = reach_problem(lower, upper, reachable or ArmReach(check.yaws_rad), check)
    if problem is not None:
        raise ConfigError(problem)
