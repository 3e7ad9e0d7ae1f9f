"""How closely two executions of the same actions agree (the contact modes' comparison):
their tactile points, their outcomes."""

from __future__ import annotations

import numpy as np

from actor_drake.metrics.distances import nearest_distances


def cloud_agreement(a, b) -> tuple[float, float]:
    """The median and the 95th percentile of the distances from each point of either cloud
    to the other's nearest point (metres; both directions pooled, so a point that one
    execution found and the other did not counts)."""
    distances = np.concatenate([nearest_distances(a, b), nearest_distances(b, a)])
    return float(np.median(distances)), float(np.percentile(distances, 95))
