"""Aspect canonicalisation: bring a cloud's proportions into the range the network was trained on.

The network sees a cloud normalised into the unit cube by its bounding box with the aspect
kept (the paper's normalisation), so an object squatter, taller or flatter than any training
instance of its category (an oval tin, a flattened spray) is outside what it has learned, and
it answers with the nearest shape it knows (a tin twice its height). Here the cloud is turned
about z so that its horizontal section's principal axes lie along x and y (the bounding box
is then the section's own, not that of its yaw), and stretched along those axes and z, about
the floor, until its height-to-width and section ratios lie within the category's training
range; the network's output is mapped back by the inverse. A cloud already within the range is
only turned, not stretched, and one that does not surround its section (touches from one side)
is left alone. The network is not equivariant to yaw either, so it can also be
asked about several turns of the cloud at once (one batch) and the answer that lies closest
to the measured points kept. Pure functions; no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from actor_drake.errors import PointCloudError
from actor_drake.pointcloud import as_points


@dataclass(frozen=True)
class AspectRange:
    """5th to 95th percentiles of a category's training instances' proportions."""

    #: Height above the floor over the widest extent of the horizontal section.
    height_to_width: tuple[float, float]
    #: Narrowest over widest extent of the horizontal section along its principal axes.
    section_ratio: tuple[float, float]


#: The training generator's ranges (``objects.families.make_family_object(category, seed)``,
#: seeds 0 to 99, 1024 surface samples each; before training's scale augmentation of 0.9 to
#: 1.1 per axis, so the bounds err inwards), printed by
#: ``python -m actor_drake.reconstruction.canonical``; a test checks that they still match.
TRAINING_ASPECT_RANGES: dict[str, AspectRange] = {
    "bottle": AspectRange(height_to_width=(1.96, 4.61), section_ratio=(0.58, 1.00)),
    "can": AspectRange(height_to_width=(0.66, 2.69), section_ratio=(0.75, 1.00)),
    "cup": AspectRange(height_to_width=(0.63, 1.81), section_ratio=(0.61, 1.00)),
    "wineglass": AspectRange(height_to_width=(1.54, 3.91), section_ratio=(0.99, 1.00)),
    "spray": AspectRange(height_to_width=(2.04, 3.51), section_ratio=(0.73, 0.99)),
    "detergent": AspectRange(height_to_width=(1.08, 2.71), section_ratio=(0.42, 0.86)),
}
ASPECT_RANGE_SEEDS = 100
ASPECT_RANGE_SAMPLES = 1024
#: No axis is stretched or shrunk by more than this factor (a cloud flat as a sheet is not
#: blown up into a can).
MAX_STRETCH = 4.0
#: A cloud is canonicalised only if it surrounds its section: a point in each of this many
#: equal sectors of azimuth about the section's centroid. A cloud from one side (a few
#: touches on a bottle's flank) shows neither the section's axes nor its proportions, and
#: turning or stretching it made the explore job's reconstructions worse.
SURROUNDING_SECTORS = 12


def section_frame(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(rotation, centre)``: a proper 2x2 rotation whose columns are the horizontal section's
    principal axes, widest first, and the section's centroid."""
    xy = points[:, :2]
    centre = xy.mean(axis=0)
    covariance = np.cov((xy - centre).T)
    if not np.all(np.isfinite(covariance)):
        return np.eye(2), centre
    _, vectors = np.linalg.eigh(covariance)  # ascending: the widest axis last
    rotation = vectors[:, ::-1].copy()
    if np.linalg.det(rotation) < 0:
        rotation[:, 1] *= -1.0
    return rotation, centre


def section_coverage(points: np.ndarray, sectors: int = SURROUNDING_SECTORS) -> int:
    """How many of ``sectors`` equal sectors of azimuth about the horizontal section's
    centroid hold a point of the cloud."""
    offsets = points[:, :2] - points[:, :2].mean(axis=0)
    azimuth = np.arctan2(offsets[:, 1], offsets[:, 0]) + np.pi
    return int(len(np.unique(np.floor(azimuth / (2.0 * np.pi / sectors)).astype(int) % sectors)))


def _floor_height(p: np.ndarray, floor_z_m: float | None) -> float:
    """The plane the cloud stands on: ``floor_z_m``, or the lowest point where that is lower or None."""
    if floor_z_m is None:
        return float(p[:, 2].min())
    if not np.isfinite(floor_z_m):
        raise PointCloudError(f"floor height must be finite, got {floor_z_m!r}")
    return min(float(floor_z_m), float(p[:, 2].min()))


def cloud_proportions(points, floor_z_m: float | None = None) -> tuple[float, float]:
    """``(height_to_width, section_ratio)`` of a cloud (see :class:`AspectRange`); the height is
    measured from ``floor_z_m`` (None: the lowest point)."""
    p = as_points(points, min_points=3)
    rotation, centre = section_frame(p)
    extents = np.ptp((p[:, :2] - centre) @ rotation, axis=0)
    floor = _floor_height(p, floor_z_m)
    width = float(extents.max())
    if width <= 0:
        return float("inf"), 1.0
    return float((p[:, 2].max() - floor) / width), float(extents.min() / width)


def measure_training_aspect_ranges(seeds: int = ASPECT_RANGE_SEEDS,
                                   samples: int = ASPECT_RANGE_SAMPLES) -> dict[str, AspectRange]:
    """The 5th to 95th percentiles of the training instances' proportions per category."""
    from actor_drake.objects import CATEGORIES
    from actor_drake.objects.families import make_family_object
    from actor_drake.pointcloud import sample_surface

    ranges = {}
    for category in CATEGORIES:
        proportions = np.array([cloud_proportions(sample_surface(make_family_object(category, seed), samples, seed=seed))
                                for seed in range(seeds)])
        low, high = np.percentile(proportions, [5, 95], axis=0)
        ranges[category] = AspectRange(height_to_width=(round(float(low[0]), 2), round(float(high[0]), 2)),
                                       section_ratio=(round(float(low[1]), 2), round(float(high[1]), 2)))
    return ranges


def _stretch_into(value: float, bounds: tuple[float, float]) -> float:
    if not np.isfinite(value) or value <= 0:
        return 1.0
    return float(np.clip(np.clip(value, *bounds) / value, 1.0 / MAX_STRETCH, MAX_STRETCH))


@dataclass(frozen=True)
class AspectCanonicalization:
    """``canonical = S (R^T (p - c))``: turn about z by ``rotation_xy`` around ``centre_xy``,
    then scale x and y by ``scale[:2]`` and z by ``scale[2]`` about ``floor_z_m``.
    :meth:`invert` undoes :meth:`apply` exactly."""

    rotation_xy: np.ndarray
    centre_xy: np.ndarray
    floor_z_m: float
    scale: np.ndarray

    @classmethod
    def fit(cls, points, category: str | None = None, floor_z_m: float | None = None) -> "AspectCanonicalization":
        """The canonicalisation of ``points``; with an unknown ``category`` (None or one
        without a training range) the cloud is only turned, and a cloud that does not
        surround its section (:data:`SURROUNDING_SECTORS`) is left as it is."""
        p = as_points(points, min_points=3)
        floor = _floor_height(p, floor_z_m)
        scale = np.ones(3)
        if section_coverage(p) < SURROUNDING_SECTORS:
            return cls(rotation_xy=np.eye(2), centre_xy=np.zeros(2), floor_z_m=floor, scale=scale)  # the identity
        rotation, centre = section_frame(p)
        bounds = TRAINING_ASPECT_RANGES.get(category) if category is not None else None
        if bounds is not None:
            extents = np.ptp((p[:, :2] - centre) @ rotation, axis=0)
            if extents.max() > 0:
                narrow = int(np.argmin(extents))
                scale[narrow] = _stretch_into(extents[narrow] / extents.max(), bounds.section_ratio)
                width = float(np.max(extents * scale[:2]))
                scale[2] = _stretch_into((p[:, 2].max() - floor) / width, bounds.height_to_width)
        return cls(rotation_xy=rotation, centre_xy=centre, floor_z_m=floor, scale=scale)

    def apply(self, points) -> np.ndarray:
        p = np.asarray(points, dtype=np.float64)
        out = np.empty_like(p)
        out[:, :2] = ((p[:, :2] - self.centre_xy) @ self.rotation_xy) * self.scale[:2]
        out[:, 2] = (p[:, 2] - self.floor_z_m) * self.scale[2] + self.floor_z_m
        return out

    def invert(self, canonical) -> np.ndarray:
        q = np.asarray(canonical, dtype=np.float64)
        out = np.empty_like(q)
        out[:, :2] = (q[:, :2] / self.scale[:2]) @ self.rotation_xy.T + self.centre_xy
        out[:, 2] = (q[:, 2] - self.floor_z_m) / self.scale[2] + self.floor_z_m
        return out


def yaw_turns(hypotheses: int) -> list[np.ndarray]:
    """``hypotheses`` rotations about z, evenly spaced from 0 (the network's answer depends on
    the cloud's yaw; :func:`input_fit_m` picks among the answers to each turn)."""
    from actor_drake.reconstruction.dataset import yaw_rotation

    return [yaw_rotation(2.0 * np.pi * k / hypotheses) for k in range(hypotheses)]


def input_fit_m(dense: np.ndarray, points: np.ndarray) -> float:
    """Mean distance from each measured point to the nearest point of a reconstruction (m):
    how well it explains the input, the only thing known at run time."""
    from actor_drake.pointcloud import nearest_neighbours

    return float(nearest_neighbours(dense, points)[0].mean())


def main() -> None:
    for category, bounds in measure_training_aspect_ranges().items():
        print(f'    "{category}": AspectRange(height_to_width=({bounds.height_to_width[0]:.2f}, '
              f'{bounds.height_to_width[1]:.2f}), section_ratio=({bounds.section_ratio[0]:.2f}, '
              f'{bounds.section_ratio[1]:.2f})),')


if __name__ == "__main__":
    main()


__all__ = ["ASPECT_RANGE_SAMPLES", "ASPECT_RANGE_SEEDS", "AspectCanonicalization", "AspectRange", "MAX_STRETCH",
           "SURROUNDING_SECTORS", "TRAINING_ASPECT_RANGES", "cloud_proportions", "input_fit_m",
           "measure_training_aspect_ranges", "section_coverage", "section_frame", "yaw_turns"]
