"""The tactile point cloud: the contact points of every finished action, in order.

``TactileCloudAccumulator`` ports:

- input ``action_result`` (abstract): the executor's latest ActionResult, or None.
  Each result is consumed once, recognised by the ``action_id`` it echoes.
- output ``tactile_points`` (abstract ``(N, 3)``, metres, W) and ``tactile_normals``.
- output ``results`` (abstract tuple of every consumed ActionResult).
- output ``num_actions`` (vector, size 1): how many results have been consumed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from actor_drake.actions.types import ActionResult
from actor_drake.values import SharedOnCopy


@dataclass(frozen=True)
class TactileCloud(SharedOnCopy):
    """Immutable accumulated cloud (cheap to copy as Drake state)."""

    points_W: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    normals_W: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    results: tuple[ActionResult, ...] = ()

    @property
    def last_action_id(self) -> int | None:
        return self.results[-1].action.action_id if self.results else None

    def with_result(self, result: ActionResult) -> "TactileCloud":
        points = np.asarray(result.contact_points_W, dtype=float).reshape(-1, 3)
        normals = np.asarray(result.contact_normals_W, dtype=float).reshape(-1, 3)
        return TactileCloud(
            points_W=np.concatenate([self.points_W, points]),
            normals_W=np.concatenate([self.normals_W, normals]),
            results=self.results + (result,),
        )


class TactileCloudAccumulator(LeafSystem):
    def __init__(self, update_period_s: float = 0.01):
        super().__init__()
        self._input = self.DeclareAbstractInputPort("action_result", AbstractValue.Make(None))
        self._state = self.DeclareAbstractState(AbstractValue.Make(TactileCloud()))
        ticket = {self.abstract_state_ticket(self._state)}
        self.DeclareAbstractOutputPort("tactile_points", lambda: AbstractValue.Make(np.zeros((0, 3))),
                                       lambda c, o: o.set_value(self.cloud(c).points_W), prerequisites_of_calc=ticket)
        self.DeclareAbstractOutputPort("tactile_normals", lambda: AbstractValue.Make(np.zeros((0, 3))),
                                       lambda c, o: o.set_value(self.cloud(c).normals_W), prerequisites_of_calc=ticket)
        self.DeclareAbstractOutputPort("results", lambda: AbstractValue.Make(()),
                                       lambda c, o: o.set_value(self.cloud(c).results), prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("num_actions", 1, self._calc_count, prerequisites_of_calc=ticket)
        self.DeclarePeriodicUnrestrictedUpdateEvent(update_period_s, 0.0, self._consume)

    def cloud(self, context) -> TactileCloud:
        return context.get_abstract_state(self._state).get_value()

    def _consume(self, context, state) -> EventStatus:
        result = self._input.Eval(context) if self._input.HasValue(context) else None
        if result is None:
            return EventStatus.DidNothing()
        if not isinstance(result, ActionResult):
            return EventStatus.Failed(self, f"action_result must be an ActionResult, got {type(result).__name__}")
        if result.action.action_id is None:
            return EventStatus.Failed(self, "action_result's action carries no action_id")
        cloud = self.cloud(context)
        if result.action.action_id == cloud.last_action_id:
            return EventStatus.DidNothing()
        state.get_mutable_abstract_state(self._state).set_value(cloud.with_result(result))
        return EventStatus.Succeeded()

    def _calc_count(self, context, output: BasicVector) -> None:
        output.SetAtIndex(0, float(len(self.cloud(context).results)))
