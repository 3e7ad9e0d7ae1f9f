"""Freeform bodies: the shapes real containers have and the six parametric generators do not.

One builder covers every category's freeform families (see ``families``): a revolved
profile whose body radius follows a random smooth curve (shoulders, waists, tapers, bulges,
beads and grooves), deformed after revolving into a non-circular section (a superellipse:
ellipses and rounded rectangles), with an optional off-centre neck, small dents, and a top
(screw or two-tier cap, trigger head, can lid, an open rim with an inner wall, or a stemmed
bowl), plus handles of several shapes. Every deformation maps the rings of the revolved
mesh radially or shifts them whole, so the mesh stays a closed, embedded volume.

Axes as elsewhere: z up, resting on z = 0, body axis on z; the section's long half-width
(``radius_m``) lies along x, where handles (and a spray's nozzle) attach, so a deformed
section leaves a handle's joints where the round profile has them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh
from scipy.interpolate import PchipInterpolator

from actor_drake.objects import parts, profiles

SEGMENTS = 36
BODY_RINGS = 30
#: Rings of an open vessel's wall (its inside doubles them).
WALL_RINGS = 20

#: Tops a freeform body can have.
TOPS = ("cap", "trigger", "lid", "open", "glass")
#: Handle shapes: a rounded loop, an "ear" bulging at the top, a D with a straight grip.
HANDLES = ("none", "loop", "ear", "square")


@dataclass(frozen=True)
class FreeformParameters:
    """A freeform instance (metres; ratios are dimensionless). Built by :func:`make_freeform`."""

    category: str
    family: str
    height_m: float
    radius_m: float
    """Half-width of the body along x at its widest."""
    body_knots: tuple[float, ...] = (1.0, 1.0, 1.0)
    """Body radius over ``radius_m`` at evenly spaced heights of the body (or the bowl of a
    glass), joined by a monotone cubic (PCHIP); rescaled so that the widest is 1."""
    beads: tuple[tuple[float, float, float], ...] = ()
    """Radial beads (> 0) or grooves (< 0): ``(height over the body, depth over radius, width over the body)``."""
    steps: tuple[tuple[float, float], ...] = ()
    """Steps of the body radius: ``(height over the body, change over radius)``, smoothed over 3 %."""
    base_fillet_ratio: float = 0.15
    section_aspect: float = 1.0
    """Half-depth along y over the half-width along x (< 1: a flattened body)."""
    section_exponent: float = 2.0
    """Superellipse exponent of the section: 2 an ellipse, larger towards a rounded rectangle."""
    top: str = "cap"
    shoulder_ratio: float = 0.7
    """Closed tops: where the shoulder starts, as a fraction of the height below the neck."""
    shoulder_exponent: float = 1.0
    neck_radius_m: float = 0.013
    neck_length_m: float = 0.02
    neck_offset_m: float = 0.0
    """Shift of the neck along x off the body's axis, eased in over the shoulder."""
    cap_height_m: float = 0.018
    cap_tier_ratio: float = 0.0
    """A second, narrower tier on the cap (sport and flip caps): its share of the cap's height."""
    wall_thickness_m: float = 0.003
    base_thickness_m: float = 0.008
    stem_ratio: float = 0.4
    """Glasses: height of the bowl's bottom over the height."""
    stem_radius_m: float = 0.005
    foot_radius_ratio: float = 0.8
    dents: tuple[tuple[float, float, float, float], ...] = ()
    """``(angle rad, height over the body, depth m, width m)``: smooth inward dents."""
    handle: str = "none"
    handle_side: float = 1.0
    """+1: the handle on +x (mugs), -1: on -x (jugs)."""
    handle_span_ratio: float = 0.5
    handle_centre_ratio: float = 0.5
    """Height of the handle's middle as a fraction of the body below the shoulder."""
    handle_clearance_m: float = 0.022
    handle_radius_m: float = 0.006
    handle_aspect: float = 0.8
    trigger: dict = field(default_factory=dict)
    """Trigger heads: keyword values of :class:`~actor_drake.objects.spray.SprayParameters`."""

    @property
    def CATEGORY(self) -> str:  # noqa: N802 (the parametric generators' class attribute)
        return self.category


def smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def body_radius(p: FreeformParameters, u: np.ndarray) -> np.ndarray:
    """Body radius (m) at fractions ``u`` of the body's height: the knots' smooth curve
    plus the beads, grooves and steps."""
    u = np.asarray(u, float)
    knots = np.asarray(p.body_knots, float)
    curve = PchipInterpolator(np.linspace(0.0, 1.0, len(knots)), knots / knots.max())(np.clip(u, 0.0, 1.0))
    for centre, depth, width in p.beads:
        curve = curve + depth * np.exp(-(((u - centre) / width) ** 2))
    for at, change in p.steps:
        curve = curve + change * smoothstep((u - at) / 0.03 + 0.5)
    return p.radius_m * curve


def _tiered_cap(bottom_z_m: float, radius_m: float, height_m: float, tier_ratio: float) -> np.ndarray:
    """A cap profile from the neck: out to ``radius_m``, up, and with ``tier_ratio`` > 0 a
    narrower upper tier; rounded top edge, closed on the axis."""
    edge = min(0.002, 0.3 * height_m)
    top = bottom_z_m + height_m
    if tier_ratio <= 0.0:
        return profiles.join([[radius_m, bottom_z_m]],
                             profiles.arc([radius_m - edge, top - edge], edge, 0.0, np.pi / 2, 4), [[0.0, top]])
    split = top - tier_ratio * height_m
    upper = 0.6 * radius_m
    return profiles.join([[radius_m, bottom_z_m]], [[radius_m, split]], [[upper, split + 1e-3]],
                         profiles.arc([upper - 0.6 * edge, top - 0.6 * edge], 0.6 * edge, 0.0, np.pi / 2, 3),
                         [[0.0, top]])


def _closed_profile(p: FreeformParameters):
    """Profile of a closed body and the heights (shoulder start, neck bottom, top of the
    revolved part) that the section blend and handles need."""
    fillet = min(p.base_fillet_ratio * p.radius_m, 0.3 * p.radius_m)
    if p.top == "lid":
        shoulder_top = p.height_m - 0.0024
        neck_bottom = shoulder_top - p.neck_length_m
    elif p.top == "trigger":
        head = float(p.trigger["head_height_m"])
        collar_top = p.height_m - head
        collar_bottom = collar_top - float(p.trigger["collar_height_m"])
        shoulder_top = collar_bottom - 0.006
        neck_bottom = shoulder_top
    else:
        cap_bottom = p.height_m - p.cap_height_m
        shoulder_top = cap_bottom - p.neck_length_m
        neck_bottom = shoulder_top
    shoulder_start = fillet + p.shoulder_ratio * (neck_bottom - fillet)
    z_body = np.linspace(fillet, shoulder_start, BODY_RINGS)
    r_body = body_radius(p, (z_body - fillet) / (shoulder_start - fillet))
    r0 = float(r_body[0])
    base = profiles.arc([r0 - fillet, fillet], fillet, -np.pi / 2, 0.0, 4)
    s = np.linspace(0.0, 1.0, 11)[1:]
    neck_r = p.neck_radius_m
    r_shoulder = neck_r + (r_body[-1] - neck_r) * np.cos(0.5 * np.pi * s) ** p.shoulder_exponent
    shoulder = np.column_stack([r_shoulder, shoulder_start + s * (shoulder_top - shoulder_start)])
    pieces = [[[0.0, 0.0]], base, np.column_stack([r_body, z_body]), shoulder]
    if p.top == "cap":
        pieces += [[[neck_r, p.height_m - p.cap_height_m]],
                   _tiered_cap(p.height_m - p.cap_height_m, neck_r + 0.0015, p.cap_height_m, p.cap_tier_ratio)]
    elif p.top == "lid":  # a can's necked top: rim bead and a recessed lid
        bead = 0.0012
        lid_z = p.height_m - 0.004
        pieces += [profiles.arc([neck_r - bead, p.height_m - bead], bead, 0.0, np.pi, 5),
                   [[neck_r - 2 * bead - 0.001, lid_z], [0.0, lid_z]]]
    else:  # trigger: a collar; the head is a separate part
        collar_r = float(p.trigger["collar_radius_m"])
        pieces += [[[neck_r, collar_bottom], [collar_r, collar_bottom]],
                   profiles.arc([collar_r - 0.0015, collar_top - 0.0015], 0.0015, 0.0, 0.5 * np.pi, 3),
                   [[0.0, collar_top]]]
    return profiles.join(*pieces), fillet, shoulder_start, neck_bottom


def _open_profile(p: FreeformParameters):
    """Profile of an open vessel (cup or glass) with its inner wall, and the body's heights."""
    if p.top == "open":
        fillet = min(0.004, 0.1 * p.radius_m)
        z_wall = fillet + (p.height_m - fillet) * np.sin(np.linspace(0.0, 0.5 * np.pi, WALL_RINGS))
        r_wall = body_radius(p, (z_wall - fillet) / (p.height_m - fillet))
        base = profiles.arc([float(r_wall[0]) - fillet, fillet], fillet, -np.pi / 2, 0.0, 4)
        outside = profiles.join([[0.0, 0.0]], base, np.column_stack([r_wall, z_wall]))
        wall_start = len(outside) - len(z_wall)
        floor = p.base_thickness_m
        return profiles.vessel_profile(outside, wall_start, p.wall_thickness_m, floor), fillet, p.height_m
    # A glass: foot, stem, and the bowl from the stem up to the rim.
    r_foot = p.foot_radius_ratio * p.radius_m
    tf, r_stem = 0.004, p.stem_radius_m
    edge = profiles.arc([r_foot - 0.5 * tf, 0.5 * tf], 0.5 * tf, -0.5 * np.pi, 0.5 * np.pi, 5)
    s = np.linspace(0.0, 1.0, 5)[1:]
    rise = 0.01
    foot_top = np.column_stack([r_stem + (r_foot - 0.5 * tf - r_stem) * (1.0 - s) ** 2, tf + rise * s])
    z_bowl = max(p.stem_ratio * p.height_m, tf + rise + 0.01)
    stem = profiles.line(foot_top[-1], [r_stem, z_bowl], 3)
    u = np.sin(np.linspace(0.0, 0.5 * np.pi, WALL_RINGS))
    bowl = np.column_stack([np.maximum(body_radius(p, u), r_stem), z_bowl + u * (p.height_m - z_bowl)])
    outside = profiles.join([[0.0, 0.0]], edge, foot_top, stem, bowl[1:])
    wall_start = len(outside) - len(bowl) + 1
    profile = profiles.vessel_profile(outside, wall_start, p.wall_thickness_m, z_bowl + p.base_thickness_m,
                                      rim_points=4)
    return profile, z_bowl, p.height_m


def _deform(mesh: trimesh.Trimesh, p: FreeformParameters, body_low_m: float, body_high_m: float,
            round_at_m: float) -> None:
    """Superellipse section, dents, and the neck's offset, applied in place to the revolved
    mesh. The section is full up to ``body_high_m`` and round from ``round_at_m`` up; on
    the shoulder between them it eases with the radius (full at the body's radius, round at
    the neck's), so that the shoulder never stands out of the flattened body."""
    v = mesh.vertices.copy()
    x, y, z = v[:, 0], v[:, 1], v[:, 2]
    theta = np.arctan2(y, x)
    n, b = p.section_exponent, p.section_aspect
    rho = (np.abs(np.cos(theta)) ** n + np.abs(np.sin(theta) / b) ** n) ** (-1.0 / n)
    blend = np.ones_like(z)
    if round_at_m > body_high_m:
        r_body = float(body_radius(p, np.array(1.0)))
        shoulder = smoothstep((np.hypot(x, y) - p.neck_radius_m) / max(r_body - p.neck_radius_m, 1e-6))
        blend = np.where(z <= body_high_m, 1.0, np.where(z >= round_at_m, 0.0, shoulder))
    scale = 1.0 + blend * (rho - 1.0)
    height = max(body_high_m - body_low_m, 1e-6)
    for angle, at, depth, width in p.dents:
        z0 = body_low_m + at * height
        d_theta = np.angle(np.exp(1j * (theta - angle)))
        local_r = np.maximum(np.hypot(x, y), 1e-6)
        arc_m = d_theta * local_r
        scale = scale * (1.0 - depth / p.radius_m * np.exp(-((arc_m / width) ** 2) - (((z - z0) / width) ** 2)))
    v[:, 0] = x * scale
    v[:, 1] = y * scale
    if p.neck_offset_m:
        v[:, 0] += p.neck_offset_m * smoothstep((z - body_high_m) / max(round_at_m - body_high_m, 1e-6))
    mesh.vertices = v


def _handle(p: FreeformParameters, z_low_m: float, z_high_m: float, wall_radius, open_vessel: bool):
    """A handle between heights of the body below its shoulder, on the side ``handle_side``."""
    span = p.handle_span_ratio * (z_high_m - z_low_m)
    centre = z_low_m + p.handle_centre_ratio * (z_high_m - z_low_m)
    z_top = min(centre + 0.5 * span, z_high_m - p.handle_radius_m - 0.004)
    z_bottom = max(centre - 0.5 * span, z_low_m + p.handle_radius_m + 0.002)
    if z_top - z_bottom < 3.0 * p.handle_radius_m:
        raise ValueError("no room for the handle")
    depth = 0.35 * p.wall_thickness_m if open_vessel else min(0.015, 0.5 * float(wall_radius(z_top)))
    x_top, x_bottom = float(wall_radius(z_top)) - depth, float(wall_radius(z_bottom)) - depth
    widest = float(np.max(wall_radius(np.linspace(z_bottom, z_top, 16))))
    reach = widest + p.handle_clearance_m + p.handle_radius_m
    if p.handle == "square":  # out, straight down, back in, with rounded corners
        corner = min(0.35 * (z_top - z_bottom), 0.4 * (reach - max(x_top, x_bottom)))
        corner = max(corner, 1.6 * p.handle_radius_m * p.handle_aspect)
        t = np.linspace(0.0, 0.5 * np.pi, 5)
        top_corner = np.column_stack([reach - corner + corner * np.sin(t), z_top - corner + corner * np.cos(t)])
        bottom_corner = np.column_stack([reach - corner + corner * np.cos(t), z_bottom + corner - corner * np.sin(t)])
        xz = np.vstack([[x_top, z_top], [0.5 * (x_top + reach - corner), z_top], top_corner,
                        bottom_corner, [0.5 * (x_bottom + reach - corner), z_bottom], [x_bottom, z_bottom]])
        xz = profiles.join(xz)
    else:
        grip = (reach - 0.125 * (x_top + x_bottom)) / 0.75
        bulge_top = 1.25 if p.handle == "ear" else 1.0
        bulge_bottom = 0.8 if p.handle == "ear" else 1.0
        controls = np.array([[x_top, z_top], [x_top + bulge_top * (grip - x_top), z_top + 0.15 * span * (bulge_top - 1)],
                             [x_bottom + bulge_bottom * (grip - x_bottom), z_bottom], [x_bottom, z_bottom]])
        t = np.linspace(0.0, 1.0, 16)[:, None]
        weights = np.hstack([(1 - t) ** 3, 3 * t * (1 - t) ** 2, 3 * t ** 2 * (1 - t), t ** 3])
        xz = weights @ controls
    path = np.column_stack([p.handle_side * xz[:, 0], np.zeros(len(xz)), xz[:, 1]])
    return parts.sweep_tube(path, p.handle_radius_m, sides=12, aspect=p.handle_aspect)


def make_freeform(p: FreeformParameters) -> trimesh.Trimesh:
    """The closed mesh of a freeform instance (z up, axis on z; the caller places it on z = 0).
    Raises ValueError for parameters whose profile crosses itself or whose handle folds."""
    if p.top not in TOPS or p.handle not in HANDLES:
        raise ValueError(f"unknown top {p.top!r} or handle {p.handle!r}")
    open_vessel = p.top in ("open", "glass")
    if open_vessel:
        profile, low, high = _open_profile(p)
        round_at = high
    else:
        profile, low, high, round_at = _closed_profile(p)
        if p.top == "lid":  # a can's lid keeps the body's section
            round_at = high
    mesh = profiles.revolve(profile, SEGMENTS)
    # Half a step of turn: no meridian exactly on +-x, where parts are unioned on.
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / SEGMENTS, [0.0, 0.0, 1.0]))
    _deform(mesh, p, low, high, round_at)
    extra = []
    if p.top == "trigger":
        from actor_drake.objects.spray import SprayParameters, trigger_head

        spray = SprayParameters(height_m=p.height_m, **p.trigger)
        collar_top = p.height_m - float(p.trigger["head_height_m"])
        head = trigger_head(spray, collar_top)
        if p.neck_offset_m:
            for part in head:
                part.apply_translation([p.neck_offset_m, 0.0, 0.0])
        extra += head
    if p.handle != "none":
        outer = profile[(profile[:, 1] >= low - 1e-9) & (profile[:, 1] <= high + 1e-9)]
        outer = outer[: int(np.argmax(outer[:, 1])) + 1] if open_vessel else outer
        order = np.argsort(outer[:, 1])

        def wall_radius(z):
            return np.interp(z, outer[order, 1], outer[order, 0])

        extra.append(_handle(p, low, high, wall_radius, open_vessel))
    if extra:
        return parts.union([mesh, *extra])
    return mesh


__all__ = ["FreeformParameters", "HANDLES", "TOPS", "body_radius", "make_freeform"]
