"""What an evaluation keeps of one episode: its summary row and its rows of each experiment
(:class:`EpisodeOutcome`), and the job of analysing a stored simulation again
(:class:`Reanalysis`).

The analysis (:mod:`actor_drake.pipeline.evaluate`) fills these rows and the runs
(:mod:`actor_drake.pipeline.evaluation_runs`) store them and record the failed episodes; both
import them from here, so neither imports the other.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from actor_drake.metrics import FSCORE_THRESHOLDS_M, fscore_key

if TYPE_CHECKING:
    from actor_drake.pipeline.config import ExploreConfig
    from actor_drake.pipeline.results import ExploreResult

METRIC_NAMES = ("chamfer", "hausdorff", "emd")
#: The F-scores beside them (fractions, higher is better; rows keep them under these names).
#: Rows stored before they existed lack them, and the tables read them as missing.
FSCORE_NAMES = tuple(fscore_key(threshold) for threshold in FSCORE_THRESHOLDS_M)

#: The rows of each experiment, as :class:`EpisodeOutcome` holds them and a stored episode names
#: them; ``gains``: every action's predicted and realised gain (planning.gain_calibration).
EXPERIMENTS = ("exploration", "reconstruction", "pose", "gains")


@dataclass
class EpisodeOutcome:
    """What one episode contributes: its summary row and its rows of each experiment."""

    episode: dict
    exploration: list[dict] = field(default_factory=list)
    reconstruction: list[dict] = field(default_factory=list)
    pose: list[dict] = field(default_factory=list)
    gains: list[dict] = field(default_factory=list)
    #: The simulated episode, for a later analysis (:func:`episode_trace.trace_of`); kept in
    #: a file of its own beside the rows, never in them.
    trace: ExploreResult | None = field(default=None, repr=False, compare=False)

    @property
    def failed(self) -> bool:
        return bool(self.episode.get("error"))

    def to_dict(self) -> dict:
        """The rows as a stored episode keeps them (not the trace)."""
        return {name: getattr(self, name) for name in ("episode", *EXPERIMENTS)}

    @classmethod
    def from_dict(cls, data: dict) -> EpisodeOutcome:
        """The outcome of :meth:`to_dict`'s rows (an experiment missing: no rows)."""
        return cls(data["episode"], *(data.get(name, []) for name in EXPERIMENTS))


@dataclass(frozen=True)
class Reanalysis:
    """A job for a worker: analyse ``episode`` again from its stored ``trace``."""

    episode: ExploreConfig
    trace: ExploreResult


def episode_row(episode: ExploreConfig, **values) -> dict:
    """An episode's summary row: every column, None where ``values`` gives none (a failed
    episode has only its error and wall time)."""
    row = {"object": episode.object, "category": episode.category, "strategy": episode.planner.strategy,
           "seed": episode.seed, "actions": None, "num_points": None, "final_chamfer_m": None,
           "final_hausdorff_m": None, "final_emd_m": None,
           **{f"final_{name}": None for name in FSCORE_NAMES}, "max_object_displacement_m": None,
           "blocked_share": None, "top_gap_m": None, "add_instance_m": None, "sim_time_s": None, "episode_wall_s": None, "analysis_wall_s": None, "error": ""}
    row.update(values)
    return row


def failed_outcome(episode: ExploreConfig | Reanalysis, error: BaseException, wall_s: float = 0.0) -> EpisodeOutcome:
    """An episode that did not finish: its row with the error's first line."""
    if isinstance(episode, Reanalysis):  # an analysis from a stored trace
        episode = episode.episode
    message = f"{type(error).__name__}: {error}".splitlines()[0]
    return EpisodeOutcome(episode_row(episode, episode_wall_s=wall_s, error=message))


__all__ = ["EXPERIMENTS", "FSCORE_NAMES", "METRIC_NAMES", "EpisodeOutcome", "Reanalysis", "episode_row",
           "failed_outcome"]
