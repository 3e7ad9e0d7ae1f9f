"""Tactile pose and scale estimation: the TIQF of ACTOR and its ICP / Sparse ICP
baselines. Pure NumPy / SciPy; the Drake system is in ``actor_drake.estimation.system``.
Estimates map model points into the scene as ``s = R (S * o) + t``."""

from actor_drake.estimation.common import PoseEstimate
from actor_drake.estimation.initialization import FreeSpace, GlobalInitConfig
from actor_drake.estimation.icp import IcpConfig, SparseIcpConfig, estimate_pose_icp, estimate_pose_sparse_icp
from actor_drake.estimation.methods import METHODS, estimate_pose
from actor_drake.estimation.tiqf import TiqfConfig, estimate_pose_tiqf, estimate_pose_tiqf_instance

__all__ = [
    "METHODS",
    "FreeSpace",
    "GlobalInitConfig",
    "IcpConfig",
    "PoseEstimate",
    "SparseIcpConfig",
    "TiqfConfig",
    "estimate_pose",
    "estimate_pose_icp",
    "estimate_pose_sparse_icp",
    "estimate_pose_tiqf",
    "estimate_pose_tiqf_instance",
]
