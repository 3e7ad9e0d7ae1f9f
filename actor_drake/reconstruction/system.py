"""``ReconstructionSystem``: a Drake LeafSystem adapter over :func:`reconstruct` (or GPIS).

Ports:
  input  ``tactile_points``   abstract ``(N, 3)`` float array, metres, world frame
  output ``reconstruction``   abstract ``(2048, 3)`` float array (``(0, 3)`` until the first
                              reconstruction)
  output ``source_points``    the tactile cloud the current reconstruction was made from

The reconstruction is held in abstract state and recomputed in an unrestricted update, per
step and on forced publish of the update (``ForcedUnrestrictedUpdate``), only when the input
cloud has more than ``n_min`` points and differs from the cloud of the last reconstruction;
the network is therefore run once per new tactile measurement, not once per time step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import EventStatus, LeafSystem

from actor_drake.errors import ConfigError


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


@dataclass(frozen=True, eq=False)
class _Reconstructed:
    """The system's state: the cloud the reconstruction was made from, and the reconstruction.
    Immutable, so a copy is the object itself (Drake copies the state at every step)."""

    source: np.ndarray
    points: np.ndarray

    def __deepcopy__(self, memo):
        return self


class ReconstructionSystem(LeafSystem):
    def __init__(self, config: ReconstructionSystemConfig | None = None):
        super().__init__()
        self._config = config or ReconstructionSystemConfig()
        if self._config.method not in ("actor", "gpis"):
            raise ConfigError(f"reconstruction method must be 'actor' or 'gpis', got {self._config.method!r}")
        if self._config.n_min < 0:
            raise ConfigError(f"n_min must be non-negative, got {self._config.n_min}")
        empty = np.zeros((0, 3))
        self._input = self.DeclareAbstractInputPort("tactile_points", AbstractValue.Make(empty))
        self._state = self.DeclareAbstractState(AbstractValue.Make(_Reconstructed(empty, empty)))
        self.DeclareAbstractOutputPort(
            "reconstruction", lambda: AbstractValue.Make(empty), self._calc_reconstruction,
            prerequisites_of_calc={self.abstract_state_ticket(self._state)})
        self.DeclareAbstractOutputPort(
            "source_points", lambda: AbstractValue.Make(empty), self._calc_source,
            prerequisites_of_calc={self.abstract_state_ticket(self._state)})
        self.DeclarePerStepUnrestrictedUpdateEvent(self._update)
        self.DeclareForcedUnrestrictedUpdateEvent(self._update)

    def _reconstruct(self, cloud: np.ndarray) -> np.ndarray:
        if self._config.method == "gpis":
            from actor_drake.reconstruction.gpis import gpis_reconstruct

            return gpis_reconstruct(cloud)
        from actor_drake.reconstruction.inference import reconstruct

        return reconstruct(cloud, category=self._config.category, weights=self._config.weights,
                           floor_z_m=self._config.floor_z_m)

    def _update(self, context, state) -> EventStatus:
        cloud = np.asarray(self._input.Eval(context), dtype=np.float64).reshape(-1, 3)
        last = context.get_abstract_state(self._state).get_value()
        if len(cloud) <= self._config.n_min or np.array_equal(cloud, last.source):
            return EventStatus.DidNothing()
        state.get_mutable_abstract_state(self._state).set_value(_Reconstructed(cloud.copy(), self._reconstruct(cloud)))
        return EventStatus.Succeeded()

    def _calc_reconstruction(self, context, output) -> None:
        output.set_value(context.get_abstract_state(self._state).get_value().points)

    def _calc_source(self, context, output) -> None:
        output.set_value(context.get_abstract_state(self._state).get_value().source)


__all__ = ["ReconstructionSystem", "ReconstructionSystemConfig"]
