"""The NbtPlanner system: a thin Drake adapter over a planning strategy.

Ports:

- input ``action_result`` (abstract): the latest :class:`~actor_drake.actions.types.ActionResult`
  of the executor, or None before the first one. Each result is consumed once, recognised
  by the ``action_id`` it echoes.
- output ``next_action`` (abstract): the action to run next (a TouchAction or PinchAction),
  stamped with ``action_id`` = the number of the decision that made it (1, 2, ...).
- output ``occupancy`` (abstract): a copy of the current
  :class:`~actor_drake.planning.occupancy.OccupancyGrid` (for Meshcat and evaluation).
- output ``num_decisions`` (vector, size 1): how many actions have been planned so far (the
  ``action_id`` of ``next_action``).
- output ``gain_log`` (abstract): a tuple with each consumed result's
  :class:`~actor_drake.planning.gain_calibration.GainRecord` (predicted and realised gain), in order.

Everything the planner remembers (the strategy with its grid, the random generator, the
planned action, which result was consumed last) is one abstract state value. The first action
is planned in an initialization event; a periodic unrestricted update (every
``update_period_s``, default 50 ms: negligible latency next to actions that take seconds,
while every check costs Drake a copy of the state) consumes a new result, updates the grid
and plans the next action.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from actor_drake.actions.types import ActionResult, PinchAction, TouchAction, stamped
from actor_drake.errors import ConfigError
from actor_drake.planning.occupancy import BoundingBox2D
from actor_drake.planning.planner import Planner, PlannerConfig, make_planner
from actor_drake.values import SharedOnCopy


@dataclass
class PlannerState(SharedOnCopy):
    """The NbtPlanner's abstract state. Never changed in place: an update changes a
    :meth:`copy`, so the copies Drake makes of the state at every check (deep copies by
    default) can be the object itself."""

    planner: Planner
    rng: np.random.Generator
    next_action: TouchAction | PinchAction | None = None
    num_decisions: int = 0
    #: ``action_id`` of the result consumed last.
    last_result_id: int | None = None

    def copy(self) -> "PlannerState":
        """An independent copy (the planner with its grid, and the generator, copied)."""
        return PlannerState(copy.deepcopy(self.planner), copy.deepcopy(self.rng), self.next_action,
                            self.num_decisions, self.last_result_id)


class NbtPlanner(LeafSystem):
    """Chooses tactile actions with the configured strategy (nbt, uniform or random)."""

    def __init__(self, config: PlannerConfig, bbox, *, update_period_s: float = 0.05):
        super().__init__()
        if not (np.isfinite(update_period_s) and update_period_s > 0):
            raise ConfigError(f"planner update period must be positive, got {update_period_s!r}")
        self._config = config
        self._bbox = BoundingBox2D.coerce(bbox)
        initial = PlannerState(planner=make_planner(self._config, self._bbox), rng=np.random.default_rng(self._config.seed))

        self.DeclareAbstractInputPort("action_result", AbstractValue.Make(None))
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(initial))
        state_ticket = {self.abstract_state_ticket(self._state_index)}
        self.DeclareAbstractOutputPort("next_action", lambda: AbstractValue.Make(None), self._calc_next_action,
                                       prerequisites_of_calc=state_ticket)
        self.DeclareAbstractOutputPort("occupancy", lambda: AbstractValue.Make(initial.planner.grid.copy()),
                                       self._calc_occupancy, prerequisites_of_calc=state_ticket)
        self.DeclareVectorOutputPort("num_decisions", 1, self._calc_num_decisions, prerequisites_of_calc=state_ticket)
        self.DeclareAbstractOutputPort("gain_log", lambda: AbstractValue.Make(()), self._calc_gain_log,
                                       prerequisites_of_calc=state_ticket)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._plan_first_action)
        self.DeclarePeriodicUnrestrictedUpdateEvent(update_period_s, 0.0, self._consume_result)

    @property
    def config(self) -> PlannerConfig:
        return self._config

    def get_state(self, context) -> PlannerState:
        """The planner's state in ``context`` (read only: copy it before changing anything)."""
        return context.get_abstract_state(self._state_index).get_value()

    def _plan_first_action(self, context, state):
        current = self.get_state(context).copy()
        if current.next_action is not None:
            return EventStatus.DidNothing()
        current.num_decisions += 1
        current.next_action = stamped(current.planner.next_action(current.rng), current.num_decisions)
        state.get_mutable_abstract_state(self._state_index).set_value(current)
        return EventStatus.Succeeded()

    def _consume_result(self, context, state):
        port = self.get_input_port(0)
        result = port.Eval(context) if port.HasValue(context) else None
        if result is None:
            return EventStatus.DidNothing()
        if not isinstance(result, ActionResult):
            return EventStatus.Failed(self, f"action_result must hold an ActionResult or None, got {type(result).__name__}")
        previous = self.get_state(context)
        if result.action.action_id is None:
            return EventStatus.Failed(self, "action_result's action carries no action_id")
        if result.action.action_id == previous.last_result_id:
            return EventStatus.DidNothing()
        current = previous.copy()
        current.planner.update(result)
        current.last_result_id = result.action.action_id
        current.num_decisions += 1
        current.next_action = stamped(current.planner.next_action(current.rng), current.num_decisions)
        state.get_mutable_abstract_state(self._state_index).set_value(current)
        return EventStatus.Succeeded()

    def _calc_next_action(self, context, output):
        output.set_value(self.get_state(context).next_action)

    def _calc_occupancy(self, context, output):
        output.set_value(self.get_state(context).planner.grid.copy())

    def _calc_gain_log(self, context, output):
        output.set_value(tuple(getattr(self.get_state(context).planner, "gain_log", ())))

    def _calc_num_decisions(self, context, output: BasicVector):
        output.SetAtIndex(0, float(self.get_state(context).num_decisions))
