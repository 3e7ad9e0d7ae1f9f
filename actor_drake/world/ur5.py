"""The UR5 (CB series) arm: model file, base pose, home configuration and joint-level PD.

``add_ur5`` parses ``models/ur5/ur5.urdf`` into a plant, welds its base to the world
and adds the flange frame ``ur5_flange`` where the gripper's frame ``G`` (see
``actor_drake.tactile.layout``) is welded, with ``+z`` pointing out of the flange.

The arm is position-controlled the way a UR controller behaves: each joint actuator
carries in-plant PD gains, so ``plant.get_desired_state_input_port(ur5)`` takes the
desired joint positions and velocities, and gravity is disabled on the arm's model
instance, which acts as perfect gravity compensation (the payload on the flange still
weighs on the joints; the stiff gains hold it). Both need a discrete plant with one of
the SAP-family contact approximations (``lagged``, ``similar``, ``sap``).

The base stands on the table top (z = 0) at ``UR5_BASE_POSITION_W``, 0.40 m behind the
origin along -x, turned so that the arm reaches out along +x. With the gripper pointing
down (tool-centre point 0.205 m below the flange) and at any yaw, tool-centre points
within 0.25 m of the origin horizontally are reachable from the table top up to 0.3 m
above it, and up to 0.4 m above it on the near half (x <= 0.1 m); see the tests.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: Repository-level ``models/`` directory.
MODELS_DIR = Path(__file__).resolve().parents[2] / "models"
UR5_URDF = MODELS_DIR / "ur5" / "ur5.urdf"

UR5_JOINT_NAMES = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
UR5_BASE_LINK = "base_link"
UR5_FLANGE_FRAME = "ur5_flange"
#: The flange frame in wrist_3_link (the UR's ``tool0``): 0.0823 m out along the link's
#: y, with z along that axis (roll of -90 deg about x).
P_WRIST3_FLANGE = (0.0, 0.0823, 0.0)
RPY_WRIST3_FLANGE = (-np.pi / 2, 0.0, 0.0)

#: Base position on the table top (metres, world frame); the base is not rotated.
UR5_BASE_POSITION_W = (-0.40, 0.0, 0.0)

#: Elbow-up home with the flange at (-0.1, 0, 0.7) m, its z pointing straight down and
#: its x along world x (radians, in ``UR5_JOINT_NAMES`` order).
UR5_HOME_Q = np.array([-0.3724, -1.7884, 1.0001, -0.7825, -1.5708, -1.9432])
P_W_FLANGE_HOME = (-0.1, 0.0, 0.7)

#: Effort limits from the UR5 data sheet (N m), as in the URDF.
UR5_EFFORT_LIMITS_NM = np.array([150.0, 150.0, 150.0, 28.0, 28.0, 28.0])
#: Joint speed limit (rad/s), 180 deg/s on every joint.
UR5_VELOCITY_LIMITS_RAD_S = np.full(6, 3.15)


@dataclass(frozen=True)
class Ur5PdGains:
    """In-plant joint PD gains: torque = kp (q_d - q) + kd (v_d - v), clipped to the effort limit.

    Stiff enough that a 1 kg payload sags well under a millimetre at the tool; the solver
    treats in-plant PD implicitly, so these are stable at a 1 ms step.
    """

    kp_nm_per_rad: tuple[float, ...] = (8000.0, 8000.0, 6000.0, 1500.0, 1500.0, 1500.0)
    kd_nms_per_rad: tuple[float, ...] = (400.0, 400.0, 250.0, 30.0, 30.0, 30.0)


def default_X_WBase():
    """The base pose ``X_WBase`` used when ``add_ur5`` is given none."""
    from pydrake.math import RigidTransform

    return RigidTransform(np.asarray(UR5_BASE_POSITION_W, dtype=float))


def add_ur5(plant, parser, X_WBase=None, gains: Ur5PdGains | None = None):
    """Add the UR5 to an unfinalised ``plant`` through ``parser``; return its ModelInstanceIndex.

    Welds ``base_link`` to the world at ``X_WBase`` (a RigidTransform, default
    ``default_X_WBase()``), adds the ``ur5_flange`` frame, sets the PD gains on the six
    actuators (declared by the URDF's transmissions, with the effort limits) and turns
    gravity off for the arm's model instance.
    """
    from pydrake.math import RigidTransform, RollPitchYaw
    from pydrake.multibody.tree import FixedOffsetFrame, PdControllerGains

    gains = gains or Ur5PdGains()
    (ur5,) = parser.AddModels(str(UR5_URDF))
    X_WBase = default_X_WBase() if X_WBase is None else X_WBase
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(UR5_BASE_LINK, ur5), X_WBase)
    wrist3 = plant.GetBodyByName("wrist_3_link", ur5)
    plant.AddFrame(FixedOffsetFrame(
        UR5_FLANGE_FRAME, wrist3.body_frame(),
        RigidTransform(RollPitchYaw(*RPY_WRIST3_FLANGE), np.asarray(P_WRIST3_FLANGE))))
    for index, name in enumerate(UR5_JOINT_NAMES):
        joint = plant.GetJointByName(name, ur5)
        # The URDF names each joint's actuator after it ("elbow_joint" -> "elbow_motor").
        actuator = plant.GetJointActuatorByName(name.replace("_joint", "_motor"), ur5)
        actuator.set_controller_gains(PdControllerGains(
            p=gains.kp_nm_per_rad[index], d=gains.kd_nms_per_rad[index]))
        joint.set_default_angle(UR5_HOME_Q[index])
    plant.set_gravity_enabled(ur5, False)
    return ur5
