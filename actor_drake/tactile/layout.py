"""Where the taxels are: the single source of truth for the gripper's sensing geometry.

The world builder makes the pad geometry from these numbers, the action executor
orients the gripper with them, and the planner's virtual sensor casts its rays from
them, so the three always agree.

Frames (Drake monogram style):

- Gripper frame ``G``: origin on the UR5 flange, ``+z`` along the fingers (the approach
  direction), ``+x`` the direction in which the left finger ``L`` opens (the right
  finger ``R`` opens along ``-x``), ``y = z x x``.
- Pad frame ``P``: origin at the centre of the pad's sensing surface, ``+z`` the outward
  surface normal, ``x``/``y`` span the surface. Taxel centres lie in its ``z = 0`` plane.

Sizes follow the paper's sensors: inner faces carry 4x4 XELA-like arrays, outer faces
3x3 Contactile-like arrays and the fingertips 6x1 arrays; the outer 3x3 patch is the
3 cm x 3 cm "sensor patch" of the uniform baseline.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PadLayout:
    """A rectangular taxel array: ``rows`` along pad ``y``, ``cols`` along pad ``x``."""

    name: str
    rows: int
    cols: int
    pitch_m: float
    #: Pad surface size (x, y) in metres; each taxel owns a pitch x pitch cell of it.
    size_m: tuple[float, float]
    #: Pad thickness (the compliant layer) in metres: 6 mm, so that the soft pads conform
    #: by up to 3 mm (their half-thickness; see world.gripper_model) without bottoming out.
    thickness_m: float = 0.006

    @property
    def num_taxels(self) -> int:
        return self.rows * self.cols

    def taxel_centers_P(self) -> np.ndarray:
        """Taxel centres in the pad frame, ``(rows*cols, 3)``, row-major (y then x)."""
        xs = (np.arange(self.cols) - (self.cols - 1) / 2.0) * self.pitch_m
        ys = (np.arange(self.rows) - (self.rows - 1) / 2.0) * self.pitch_m
        gx, gy = np.meshgrid(xs, ys)
        return np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=1)


#: Inner face, XELA uSkin-like 4x4 (pitch 6.5 mm, 26 x 26 mm).
INNER_PAD = PadLayout("inner", rows=4, cols=4, pitch_m=0.0065, size_m=(0.026, 0.026))
#: Outer face, Contactile PapillArray-like 3x3 (pitch 9 mm, 27 x 27 mm).
OUTER_PAD = PadLayout("outer", rows=3, cols=3, pitch_m=0.009, size_m=(0.027, 0.027))
#: Fingertip, 6x1 along the finger's width (pitch 4.5 mm, 27 x 4.5 mm).
TIP_PAD = PadLayout("tip", rows=1, cols=6, pitch_m=0.0045, size_m=(0.027, 0.0045), thickness_m=0.004)

PADS = (INNER_PAD, OUTER_PAD, TIP_PAD)
FINGERS = ("left", "right")


@dataclass(frozen=True)
class GripperGeometry:
    """Dimensions of the Robotiq 2F-140 approximation (two prismatic fingers), metres.

    As on the real 2F-140, the fingers are long (flange to fingertip 0.23 m) and, open,
    reach outside the base: the knuckle block they hang from is ``knuckle_width_m`` wide
    along the opening axis, narrower than the open fingers (0.172 m over the outer pads),
    so a touch made with the fingers open leads with the outer pad, 36 mm ahead of the body.
    """

    #: Full stroke: distance between the inner pad surfaces when fully open.
    stroke_m: float = 0.140
    #: Flange to the base of the fingers, along G's z.
    body_length_m: float = 0.125
    #: Finger length along G's z; fingertips at body_length + finger_length.
    finger_length_m: float = 0.105
    #: Width of the knuckle block (the bottom of the body) along G's x.
    knuckle_width_m: float = 0.100
    #: Finger width along G's y (the pad width).
    finger_width_m: float = 0.027
    #: Finger thickness along G's x, pads included.
    finger_thickness_m: float = 0.016
    #: Distance from the fingertip to the centre of the inner and outer pads, along z.
    pad_center_from_tip_m: float = 0.020

    #: The housing (a box centred on G's z axis, from ``housing_z_m[0]`` to ``[1]``).
    housing_size_xy_m: tuple[float, float] = (0.090, 0.064)
    housing_z_m: tuple[float, float] = (0.014, 0.099)
    #: Knuckle block depth (G y) and height (G z, ending at ``body_length_m``).
    knuckle_depth_m: float = 0.040
    knuckle_height_m: float = 0.026

    def body_box_G(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounding box in G of everything fixed to the base (housing and knuckle block),
        what the model's collision geometry spans."""
        half_x = max(self.housing_size_xy_m[0], self.knuckle_width_m) / 2.0
        half_y = max(self.housing_size_xy_m[1], self.knuckle_depth_m) / 2.0
        return (np.array([-half_x, -half_y, self.housing_z_m[0]]),
                np.array([half_x, half_y, self.body_length_m]))

    @property
    def tcp_z_m(self) -> float:
        """Fingertip plane (the tool centre point's z in G)."""
        return self.body_length_m + self.finger_length_m

    def finger_inner_x(self, opening_m: float) -> float:
        """x of the left finger's inner pad surface for an opening (inner-surface gap)."""
        return float(np.clip(opening_m, 0.0, self.stroke_m)) / 2.0

    def pad_frames_G(self, opening_m: float) -> dict[tuple[str, str], np.ndarray]:
        """4x4 poses ``X_GP`` of every pad, keyed by (finger, pad name)."""
        frames = {}
        z_pad = self.tcp_z_m - self.pad_center_from_tip_m
        for finger, sign in (("left", 1.0), ("right", -1.0)):
            x_inner = sign * self.finger_inner_x(opening_m)
            x_outer = x_inner + sign * self.finger_thickness_m
            x_mid = (x_inner + x_outer) / 2.0
            # Columns of R_GP: pad x, pad y, pad z (outward normal).
            inner = np.column_stack([[0, 1, 0], [0, 0, 1], [-sign, 0, 0]]).astype(float)
            outer = np.column_stack([[0, 1, 0], [0, 0, -1], [sign, 0, 0]]).astype(float)
            tip = np.column_stack([[0, 1, 0], [-sign, 0, 0], [0, 0, 1]]).astype(float)
            for name, rotation, origin in (
                ("inner", inner, [x_inner, 0.0, z_pad]),
                ("outer", outer, [x_outer, 0.0, z_pad]),
                ("tip", tip, [x_mid, 0.0, self.tcp_z_m]),
            ):
                if np.linalg.det(rotation) < 0:  # keep right-handed frames
                    rotation[:, 0] *= -1.0
                X = np.eye(4)
                X[:3, :3], X[:3, 3] = rotation, origin
                frames[(finger, name)] = X
        return frames

    def pad_lower_edge_G(self, opening_m: float, pad: tuple[str, str]) -> np.ndarray:
        """Points along the lower edge (towards the tip) of the inner or outer pad ``pad``:
        its lowest row of taxel centres moved down to the pad's rim, ``(cols, 3)`` in G. The
        strip below the lowest row (the rim, where a soft pad's pressure vanishes, and the
        finger's web below it) senses nothing, and on a surface that widens downwards it
        leads the pad."""
        layout = next(p for p in PADS if p.name == pad[1])
        centres, _ = self.taxels_G(opening_m)[pad]
        lowest = centres[centres[:, 2] >= centres[:, 2].max() - 1e-9].copy()
        lowest[:, 2] = self.tcp_z_m - self.pad_center_from_tip_m + layout.size_m[1] / 2.0
        return lowest

    def taxels_G(self, opening_m: float) -> dict[tuple[str, str], tuple[np.ndarray, np.ndarray]]:
        """Taxel centres and outward normals in G, keyed by (finger, pad name)."""
        layouts = {pad.name: pad for pad in PADS}
        out = {}
        for key, X in self.pad_frames_G(opening_m).items():
            centers_P = layouts[key[1]].taxel_centers_P()
            centers = centers_P @ X[:3, :3].T + X[:3, 3]
            normals = np.repeat(X[:3, 2][None, :], len(centers), axis=0)
            out[key] = (centers, normals)
        return out


DEFAULT_GRIPPER = GripperGeometry()
