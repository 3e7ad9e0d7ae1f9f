"""How closely two executions of the same actions agree (the contact modes' comparison):
their tactile points."""

from __future__ import annotations

import numpy as np

from actor_drake.metrics.distances import nearest_distances


def agreement_distances(a, b) -> np.ndarray:
    """The distance from each point of either cloud to the other's nearest point (metres;
    both directions, so a point that one execution found and the other did not counts)."""
    return np.concatenate([nearest_distances(a, b), nearest_distances(b, a)])


def cloud_agreement(a, b) -> tuple[float, float]:
    """The median and the 95th percentile of :func:`agreement_distances`."""
    distances = agreement_distances(a, b)
    return float(np.median(distances)), float(np.percentile(distances, 95))
