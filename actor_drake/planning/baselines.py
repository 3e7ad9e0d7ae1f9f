"""The paper's uniform and random baselines: the bounding box cut into sensor-patch cells.

The box is the object's footprint extruded from the table to the grid's preset height. Its
four sides and its top are cut into ``patch_size_m`` squares (3 cm, the outer sensor patch):
each side into ``ceil(side / patch)`` columns, centred on the side, times rows stacked from
the lowest pad height at which the fingertips (2 cm below the pad centre) still clear the
table, up to the grid top; the top into ``ceil(x / patch)`` by ``ceil(y / patch)`` squares
centred on the footprint. The strip below the first row (1.5 cm at the defaults) cannot be
reached by a touch. There is no occupancy in this grid.

Each cell maps to one action whose pad covers it:

- a side cell: a touch whose outer pad (2.7 cm square) starts ``touch_standoff_m`` outside
  that side, centred on the cell, and moves straight in along the side's inward normal, far
  enough to cross the whole box;
- a top cell: a pinch centred on the cell's (x, y) from the preset height, closing across
  the box's narrower horizontal side, as deep as the action space allows; its closing pads
  meet under the cell centre.

The uniform order is row by row from the table up, the sides counter-clockwise (-y, +x, +y,
-x, each swept counter-clockwise), then the top in x-major raster order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from actor_drake.actions.types import PinchAction, TouchAction
from actor_drake.planning.action_space import ActionSpaceConfig, pinch_depth_range_m, touch_height_range_m
from actor_drake.planning.occupancy import BoundingBox2D
from actor_drake.tactile.layout import DEFAULT_GRIPPER, GripperGeometry
from actor_drake.values import SharedOnCopy

#: Sides of the box in counter-clockwise order: (name, outward normal, tangent along the sweep).
_SIDES = (
    ("-y", (0.0, -1.0), (1.0, 0.0)),
    ("+x", (1.0, 0.0), (0.0, 1.0)),
    ("+y", (0.0, 1.0), (-1.0, 0.0)),
    ("-x", (-1.0, 0.0), (0.0, -1.0)),
)


@dataclass(frozen=True)
class Patch(SharedOnCopy):
    """One cell of the baseline grid: which face, its centre in W and the face's outward normal."""

    face: str
    center_W: tuple[float, float, float]
    normal_W: tuple[float, float, float]


def _centred_cells(length_m: float, patch_m: float) -> np.ndarray:
    """Offsets of ``ceil(length / patch)`` cell centres, tiling the length symmetrically."""
    count = max(1, math.ceil(length_m / patch_m - 1e-9))
    return (np.arange(count) - (count - 1) / 2.0) * patch_m


def bounding_box_patches(bbox: BoundingBox2D, height_m: float, patch_size_m: float = 0.03,
                         space: ActionSpaceConfig = ActionSpaceConfig(),
                         gripper: GripperGeometry = DEFAULT_GRIPPER) -> list[Patch]:
    """All cells of the box's sides and top, in the uniform strategy's order."""
    center, half = bbox.center_xy_m, bbox.size_xy_m / 2.0
    z_low, z_high = touch_height_range_m(height_m, space, gripper)
    rows = z_low + np.arange(math.floor((z_high - z_low) / patch_size_m + 1e-9) + 1) * patch_size_m
    patches = []
    for z in rows:
        for name, normal, tangent in _SIDES:
            normal, tangent = np.asarray(normal), np.asarray(tangent)
            face_center = center + normal * (np.abs(normal) @ half)
            face_length = 2.0 * (np.abs(tangent) @ half)
            for offset in _centred_cells(face_length, patch_size_m):
                x, y = face_center + tangent * offset
                patches.append(Patch(name, (float(x), float(y), float(z)), (float(normal[0]), float(normal[1]), 0.0)))
    for dx in _centred_cells(2.0 * half[0], patch_size_m):
        for dy in _centred_cells(2.0 * half[1], patch_size_m):
            patches.append(Patch("top", (float(center[0] + dx), float(center[1] + dy), float(height_m)), (0.0, 0.0, 1.0)))
    return patches


def patch_action(patch: Patch, bbox: BoundingBox2D, height_m: float,
                 space: ActionSpaceConfig = ActionSpaceConfig()) -> TouchAction | PinchAction:
    """The action that senses ``patch`` of the box ``bbox`` extruded to ``height_m`` (see the
    module docstring)."""
    center, normal = np.asarray(patch.center_W), np.asarray(patch.normal_W)
    if patch.face == "top":
        size_x, size_y = bbox.size_xy_m
        yaw = 0.0 if size_x <= size_y else np.pi / 2.0
        return PinchAction(center, yaw_rad=yaw, depth_m=pinch_depth_range_m(height_m, space)[1])
    start = center + normal * space.touch_standoff_m
    across_m = float(np.abs(normal[:2]) @ bbox.size_xy_m)
    return TouchAction(start, 0.0 - normal, max_travel_m=across_m + 2.0 * space.touch_standoff_m)
