"""Exact nearest-neighbour queries between point clouds, on one KD-tree for the package.

The tree is pykdtree's: on the reconstruction's queries (2048 points, 11 neighbours) it takes
about half the time of scipy's ``cKDTree`` on this project's 2-core machines, with the same
answers (both search exactly; equidistant neighbours may come in another order). Its queries
run on ``OMP_NUM_THREADS`` threads (all cores when unset; one in the evaluation's workers).
"""

from __future__ import annotations

import numpy as np


class NeighbourIndex:
    """A KD-tree over ``reference`` points ``(N, D)``, built once and queried many times."""

    def __init__(self, reference):
        from pykdtree.kdtree import KDTree

        self.points = np.ascontiguousarray(reference, dtype=np.float64)
        if self.points.ndim != 2 or len(self.points) == 0:
            raise ValueError(f"a neighbour index needs (N, D) points with N >= 1, got shape {self.points.shape}")
        self._tree = KDTree(self.points)

    def __len__(self) -> int:
        return len(self.points)

    def query(self, queries, k: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """``(distances, indices)`` of each query point's ``k`` nearest reference points,
        nearest first: ``(M,)`` each for ``k = 1``, else ``(M, k)``; Euclidean distances and
        integer indices into the reference points. ``1 <= k <= N``."""
        k = int(k)
        if not 1 <= k <= len(self.points):
            raise ValueError(f"cannot query {k} neighbours among {len(self.points)} points")
        points = np.ascontiguousarray(queries, dtype=np.float64).reshape(-1, self.points.shape[1])
        distances, indices = self._tree.query(points, k=k)
        return distances, indices.astype(np.intp)


def nearest_neighbours(reference, queries, k: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """``NeighbourIndex(reference).query(queries, k)``: for one query of a cloud."""
    return NeighbourIndex(reference).query(queries, k)


__all__ = ["NeighbourIndex", "nearest_neighbours"]
