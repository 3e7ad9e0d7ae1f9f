"""Generate the Robotiq 2F-140 model (SDFormat + pad meshes) from the taxel layout.

The model is written from :data:`actor_drake.tactile.layout.DEFAULT_GRIPPER` and the
pad layouts, so the simulated pads sit exactly where the sensor and the planner
think the taxels are. The generated files are committed under
``models/robotiq_2f140/``; ``tests/test_world_gripper.py`` checks that they equal
what this module writes, and ``python -m actor_drake.world.gripper_model`` rewrites
them after a layout change.

Model (frame names as in :mod:`actor_drake.tactile.layout`):

- ``gripper_base``: its body frame is the gripper frame ``G`` (origin on the flange,
  ``+z`` along the fingers). Coupling, housing and knuckle drawn as primitives in
  the 2F-140's colours; its housing collides by point contact.
- ``left_finger`` / ``right_finger``: prismatic along ``+x`` / ``-x`` of ``G``,
  position 0 (closed, inner pad surfaces on ``x = 0``) to 70 mm (open), so the
  opening (inner-surface gap) is the sum of the two positions: the usual
  two-prismatic approximation of the 2F-140's four-bar linkage. Each joint has an
  ``<effort>`` limit, which makes Drake create its actuator; the world builder adds
  in-plant PD gains and may lower the effort limit (the grip force).
- Pads: three compliant hydroelastic pads per finger (inner 4x4, outer 3x3, tip
  6x1), each a box ``size_m x thickness_m`` whose outer face is its pad frame's
  ``z = 0`` plane. Their collision geometry is a tetrahedral ``.vtk`` mesh whose
  vertex grid subdivides every taxel cell into ``k x k`` columns, so no contact
  polygon ever straddles two taxels (see :mod:`actor_drake.tactile.taxels`).

Pad materials (:data:`PAD_MATERIALS`): soft elastomer, Hunt-Crossley dissipation 5 s/m,
friction 0.9 (silicone on glass). Drake's pressure inside a pad is ``E * depth / H``, ``H``
its half-thickness (3 mm for the 6 mm inner and outer pads, where the field peaks), so a
pad acts as a bed of springs of ``E / H`` pascals per metre of indentation. The moduli are
chosen so that the pads conform as the real arrays do, with forces that leave the objects
still (see ``MotionConfig.touch_force_n``):

- outer (Contactile PapillArray-like 3x3, the leading pad of a touch): ``E`` = 1.5 kPa,
  ``E / H`` = 5e5 Pa/m. Pressed against the can's wall (radius 33 mm) with 0.3 N it sinks
  about 1.7 mm and the contact is about 2 x 11 mm wide, across two of the 9 mm taxel
  columns (the soft pillars of the real array deflect by millimetres as well). The first
  release's 5e5 Pa over 2 mm (2.5e8 Pa/m) sank 0.02 mm: a line contact on one column,
  1 to 3 taxels at any force an object can take.
- inner (XELA uSkin-like 4x4, the pinch's pads): ``E`` = 12 kPa, ``E / H`` = 4e6 Pa/m: the
  pinch's 1 N per pad sinks about 0.9 mm on the can, a contact about 2 x 8 mm wide across
  the two middle and into the outer 6.5 mm columns. Stiffer, the 1 N patch would stay on
  the two middle columns; softer, the pad would bottom out (its pressure peaks at the
  half-thickness, and a finger that closes past it meets less resistance the deeper it
  goes) before carrying a firm grasp. These pads take a 2 N squeeze of the can at the
  gripper's closing speed (``diagrams/squeeze_can.yaml``), not the first release's 40 N:
  the compliant model is linear where a real skin stiffens as it compresses.
- tip (6x1 strip, the descent's guard): as in the first release, ``E`` = 0.5 MPa over a
  4 mm thickness: it only has to stop the descent on the object's top.

The inner and outer pads are 6 mm thick, the tip pad 4 mm; the finger link between the
inner and outer pads is the remaining 4 mm of the 16 mm finger.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from actor_drake.tactile.layout import DEFAULT_GRIPPER, FINGERS, PADS, GripperGeometry, PadLayout

MODEL_NAME = "robotiq_2f140"
#: Where the generated model is committed (relative to the repository root).
MODEL_DIR = Path(__file__).resolve().parents[2] / "models" / MODEL_NAME
SDF_NAME = f"{MODEL_NAME}.sdf"

#: Largest in-plane spacing of a pad's tetrahedral grid; each taxel cell is split
#: into the fewest equal columns that respect it.
PAD_MESH_SPACING_M = 0.0033
#: Cell layers through the pad thickness (2 mm each: one interior vertex layer at
#: mid-depth, where the pressure peaks). Finer meshes cut contact polygons into more
#: faces, and the solver cost grows with the face count.
PAD_MESH_LAYERS = 2
#: How far the finger link's faces sit behind the pad surfaces (the pads stand proud of
#: the finger, as the PapillArray's pillars do), so that an object flaring by less than
#: this over the finger's length meets a pad, not the link, in a touch.
FINGER_RECESS_M = 0.006


@dataclass(frozen=True)
class PadMaterial:
    """Contact material of a compliant tactile pad."""

    hydroelastic_modulus_pa: float
    hunt_crossley_dissipation_s_per_m: float = 5.0
    mu_static: float = 0.9
    mu_dynamic: float = 0.9


#: Material of each pad, by pad name (see the module docstring for the values).
PAD_MATERIALS: dict[str, PadMaterial] = {
    "inner": PadMaterial(hydroelastic_modulus_pa=1.2e4),
    "outer": PadMaterial(hydroelastic_modulus_pa=1.5e3),
    "tip": PadMaterial(hydroelastic_modulus_pa=5.0e5),
}


@dataclass(frozen=True)
class GripperInertia:
    """Masses of the 2F-140 (about 1 kg in total)."""

    base_mass_kg: float = 0.80
    finger_mass_kg: float = 0.11
    #: Largest force the effort-limited finger actuators can apply (2F-140: 10 to 125 N).
    max_finger_force_n: float = 125.0
    #: Finger speed limit (2F-140: 30 to 250 mm/s).
    max_finger_speed_m_per_s: float = 0.25


def finger_joint_name(finger: str) -> str:
    return f"{finger}_finger_joint"


def finger_body_name(finger: str) -> str:
    return f"{finger}_finger"


def pad_geometry_name(finger: str, pad: str) -> str:
    return f"{finger}_{pad}_pad"


def pad_mesh_name(pad: PadLayout) -> str:
    return f"pad_{pad.name}.vtk"


def pad_frames_F(geometry: GripperGeometry = DEFAULT_GRIPPER) -> dict[tuple[str, str], np.ndarray]:
    """Pose ``X_FP`` of every pad in its finger's body frame ``F``.

    A finger frame coincides with ``G`` when the gripper is closed, and each finger
    moves by half the opening, so ``X_FP`` is the layout's ``X_GP`` at opening 0.
    """
    return geometry.pad_frames_G(0.0)


def pad_tetrahedra(pad: PadLayout, spacing_m: float = PAD_MESH_SPACING_M,
                   layers: int = PAD_MESH_LAYERS) -> tuple[np.ndarray, np.ndarray]:
    """Vertices ``(V, 3)`` (pad frame) and tetrahedra ``(T, 4)`` of a pad box.

    The box spans the pad's cells in x and y and ``[-thickness, 0]`` in z. Every
    grid hexahedron is split into six tetrahedra around its main diagonal (Kuhn
    subdivision), which keeps neighbouring faces conforming.
    """
    k = max(1, math.ceil(pad.pitch_m / spacing_m - 1e-9))
    nx, ny, nz = pad.cols * k, pad.rows * k, layers
    xs = (np.arange(nx + 1) / nx - 0.5) * pad.cols * pad.pitch_m
    ys = (np.arange(ny + 1) / ny - 0.5) * pad.rows * pad.pitch_m
    zs = (np.arange(nz + 1) / nz - 1.0) * pad.thickness_m
    gx, gy, gz = np.meshgrid(xs, ys, zs, indexing="ij")
    vertices = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)

    def vid(i, j, l):
        return (i * (ny + 1) + j) * (nz + 1) + l

    i, j, l = (a.ravel() for a in np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"))
    corner = {(a, b, c): vid(i + a, j + b, l + c) for a in (0, 1) for b in (0, 1) for c in (0, 1)}
    # The six monotone paths from corner 000 to 111, one tetrahedron each.
    paths = (((1, 0, 0), (1, 1, 0)), ((1, 0, 0), (1, 0, 1)), ((0, 1, 0), (1, 1, 0)),
             ((0, 1, 0), (0, 1, 1)), ((0, 0, 1), (1, 0, 1)), ((0, 0, 1), (0, 1, 1)))
    tets = []
    for a, b in paths:
        tet = np.stack([corner[(0, 0, 0)], corner[a], corner[b], corner[(1, 1, 1)]], axis=1)
        tets.append(tet)
    tets = np.concatenate(tets)
    # Drake wants positive volume (right-handed vertex order): flip the others.
    p = vertices[tets]
    volume = np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), p[:, 3] - p[:, 0])
    flip = volume < 0
    tets[flip] = tets[flip][:, [0, 2, 1, 3]]
    return vertices, tets


def vtk_text(vertices: np.ndarray, tets: np.ndarray, title: str) -> str:
    """A legacy ASCII VTK unstructured grid of tetrahedra (cell type 10)."""
    lines = ["# vtk DataFile Version 3.0", title, "ASCII", "DATASET UNSTRUCTURED_GRID",
             f"POINTS {len(vertices)} double"]
    lines += [f"{x:.9g} {y:.9g} {z:.9g}" for x, y, z in vertices]
    lines.append(f"CELLS {len(tets)} {5 * len(tets)}")
    lines += [f"4 {a} {b} {c} {d}" for a, b, c, d in tets]
    lines.append(f"CELL_TYPES {len(tets)}")
    lines += ["10"] * len(tets)
    return "\n".join(lines) + "\n"


def _rpy(rotation: np.ndarray) -> tuple[float, float, float]:
    """SDFormat roll-pitch-yaw (fixed-axis x, y, z) of a rotation matrix."""
    r = np.asarray(rotation, dtype=float)
    pitch = math.asin(-max(-1.0, min(1.0, r[2, 0])))
    if abs(math.cos(pitch)) > 1e-9:
        roll = math.atan2(r[2, 1], r[2, 2])
        yaw = math.atan2(r[1, 0], r[0, 0])
    else:  # gimbal lock: put everything in yaw
        roll, yaw = 0.0, math.atan2(-r[0, 1], r[1, 1])
    return roll, pitch, yaw


def _pose(xyz, rpy=(0.0, 0.0, 0.0)) -> str:
    values = [*xyz, *rpy]
    values = [0.0 if abs(v) < 1e-12 else v for v in values]
    return "<pose>" + " ".join(f"{v:.12g}" for v in values) + "</pose>"


def _box_inertia(mass: float, size) -> str:
    x, y, z = size
    ixx, iyy, izz = (mass / 12.0 * (b * b + c * c) for b, c in ((y, z), (x, z), (x, y)))
    return (f"<inertial><mass>{mass:.6g}</mass><inertia><ixx>{ixx:.6g}</ixx><iyy>{iyy:.6g}</iyy>"
            f"<izz>{izz:.6g}</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>")


def _inertial_at(mass: float, size, xyz) -> str:
    return _box_inertia(mass, size).replace("<inertial>", f"<inertial>{_pose(xyz)}", 1)


def _material(rgba) -> str:
    color = " ".join(f"{c:.3g}" for c in rgba)
    return f"<material><diffuse>{color}</diffuse><ambient>{color}</ambient></material>"


def _box_visual(name: str, size, xyz, rgba) -> str:
    sx, sy, sz = size
    return (f'<visual name="{name}">{_pose(xyz)}<geometry><box><size>{sx:.6g} {sy:.6g} {sz:.6g}'
            f"</size></box></geometry>{_material(rgba)}</visual>")


def _box_collision(name: str, size, xyz) -> str:
    sx, sy, sz = size
    return (f'<collision name="{name}">{_pose(xyz)}<geometry><box><size>{sx:.6g} {sy:.6g} {sz:.6g}'
            f"</size></box></geometry></collision>")


_BLACK = (0.08, 0.08, 0.08, 1.0)
_GREY = (0.55, 0.56, 0.58, 1.0)
_PAD_RGBA = {"inner": (0.15, 0.35, 0.85, 1.0), "outer": (0.95, 0.55, 0.1, 1.0),
             "tip": (0.2, 0.7, 0.3, 1.0)}


def gripper_sdf(geometry: GripperGeometry = DEFAULT_GRIPPER, materials: dict[str, PadMaterial] = PAD_MATERIALS,
                inertia: GripperInertia = GripperInertia(), pads: tuple[PadLayout, ...] = PADS) -> str:
    """The SDFormat text of the gripper; pad meshes are referenced by relative URI.
    ``pads`` may change the pads' thickness, not where their surfaces and taxels are."""
    g = geometry
    half_stroke = g.stroke_m / 2.0
    housing = (*g.housing_size_xy_m, g.housing_z_m[1] - g.housing_z_m[0])
    housing_z = (g.housing_z_m[0] + g.housing_z_m[1]) / 2.0
    knuckle = (g.knuckle_width_m, g.knuckle_depth_m, g.knuckle_height_m)
    knuckle_z = g.body_length_m - g.knuckle_height_m / 2.0
    base_parts = [
        # Coupling to the flange, the housing, and the knuckle block the fingers hang from
        # (narrower than the open fingers, which reach outside it as on the real 2F-140).
        ('<visual name="coupling">' + _pose((0, 0, 0.007)) +
         "<geometry><cylinder><radius>0.0375</radius><length>0.014</length></cylinder></geometry>"
         + _material(_BLACK) + "</visual>"),
        _box_visual("housing", housing, (0, 0, housing_z), _BLACK),
        _box_visual("knuckle_block", knuckle, (0, 0, knuckle_z), _GREY),
        _box_collision("housing_collision", housing, (0, 0, housing_z)),
        _box_collision("knuckle_collision", knuckle, (0, 0, knuckle_z)),
    ]
    links = [f'<link name="gripper_base">{_inertial_at(inertia.base_mass_kg, (0.09, 0.064, 0.12), (0, 0, 0.06))}'
             + "".join(base_parts) + "</link>"]
    joints = []
    layouts = {pad.name: pad for pad in pads}
    frames = pad_frames_F(g)
    pad_z_low = g.tcp_z_m - g.pad_center_from_tip_m - layouts["inner"].size_m[1] / 2.0
    for finger, sign in zip(FINGERS, (1.0, -1.0)):
        t = g.finger_thickness_m
        pad_t = max(layouts[name].thickness_m for name in ("inner", "outer"))
        # The finger: a link from the knuckle down to the pads, its faces recessed behind
        # the pad surfaces so that what the finger squeezes rests on the pads, then a web
        # between the inner and outer pads carrying the fingertip pad.
        upper_len = pad_z_low - g.body_length_m - 0.001
        upper = ((t - 2 * FINGER_RECESS_M, g.finger_width_m, upper_len),
                 (sign * t / 2, 0, g.body_length_m + upper_len / 2))
        web_len = g.tcp_z_m - layouts["tip"].thickness_m - (g.body_length_m + upper_len)
        web = ((t - 2 * max(pad_t, FINGER_RECESS_M), g.finger_width_m, web_len),
               (sign * t / 2, 0, g.body_length_m + upper_len + web_len / 2))
        parts = [_inertial_at(inertia.finger_mass_kg, (t, g.finger_width_m, g.finger_length_m),
                              (sign * t / 2, 0, g.body_length_m + g.finger_length_m / 2))]
        for part, (size, xyz) in (("upper", upper), ("web", web)):
            parts.append(_box_visual(f"{finger}_{part}_visual", size, xyz, _GREY))
            parts.append(_box_collision(f"{finger}_{part}_collision", size, xyz))
        for pad in pads:
            X = frames[(finger, pad.name)]
            material = materials[pad.name]
            rpy = _rpy(X[:3, :3])
            # The visual box, centred half a thickness below the sensing surface.
            centre = X[:3, 3] - X[:3, 2] * pad.thickness_m / 2.0
            size = (pad.size_m[0], pad.size_m[1], pad.thickness_m)
            parts.append(
                f'<visual name="{pad_geometry_name(finger, pad.name)}_visual">{_pose(centre, rpy)}'
                f"<geometry><box><size>{size[0]:.6g} {size[1]:.6g} {size[2]:.6g}</size></box></geometry>"
                f"{_material(_PAD_RGBA[pad.name])}</visual>")
            parts.append(
                f'<collision name="{pad_geometry_name(finger, pad.name)}">{_pose(X[:3, 3], rpy)}'
                f"<geometry><mesh><uri>{pad_mesh_name(pad)}</uri></mesh></geometry>"
                "<drake:proximity_properties><drake:compliant_hydroelastic/>"
                f"<drake:hydroelastic_modulus>{material.hydroelastic_modulus_pa:.6g}</drake:hydroelastic_modulus>"
                f"<drake:hunt_crossley_dissipation>{material.hunt_crossley_dissipation_s_per_m:.6g}"
                "</drake:hunt_crossley_dissipation>"
                f"<drake:mu_dynamic>{material.mu_dynamic:.6g}</drake:mu_dynamic>"
                f"<drake:mu_static>{material.mu_static:.6g}</drake:mu_static>"
                "</drake:proximity_properties></collision>")
        links.append(f'<link name="{finger_body_name(finger)}">' + "".join(parts) + "</link>")
        joints.append(
            f'<joint name="{finger_joint_name(finger)}" type="prismatic"><parent>gripper_base</parent>'
            f"<child>{finger_body_name(finger)}</child><axis><xyz>{sign:g} 0 0</xyz>"
            f"<limit><lower>0</lower><upper>{half_stroke:.6g}</upper>"
            f"<effort>{inertia.max_finger_force_n:.6g}</effort>"
            f"<velocity>{inertia.max_finger_speed_m_per_s:.6g}</velocity></limit>"
            "<dynamics><damping>1.0</damping></dynamics></axis></joint>")
    body = "\n    ".join(links + joints)
    return ('<?xml version="1.0"?>\n'
            "<!-- Generated by actor_drake.world.gripper_model from actor_drake.tactile.layout;"
            " do not edit. -->\n"
            '<sdf version="1.9" xmlns:drake="http://drake.mit.edu">\n'
            f'  <model name="{MODEL_NAME}">\n    {body}\n  </model>\n</sdf>\n')


def model_files(geometry: GripperGeometry = DEFAULT_GRIPPER,
                materials: dict[str, PadMaterial] = PAD_MATERIALS,
                pads: tuple[PadLayout, ...] = PADS) -> dict[str, str]:
    """File name -> text of every file of the model."""
    files = {SDF_NAME: gripper_sdf(geometry, materials, pads=pads)}
    for pad in pads:
        vertices, tets = pad_tetrahedra(pad)
        files[pad_mesh_name(pad)] = vtk_text(vertices, tets, f"{pad.name} tactile pad, pad frame P")
    return files


def write_model(out_dir: Path | str = MODEL_DIR, geometry: GripperGeometry = DEFAULT_GRIPPER,
                materials: dict[str, PadMaterial] = PAD_MATERIALS,
                pads: tuple[PadLayout, ...] = PADS) -> Path:
    """Write the model's files into ``out_dir``; returns the SDFormat file's path."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for name, text in model_files(geometry, materials, pads).items():
        (out_dir / name).write_text(text)
    return out_dir / SDF_NAME


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="Regenerate the Robotiq 2F-140 model from the taxel layout.")
    parser.add_argument("--out", default=str(MODEL_DIR), help="output directory")
    args = parser.parse_args(argv)
    print(write_model(args.out))


if __name__ == "__main__":
    main()
