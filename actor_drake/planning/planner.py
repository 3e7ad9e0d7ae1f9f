"""Exploration strategies behind one protocol (:class:`Strategy`): next-best-touch (ACTOR),
uniform, random, a learned policy (:mod:`.learned`) and a user's own class
(:mod:`.strategy_plugins`).

Every built-in strategy keeps the occupancy grid up to date from the results it is given (so
the grid and its entropy can be shown and compared for all of them), but only NBT chooses by
it. A user's strategy may keep its own grid (subclass :class:`GridTrackingStrategy`); if it
does not, :func:`make_planner` keeps one beside it, which the diagram shows and the pose
estimators use.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field, replace
from typing import Protocol

import numpy as np

from actor_drake.actions.types import ActionResult, Outcome, PinchAction, TouchAction
from actor_drake.errors import ConfigError
from actor_drake.names import BUILTIN_STRATEGIES, LEARNED_STRATEGY
from actor_drake.planning.action_space import ActionSpaceConfig, top_probe_pinches
from actor_drake.planning.baselines import bounding_box_patches, patch_action
from actor_drake.planning.gain_calibration import (GainCalibrationConfig, GainRecord, action_signature,
                                                   candidate_factors, region_factors)
from actor_drake.planning.nbt import (MEASUREMENT_MODELS, NbtDecision, choose_next_best_touch, expected_information_gain,
                                      sample_candidates_touches, sample_touches)
from actor_drake.planning.occupancy import BoundingBox2D, OccupancyGrid, OccupancyGridConfig, make_grid
from actor_drake.values import SharedOnCopy

#: What NBT's random start draws (PlannerConfig.init_actions).
INIT_ACTIONS = ("touches", "patches")


#: The planner's grid ends this far above the object's bounding box when its height is
#: known (or found by the top probe). The paper presets a grid height and knows the 2D box;
#: knowing the box's height too keeps a 20-action budget from being spent on the empty
#: space above short objects.
GRID_MARGIN_ABOVE_M = 0.03


@dataclass(frozen=True)
class PlannerConfig(SharedOnCopy):
    """How the next action is chosen (defaults: the paper's, where it gives them).

    ``n_nbt`` (the paper does not give its value) defaults to 100 candidates, 50 touches and
    50 pinches: one decision then takes 10 to 30 ms at 1 cm on a 2-core machine, negligible
    next to the seconds an action takes. Ten times as many candidates find a best candidate
    with about 10 % more expected gain at ten times the cost; ``benchmarks/bench_planning.py``
    prints both, so the trade-off can be rechecked.
    """

    strategy: str = "nbt"
    #: Monte-Carlo candidates per NBT decision (the paper's N_nbt), half touches, half pinches.
    n_nbt: int = 100
    #: Occupancy grid cell edge (the paper's og_res); see OccupancyGridConfig.
    og_res_m: float = 0.01
    p_hit: float = 0.7
    p_miss: float = 0.4
    #: NBT starts with random actions until this many tactile points exist (the paper's 20).
    n_init_points: int = 20
    #: What those random actions are: "touches" from NBT's own candidate sampler (random
    #: heights up to the box's top, aimed at its axis; the paper's "random touches"), or
    #: "patches", the random baseline's actions (the box's 3 cm side and top patches in a
    #: random order, without repeats). "patches" was worse on the nine objects in a
    #: protocol run (``benchmarks/ablate_nbt.py``): on cup_1 it never reached the 20 points.
    init_actions: str = "touches"
    #: Seed of the random generator that the NbtPlanner system keeps in its state.
    seed: int = 0
    #: Preset grid height above the table and margin around the bounding box.
    grid_height_m: float = 0.4
    grid_margin_m: float = 0.02
    #: How a candidate's measurement is predicted: "expected" (over the stop distribution of
    #: each ray alone, the default), "most_likely", or "guarded" (each motion stops at its
    #: pad's first contact, as the executor's do; see nbt). "guarded" gathered more points
    #: but ended level with random on two seeds of the nine objects (``benchmarks/ablate_nbt.py``).
    measurement_model: str = "expected"
    #: Probability above which a cell stops a ray in the "most_likely" model (see sensor_model).
    occupied_threshold: float = 0.5
    #: Cell size of the uniform and random baselines (the 3 cm sensor patch).
    patch_size_m: float = 0.03
    #: The random baseline draws patches without replacement (each patch once, in random
    #: order, before any repeats), so its budget is not spent on touching one patch twice;
    #: True draws each patch independently (uniform with replacement).
    random_with_replacement: bool = False
    #: Where actions may go (standoff, jitter, fingertip clearance, pinch depth).
    action_space: ActionSpaceConfig = field(default_factory=ActionSpaceConfig)
    #: The grid starts with the cells outside the object's 2D bounding box (its margin)
    #: known free: the box is given a priori, so nothing can be there. False: every cell
    #: starts unknown (the paper's p = 0.5), and NBT spends actions sweeping the margin,
    #: whose unknown cells are as much entropy as the box's own.
    free_outside_footprint: bool = True
    #: NBT leaves out candidates within this distance of an action that was blocked by
    #: something no taxel senses and found nothing (see nbt.near_blocked); 0: never (the
    #: paper's rule). A pinch whose fingers' sides land on a bottle's shoulder sweeps its
    #: inner pads through free space only, so the gain that chose it stays, and NBT chose
    #: it again (bottle_2, seed 1: 15 blocked pinches in a row).
    avoid_blocked_radius_m: float = 0.02
    #: The grid learns where a blocked motion met the object (the rays along the leading
    #: pads' lower edges, ending in a hit; ActionResult.blocked_ray_*). False: a blocked
    #: motion's taxel rays only (free up to where it stopped), as the paper's sensor model.
    learn_from_blocked: bool = True
    #: A blocked motion's hits are placed this far back along each ray from where the
    #: executor ends it (3 mm past the pad's rim at the stop). The finger's web, what meets
    #: a shoulder first (nbt's diagnosis on the detergent: 11 of 15 blocked stops), lies
    #: 6 mm behind the pad's face, so 0.009 puts the hit on the web's face. 0: at the rim.
    blocked_hit_setback_m: float = 0.0
    #: The virtual sensor stops a finger's taxel rays where its pad's unsensed lower edge
    #: would enter a cell believed occupied (``occupied_threshold``), as the executor stops
    #: a blocked motion there (nbt.expected_information_gain). Off by default (the paper's
    #: sensor, whose rays sweep their whole length): on bottle_2 (seed 0) it left NBT's
    #: choices as they were, since a pinch's gain there comes from its descent, whose tips
    #: sweep the free space around the neck, more than from its closing.
    blocking_edges: bool = False
    #: Cells at the grid's lower clamp (believed free as firmly as the map can say, such as
    #: the margin outside the footprint) count as free in the "expected" model, as in
    #: "guarded" (nbt.expected_information_gain): False, the paper's expectation, in which a
    #: touch's rays crossing the free margin lose about what they gain in the box.
    free_at_clamp: bool = False
    #: A candidate's rays reach a cell only if the finger's unsensed parts (the strip below a
    #: touch's outer pad, a pinch's closing pad rims) got there first without meeting what
    #: the grid believes occupied (nbt.expected_information_gain's ``body_blocking``): the
    #: gripper body's feasibility against the belief. Off: on the held-out families
    #: (benchmarks/ablate_nbt.py, four seeds) it cut the blocked actions but, counting every
    #: unexplored cell the body crosses on top of the taxels' own, all but stopped NBT
    #: pinching, and ended with a higher final Chamfer than without it (see
    #: ``body_blocking_evidence_only``). False: the paper's sensor model.
    body_blocking: bool = False
    #: With ``body_blocking``, the fingers' upper links are in the gripper's body too: from
    #: the pads' upper edge to the knuckle, their faces 6 mm behind the pads (a touch low on
    #: a cup whose wall flares outwards above it, a pinch under a jug's handle, meet the link
    #: before the pad meets anything). False: the strip below a touch's pad and a pinch's
    #: pad rims alone.
    finger_link_blocking: bool = False
    #: With ``body_blocking``, a cell stops the gripper's body by how far its belief exceeds
    #: the prior (``(p - 0.5) / 0.5``), not by ``p``: unexplored cells, which the taxel rays'
    #: own reach already discounts, do not make a body's path look blocked; a shoulder the
    #: touches have shown does. False: every cell stops it with its probability.
    body_blocking_evidence_only: bool = False
    #: NBT's first action is a pinch whose left fingertip comes straight down on the
    #: footprint's centre (action_space.top_probe_pinches): it finds what is highest there (a
    #: cap, a lid, a vessel's floor), which horizontal touches and enclosing pinches do not
    #: reach. Chosen on the held-out families (benchmarks/ablate_nbt.py): a tactile point
    #: within 5 mm of the true top in every episode against half of them, the final Chamfer
    #: level. False: the paper's random start.
    top_probe: bool = True
    #: A second top probe follows the first, at the middle of one of the footprint's longer
    #: edges: on a vessel it meets the rim, which the centre probe passes inside (there it
    #: finds the floor, or the rim blocks the finger's side). Needs ``top_probe``. On the
    #: held-out families it cost final Chamfer with the true height known, and the height by
    #: touch needs it (35 of 36 episodes reconstructed against 27 with the centre probe alone).
    edge_probe: bool = False
    #: With the object's height not given (``action_space.box_height_m`` unset, the grid at
    #: its preset height), the top probe descends as far as the table allows and its highest
    #: tactile point is taken for the object's height: the grid is refitted to end
    #: ``GRID_MARGIN_ABOVE_M`` above it and the action space told it (:func:`fitted_to_box`),
    #: as the explore job does with the true height. Needs ``top_probe``.
    height_from_probe: bool = False
    #: How NBT corrects its predicted gains by the realised ones (planning.gain_calibration).
    gain_calibration: GainCalibrationConfig = field(default_factory=GainCalibrationConfig)

    def __post_init__(self):
        from actor_drake.planning.strategy_plugins import check_strategy_spec

        check_strategy_spec(self.strategy)  # a built-in name, or a user's class that loads
        if not (isinstance(self.n_nbt, (int, np.integer)) and self.n_nbt >= 2):
            raise ConfigError(f"n_nbt must be an integer of at least 2 (a touch and a pinch), got {self.n_nbt!r}")
        if not (isinstance(self.n_init_points, (int, np.integer)) and self.n_init_points >= 0):
            raise ConfigError(f"n_init_points must be a non-negative integer, got {self.n_init_points!r}")
        if self.init_actions not in INIT_ACTIONS:
            raise ConfigError(f"unknown init_actions {self.init_actions!r}; choose one of {', '.join(INIT_ACTIONS)}")
        if self.measurement_model not in MEASUREMENT_MODELS:
            raise ConfigError(f"unknown measurement_model {self.measurement_model!r}; choose one of {', '.join(MEASUREMENT_MODELS)}")
        if not 0.0 < self.occupied_threshold < 1.0:
            raise ConfigError(f"occupied_threshold must lie in (0, 1), got {self.occupied_threshold!r}")
        for name in ("free_at_clamp", "body_blocking", "finger_link_blocking", "body_blocking_evidence_only",
                     "learn_from_blocked", "blocking_edges",
                     "free_outside_footprint", "top_probe", "edge_probe", "height_from_probe"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ConfigError(f"{name} must be true or false, got {getattr(self, name)!r}")
        for name in ("height_from_probe", "edge_probe"):
            if getattr(self, name) and not self.top_probe:
                raise ConfigError(f"{name} needs the top probe: set top_probe too")
        for name in ("finger_link_blocking", "body_blocking_evidence_only"):
            if getattr(self, name) and not self.body_blocking:
                raise ConfigError(f"{name} needs body_blocking: set body_blocking too")
        if not (isinstance(self.blocked_hit_setback_m, (int, float)) and np.isfinite(self.blocked_hit_setback_m)
                and self.blocked_hit_setback_m >= 0):
            raise ConfigError(f"blocked_hit_setback_m must be a non-negative number of metres, "
                              f"got {self.blocked_hit_setback_m!r}")
        if not (np.isfinite(self.avoid_blocked_radius_m) and self.avoid_blocked_radius_m >= 0):
            raise ConfigError(f"avoid_blocked_radius_m must be non-negative, got {self.avoid_blocked_radius_m!r}")
        if not (np.isfinite(self.patch_size_m) and self.patch_size_m > 0):
            raise ConfigError(f"patch_size_m must be positive, got {self.patch_size_m!r}")
        if not (np.isfinite(self.grid_height_m) and self.grid_height_m > 0):
            raise ConfigError(f"grid_height_m must be a positive number of metres, got {self.grid_height_m!r}")
        self.grid_config()  # validates the grid parameters

    def grid_config(self) -> OccupancyGridConfig:
        return OccupancyGridConfig(resolution_m=self.og_res_m, height_m=self.grid_height_m, margin_m=self.grid_margin_m,
                                   p_hit=self.p_hit, p_miss=self.p_miss)

    @classmethod
    def from_dict(cls, data: dict) -> "PlannerConfig":
        """Build from a YAML-style mapping that names only what differs from the defaults."""
        data = dict(data or {})
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(f"unknown planner setting(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
        for name, section_class, label in (("action_space", ActionSpaceConfig, "action space"),
                                           ("gain_calibration", GainCalibrationConfig, "gain calibration")):
            if name in data and not isinstance(data[name], section_class):
                section = dict(data[name] or {})
                section_known = {f.name for f in dataclasses.fields(section_class)}
                bad = sorted(set(section) - section_known)
                if bad:
                    raise ConfigError(f"unknown {label} setting(s) {', '.join(bad)}; known: {', '.join(sorted(section_known))}")
                data[name] = section_class(**section)
        return cls(**data)


def fitted_to_box(planner_config: PlannerConfig, *, box_height_m: float,
                  grid_margin_above_m: float = GRID_MARGIN_ABOVE_M) -> PlannerConfig:
    """``planner_config`` with its grid ending ``grid_margin_above_m`` above an object box
    ``box_height_m`` tall, and its action space told the box's height (the explore job's
    planner, the touch environment's, and NBT's after a top probe that found the height)."""
    return replace(planner_config, grid_height_m=round(float(box_height_m) + grid_margin_above_m, 3),
                   action_space=replace(planner_config.action_space, box_height_m=float(box_height_m)))


class Strategy(Protocol):
    """The strategy protocol: what a user's own strategy class implements (NBT, uniform,
    random and the learned policy implement it too).

    - ``__init__(self, config: PlannerConfig, bbox: BoundingBox2D)``: built once per episode
      from the planner's settings (grid height, action space, seed...) and the object's 2D
      bounding box in W (known a priori, as in the paper).
    - ``next_action(self, rng: numpy.random.Generator) -> TouchAction | PinchAction``: the
      next action, in W (the helpers of :mod:`.action_space`, :mod:`.nbt` and
      :mod:`.baselines` make actions the robot can run). ``rng`` is the planner's seeded
      generator: draw from it, not from a generator of your own, so an episode repeats.
    - ``update(self, result: ActionResult) -> None``: told what each action found, in order
      (rejected actions too), before the next ``next_action``.

    The planner copies its state (with the strategy) at each update, so a strategy must be
    deep-copyable; a strategy that also has ``grid`` (an OccupancyGrid) and
    ``num_tactile_points`` is shown as it is, else the planner keeps those beside it.
    """

    def next_action(self, rng: np.random.Generator) -> TouchAction | PinchAction: ...

    def update(self, result: ActionResult) -> None: ...


class Planner(Strategy, Protocol):
    """What the NbtPlanner system (and any other driver) needs: a strategy with its
    occupancy grid, the number of tactile points found so far and the log of predicted and
    realised gains (planning.gain_calibration)."""

    grid: OccupancyGrid
    num_tactile_points: int
    gain_log: list[GainRecord]


class GridTrackingStrategy:
    """Shared bookkeeping: the occupancy grid and the tactile points found so far. Subclass
    it (and call ``super().update(result)``) to choose by the grid, as NBT does."""

    def __init__(self, config: PlannerConfig, bbox):
        self.config = config
        self.bbox = BoundingBox2D.coerce(bbox)
        self.grid = make_grid(self.bbox, config.grid_config())
        if config.free_outside_footprint:
            self.grid.mark_free_outside_footprint()
        self.num_tactile_points = 0
        self.num_results = 0
        #: Actions that something no taxel senses blocked and that found nothing.
        self.blocked_actions: list[TouchAction | PinchAction] = []
        #: Every result's predicted and realised gain, in order (planning.gain_calibration).
        self.gain_log: list[GainRecord] = []
        #: The correction the strategy applied to the action it chose last (NBT's).
        self.last_gain_factor = 1.0

    def predicted_gain(self, action: TouchAction | PinchAction) -> tuple[float, float]:
        """The sensor model's expected gain (bits) and new surface cells of ``action`` on
        the current grid (NBT's own numbers)."""
        bits, cells = expected_information_gain(self.grid, [action], self.config.measurement_model,
                                                self.config.occupied_threshold,
                                                blocking_edges=self.config.blocking_edges, with_new_surface=True,
                                                free_at_clamp=self.config.free_at_clamp,
                                                body_blocking=self.config.body_blocking,
                                                finger_link_blocking=self.config.finger_link_blocking,
                                                body_blocking_evidence_only=self.config.body_blocking_evidence_only)
        return float(bits[0]), float(cells[0])

    def update(self, result: ActionResult) -> None:
        """Integrate one finished action: its swept rays and contacts update the grid, and
        its predicted (on the grid it was chosen on) and realised gain are logged."""
        predicted_bits, predicted_cells = self.predicted_gain(result.action)
        entropy_before = self.grid.entropy_bits()
        occupied_before = self.grid.probabilities() > self.config.occupied_threshold
        self.grid.integrate_result(result, blocked_rays=self.config.learn_from_blocked,
                                   blocked_setback_m=self.config.blocked_hit_setback_m)
        new_cells = int(np.count_nonzero((self.grid.probabilities() > self.config.occupied_threshold) & ~occupied_before))
        kind, point_W, angle = action_signature(result.action)
        self.gain_log.append(GainRecord(kind=kind, point_W=tuple(float(v) for v in point_W), angle_rad=angle,
                                        predicted_bits=predicted_bits, realised_bits=entropy_before - self.grid.entropy_bits(),
                                        predicted_cells=predicted_cells, realised_cells=float(new_cells),
                                        blocked=bool(result.blocked), rejected=result.outcome == Outcome.REJECTED,
                                        robot_s=float(result.sim_duration_s), factor=self.last_gain_factor))
        self.last_gain_factor = 1.0
        if result.outcome == Outcome.CONTACT:
            self.num_tactile_points += int(len(result.contact_points_W))
        elif result.blocked:
            self.blocked_actions.append(result.action)
        self.num_results += 1


class _RandomPatches:
    """The box's baseline patches drawn at random: each once per round in a fresh order, or,
    ``with_replacement``, independently."""

    def __init__(self, config: PlannerConfig, bbox: BoundingBox2D):
        self.config, self.bbox = config, bbox
        self.patches = tuple(bounding_box_patches(bbox, config.grid_height_m, config.patch_size_m, config.action_space))
        self.queue: tuple[int, ...] = ()

    def next_action(self, rng: np.random.Generator, *, with_replacement: bool = False) -> TouchAction | PinchAction:
        if with_replacement:
            index = int(rng.integers(len(self.patches)))
        else:
            if not self.queue:
                self.queue = tuple(int(i) for i in rng.permutation(len(self.patches)))
            index, self.queue = self.queue[0], self.queue[1:]
        return patch_action(self.patches[index], self.bbox, self.config.grid_height_m, self.config.action_space)


class NbtStrategy(GridTrackingStrategy):
    """ACTOR's next-best-touch: random actions (``init_actions``) until ``n_init_points``
    tactile points exist, then the argmax of the expected information gain over ``n_nbt``
    sampled candidates."""

    def __init__(self, config: PlannerConfig, bbox):
        super().__init__(config, bbox)
        self.last_decision: NbtDecision | None = None
        self.start_patches = _RandomPatches(config, self.bbox)
        #: The results of the top probes, while the height is being found.
        self._probe_results: list[ActionResult] = []

    @property
    def initialising(self) -> bool:
        return self.num_tactile_points < self.config.n_init_points

    @functools.cached_property
    def _probes(self) -> list:
        """The top probes the episode starts with (none without ``top_probe``)."""
        if not self.config.top_probe:
            return []
        space = self.config.action_space
        if self._finds_height:  # no box to keep the body above: the executor's own rules cut them
            space = replace(space, cut_to_executable=False)
        return top_probe_pinches(self.bbox, self.config.grid_height_m, space, edge=self.config.edge_probe)

    @property
    def _finds_height(self) -> bool:
        return self.config.height_from_probe and self.config.action_space.box_height_m is None

    def update(self, result: ActionResult) -> None:
        probing = self.num_results < len(self._probes)
        if probing and self._finds_height:
            self._probe_results.append(result)
            found = [np.asarray(r.contact_points_W).reshape(-1, 3) for r in self._probe_results]
            found = np.concatenate(found)
            if self.num_results == len(self._probes) - 1 and len(found):
                # The probes' highest point: the grid starts again, fitted to that height,
                # with the earlier probes' rays in it.
                self.config = fitted_to_box(self.config, box_height_m=float(found[:, 2].max()))
                self.grid = make_grid(self.bbox, self.config.grid_config())
                if self.config.free_outside_footprint:
                    self.grid.mark_free_outside_footprint()
                for earlier in self._probe_results[:-1]:
                    self.grid.integrate_result(earlier, blocked_rays=self.config.learn_from_blocked,
                                               blocked_setback_m=self.config.blocked_hit_setback_m)
        super().update(result)

    def next_action(self, rng: np.random.Generator) -> TouchAction | PinchAction:
        calibration = self.config.gain_calibration
        if self.num_results < len(self._probes):
            self.last_decision = None
            return self._probes[self.num_results]
        if self.initialising:
            self.last_decision = None
            if self.config.init_actions == "patches":
                return self.start_patches.next_action(rng)
            if calibration.by_region and self.gain_log:
                return self._start_touch_away_from_poor(rng)
            return sample_touches(rng, self.bbox, 1, self.config.grid_height_m, self.config.action_space)[0]
        correction = None
        if calibration.active:
            correction = lambda candidates: candidate_factors(candidates, self.gain_log, self.bbox.center_xy_m,
                                                              calibration)
        self.last_decision = choose_next_best_touch(rng, self.grid, self.config.n_nbt, self.config.action_space,
                                                    self.config.measurement_model, self.config.occupied_threshold,
                                                    blocked=self.blocked_actions,
                                                    blocked_radius_m=self.config.avoid_blocked_radius_m,
                                                    blocking_edges=self.config.blocking_edges,
                                                    gain_factors=correction, free_at_clamp=self.config.free_at_clamp,
                                                    body_blocking=self.config.body_blocking,
                                                    finger_link_blocking=self.config.finger_link_blocking,
                                                    body_blocking_evidence_only=self.config.body_blocking_evidence_only)
        self.last_gain_factor = self.last_decision.factor
        return self.last_decision.action

    #: Random start touches drawn at most, to find one unlike the past poor ones.
    START_DRAWS = 8

    def _start_touch_away_from_poor(self, rng: np.random.Generator) -> TouchAction:
        """A random start touch, the first of up to ``START_DRAWS`` whose region realised at
        least half its predicted gain so far (a touch above a shoulder that was blocked is
        not drawn again nearby); the best of them when none does."""
        candidates = sample_candidates_touches(rng, self.bbox, self.START_DRAWS, self.config.grid_height_m,
                                               self.config.action_space)
        factors = region_factors(candidates, self.gain_log, self.bbox.center_xy_m, self.config.gain_calibration)
        good = np.flatnonzero(factors >= 0.5)
        index = int(good[0]) if len(good) else int(np.argmax(factors))
        self.last_gain_factor = float(factors[index])
        return candidates.action(index)


class UniformStrategy(GridTrackingStrategy):
    """The uniform baseline: every 3 cm patch of the box in a fixed order (then again)."""

    def __init__(self, config: PlannerConfig, bbox):
        super().__init__(config, bbox)
        self.patches = tuple(bounding_box_patches(self.bbox, config.grid_height_m, config.patch_size_m, config.action_space))
        self.cursor = 0

    def next_action(self, rng: np.random.Generator) -> TouchAction | PinchAction:
        """The next patch in order; ``rng`` is not used (the order is fixed)."""
        patch = self.patches[self.cursor % len(self.patches)]
        self.cursor += 1
        return patch_action(patch, self.bbox, self.config.grid_height_m, self.config.action_space)


class RandomStrategy(GridTrackingStrategy):
    """The random baseline: the box's patches in a random order, each once before any is
    repeated (a fresh order per round); or, with ``random_with_replacement``, a uniformly
    random patch each time."""

    def __init__(self, config: PlannerConfig, bbox):
        super().__init__(config, bbox)
        self.random_patches = _RandomPatches(config, self.bbox)

    def next_action(self, rng: np.random.Generator) -> TouchAction | PinchAction:
        return self.random_patches.next_action(rng, with_replacement=self.config.random_with_replacement)


_STRATEGY_CLASSES = {"nbt": NbtStrategy, "uniform": UniformStrategy, "random": RandomStrategy}


class CheckedStrategy:
    """A user's strategy held to the protocol while it runs: its actions must be a
    TouchAction or PinchAction (else a ConfigError naming the strategy), and the grid and
    tactile points are kept beside it where it keeps none."""

    def __init__(self, strategy, config: PlannerConfig, bbox, *, spec: str):
        self.strategy = strategy
        self.spec = spec
        self._own_grid = hasattr(strategy, "grid") and hasattr(strategy, "num_tactile_points")
        self._tracker = None if self._own_grid else GridTrackingStrategy(config, bbox)

    @property
    def grid(self) -> OccupancyGrid:
        return self.strategy.grid if self._own_grid else self._tracker.grid

    @property
    def num_tactile_points(self) -> int:
        return int(self.strategy.num_tactile_points if self._own_grid else self._tracker.num_tactile_points)

    @property
    def gain_log(self) -> list[GainRecord]:
        """The strategy's own log where it keeps one (a GridTrackingStrategy), else the tracker's."""
        if self._tracker is None:
            return list(getattr(self.strategy, "gain_log", []))
        return self._tracker.gain_log

    def next_action(self, rng: np.random.Generator) -> TouchAction | PinchAction:
        action = self.strategy.next_action(rng)
        if not isinstance(action, (TouchAction, PinchAction)):
            raise ConfigError(f"strategy {self.spec!r} breaks the strategy protocol: next_action returned "
                              f"{type(action).__name__}, not a TouchAction or PinchAction")
        return action

    def update(self, result: ActionResult) -> None:
        if self._tracker is not None:
            self._tracker.update(result)
        self.strategy.update(result)


def strategy_class(spec: str) -> type:
    """The class of a strategy spec: a built-in's, the learned policy's, or a user's."""
    if spec in _STRATEGY_CLASSES:
        return _STRATEGY_CLASSES[spec]
    if spec == LEARNED_STRATEGY:
        from actor_drake.planning.learned import LearnedStrategy

        return LearnedStrategy
    from actor_drake.planning.strategy_plugins import load_strategy_class

    return load_strategy_class(spec)


def make_planner(config: PlannerConfig, bbox) -> Planner:
    """The strategy ``config.strategy`` over ``bbox`` (a BoundingBox2D or ``[[xmin, ymin], [xmax, ymax]]``);
    a user's class is built as ``Class(config, bbox)`` and held to the protocol (:class:`CheckedStrategy`)."""
    bbox = BoundingBox2D.coerce(bbox)
    cls = strategy_class(config.strategy)
    if config.strategy in BUILTIN_STRATEGIES:
        return cls(config, bbox)
    try:
        strategy = cls(config, bbox)
    except ConfigError:
        raise
    except Exception as error:  # the user's constructor: one line naming it
        raise ConfigError(f"strategy {config.strategy!r} failed to start: {type(error).__name__}: "
                          f"{str(error).splitlines()[0] if str(error) else ''}") from error
    return CheckedStrategy(strategy, config, bbox, spec=config.strategy)
