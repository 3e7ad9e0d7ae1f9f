"""``TiqfEstimator``: the pose (and scale) estimator as a Drake LeafSystem, a thin
adapter over ``actor_drake.estimation.methods.estimate_pose``."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from actor_drake.errors import ConfigError
from actor_drake.estimation.common import PoseEstimate
from actor_drake.estimation.icp import IcpConfig, SparseIcpConfig
from actor_drake.estimation.initialization import FreeSpace, GlobalInitConfig
from actor_drake.estimation.methods import METHODS, estimate_pose
from actor_drake.estimation.tiqf import TiqfConfig


@dataclass(frozen=True)
class EstimatorConfig:
    """Which estimator the system runs, and with what settings.

    Attributes:
        method: ``tiqf`` (the paper's), ``icp`` or ``sparse-icp`` (its baselines).
        estimate_scale: category level (per-axis scale; the model is a reconstruction)
            or instance level (unit scale; the model is the known object).
        tiqf, icp, sparse_icp: each method's own parameters.
        initialization: the global search in front of the method (None: a local
            refinement from the initial pose only).
        support_z_m: height of the table the object stands on (world z), if known:
            the search rests its starts on it.
    """

    method: str = "tiqf"
    estimate_scale: bool = True
    tiqf: TiqfConfig = field(default_factory=TiqfConfig)
    icp: IcpConfig = field(default_factory=IcpConfig)
    sparse_icp: SparseIcpConfig = field(default_factory=SparseIcpConfig)
    initialization: GlobalInitConfig | None = field(default_factory=GlobalInitConfig)
    support_z_m: float | None = None

    def __post_init__(self):
        if self.method not in METHODS:
            raise ConfigError(f"unknown pose estimation method {self.method!r}; choose one of {sorted(METHODS)}")
        if self.initialization is not None and not isinstance(self.initialization, GlobalInitConfig):
            raise ConfigError(f"initialization must be a GlobalInitConfig or None, got {type(self.initialization).__name__}")

    def method_config(self):
        return {"tiqf": self.tiqf, "icp": self.icp, "sparse-icp": self.sparse_icp}[self.method]


class TiqfEstimator(LeafSystem):
    """Estimates the pose and scale of the object cloud in the tactile cloud.

    Input ports:
        scene_points: abstract (N, 3) array, the tactile point cloud (world frame).
        model_points: abstract (M, 3) array, the object cloud in its own frame (a known
            model, or the reconstruction).
        initial_pose: abstract PoseEstimate, optional: the starting pose (when not
            connected, identity rotation with the centroids aligned).
        occupancy: abstract OccupancyGrid (the planner's) or None, optional: its
            cells swept free score the candidate poses (``FreeSpace.from_occupancy``).
    Output port:
        pose_estimate: abstract PoseEstimate, ``s = R (S * o) + t``.

    The estimate is computed when the output is evaluated (and cached by Drake until an
    input changes). Degenerate clouds raise EstimationError.
    """

    def __init__(self, config: EstimatorConfig = EstimatorConfig()):
        super().__init__()
        self._config = config
        empty = np.zeros((0, 3))
        self._scene_port = self.DeclareAbstractInputPort("scene_points", AbstractValue.Make(empty))
        self._model_port = self.DeclareAbstractInputPort("model_points", AbstractValue.Make(empty))
        self._initial_port = self.DeclareAbstractInputPort(
            "initial_pose", AbstractValue.Make(PoseEstimate(np.eye(3), np.zeros(3))))
        self._occupancy_port = self.DeclareAbstractInputPort("occupancy", AbstractValue.Make(None))
        self.DeclareAbstractOutputPort(
            "pose_estimate", lambda: AbstractValue.Make(PoseEstimate(np.eye(3), np.zeros(3))), self._calc_pose)

    @property
    def config(self) -> EstimatorConfig:
        return self._config

    def _calc_pose(self, context, output):
        initial = {}
        if self._initial_port.HasValue(context):
            pose = self._initial_port.Eval(context)
            initial = {"initial_rotation": pose.rotation, "initial_translation": pose.translation,
                       "initial_scale": pose.scale}
        grid = self._occupancy_port.Eval(context) if self._occupancy_port.HasValue(context) else None
        estimate = estimate_pose(self._scene_port.Eval(context), self._model_port.Eval(context),
                                 self._config.method, self._config.estimate_scale,
                                 self._config.method_config(), **initial,
                                 initialization=self._config.initialization,
                                 free_space=None if grid is None else FreeSpace.from_occupancy(grid),
                                 support_z_m=self._config.support_z_m)
        output.set_value(estimate)
