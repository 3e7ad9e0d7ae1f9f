"""``ReconstructionSystem``: a Drake LeafSystem adapter over :func:`reconstruct` (or GPIS).

Ports:
  input  ``tactile_points``   abstract ``(N, 3)`` float array, metres, world frame
  output ``reconstruction``   abstract ``(2048, 3)`` float array; ``(0, 3)`` while the cloud
                              has ``n_min`` points or fewer

The reconstruction is a cached output computed from the input alone: Drake computes it when
it is first evaluated after the cloud changed (the network runs once per new tactile
measurement that someone reads, never per time step) and keeps it until the cloud changes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from actor_drake.errors import ConfigError
from actor_drake.names import RECONSTRUCTION_METHODS

@dataclass(frozen=True)
class ReconstructionSystemConfig:
    """When and how the system reconstructs."""

    #: Reconstruct only once the cloud has MORE than this many points (the paper's N_min).
    n_min: int = 20
    #: "actor" (the network) or "gpis" (the baseline).
    method: str = "actor"
    #: Object category passed to the network (None: unknown).
    category: str | None = None
    #: Weights file; None means the shipped weights.
    weights: str | None = None
    #: Height of the table top in W, the plane the object rests on (metres); the network
    #: normalises down to it (see reconstruction.inference.reconstruct). None: unknown.
    floor_z_m: float | None = 0.0
    #: See reconstruction.inference.reconstruct (None: the module defaults, which are off).
    canonical_aspect: bool | None = None
    yaw_hypotheses: int | None = None


class ReconstructionSystem(LeafSystem):
    def __init__(self, config: ReconstructionSystemConfig | None = None):
        super().__init__()
        self._config = config or ReconstructionSystemConfig()
        if self._config.method not in RECONSTRUCTION_METHODS:
            raise ConfigError(f"reconstruction method must be one of {', '.join(RECONSTRUCTION_METHODS)}, "
                              f"got {self._config.method!r}")
        if self._config.n_min < 0:
            raise ConfigError(f"n_min must be non-negative, got {self._config.n_min}")
        empty = np.zeros((0, 3))
        self._input = self.DeclareAbstractInputPort("tactile_points", AbstractValue.Make(empty))
        self.DeclareAbstractOutputPort(
            "reconstruction", lambda: AbstractValue.Make(empty), self._calc_reconstruction,
            prerequisites_of_calc={self.input_port_ticket(self._input.get_index())})

    @property
    def config(self) -> ReconstructionSystemConfig:
        return self._config

    def _calc_reconstruction(self, context, output) -> None:
        cloud = np.asarray(self._input.Eval(context), dtype=np.float64).reshape(-1, 3)
        output.set_value(reconstruct_cloud(cloud, self._config))


def reconstruct_cloud(cloud: np.ndarray, config: ReconstructionSystemConfig) -> np.ndarray:
    """What the system outputs for a tactile ``cloud`` ``(N, 3)``: its reconstruction by
    ``config.method``, or ``(0, 3)`` while it has ``config.n_min`` points or fewer."""
    if len(cloud) <= config.n_min:
        return np.zeros((0, 3))
    if config.method == "gpis":
        from actor_drake.reconstruction.gpis import gpis_reconstruct

        return gpis_reconstruct(cloud)
    from actor_drake.reconstruction.inference import reconstruct

    return reconstruct(cloud, category=config.category, weights=config.weights, floor_z_m=config.floor_z_m,
                       canonical_aspect=config.canonical_aspect, yaw_hypotheses=config.yaw_hypotheses)


__all__ = ["ReconstructionSystem", "ReconstructionSystemConfig", "reconstruct_cloud"]
