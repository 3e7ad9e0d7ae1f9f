"""Generator families of each category: the parametric generator ("classic", the family of
the nine test objects) and freeform families (:mod:`actor_drake.objects.freeform`) with
the variety of real containers.

Training draws (:func:`make_training_object`) mix a category's training families; one
family per category, :data:`HELD_OUT_FAMILIES`, is never drawn for training, so that the
validation split made of it measures generalisation to a style of shape the network has
not seen (not interpolation between training instances). Each held-out family combines
features that training shows only in other categories or other combinations.
"""

from __future__ import annotations

import zlib
from typing import Callable

import numpy as np

from actor_drake.errors import ConfigError, MeshError, UnknownCategoryError
from actor_drake.objects.freeform import FreeformParameters

Draw = Callable[[np.random.Generator], FreeformParameters]


def _u(rng, low, high) -> float:
    return float(rng.uniform(low, high))


def _knots(rng, count: int, low: float, high: float) -> tuple[float, ...]:
    return tuple(float(v) for v in rng.uniform(low, high, count))


def _beads(rng, probability: float, max_count: int = 3, depth: float = 0.04):
    if rng.random() >= probability:
        return ()
    return tuple((_u(rng, 0.1, 0.9), float(rng.choice([-1.0, 1.0])) * _u(rng, 0.01, depth), _u(rng, 0.02, 0.06))
                 for _ in range(int(rng.integers(1, max_count + 1))))


def _steps(rng, probability: float):
    if rng.random() >= probability:
        return ()
    return ((_u(rng, 0.2, 0.8), float(rng.choice([-1.0, 1.0])) * _u(rng, 0.02, 0.06)),)


def _dents(rng, probability: float, avoid_x: bool):
    """Up to two dents of 1 to 4 mm, away from the +-x sides where handles join."""
    if rng.random() >= probability:
        return ()
    dents = []
    for _ in range(int(rng.integers(1, 3))):
        angle = _u(rng, 0.35, np.pi - 0.35) * float(rng.choice([-1.0, 1.0])) if avoid_x else _u(rng, -np.pi, np.pi)
        dents.append((angle, _u(rng, 0.2, 0.8), _u(rng, 0.001, 0.004), _u(rng, 0.008, 0.02)))
    return tuple(dents)


def _cap(rng) -> dict:
    return {"cap_height_m": _u(rng, 0.012, 0.03), "cap_tier_ratio": float(rng.choice([0.0, 0.0, _u(rng, 0.3, 0.55)]))}


def _handle(rng, kinds, side: float, span=(0.45, 0.85), clearance=(0.015, 0.032), radius=(0.004, 0.009)) -> dict:
    return {"handle": str(rng.choice(kinds)), "handle_side": side, "handle_span_ratio": _u(rng, *span),
            "handle_centre_ratio": _u(rng, 0.4, 0.65), "handle_clearance_m": _u(rng, *clearance),
            "handle_radius_m": _u(rng, *radius), "handle_aspect": _u(rng, 0.5, 1.0)}


def _trigger(rng, radius_m: float) -> dict:
    collar = _u(rng, 0.013, 0.018)
    return {"collar_radius_m": collar, "collar_height_m": _u(rng, 0.012, 0.022), "head_height_m": _u(rng, 0.045, 0.07),
            "head_width_ratio": _u(rng, 1.15, 1.4), "head_back_m": _u(rng, 0.012, 0.026),
            "nozzle_reach_m": _u(rng, 0.035, 0.06), "trigger_length_m": _u(rng, 0.025, 0.045),
            "radius_m": radius_m}


# --- bottles ----------------------------------------------------------------------------------

def _bottle(rng, family: str, aspect, exponent) -> FreeformParameters:
    radius = _u(rng, 0.026, 0.048)
    return FreeformParameters(
        category="bottle", family=family, height_m=_u(rng, 0.14, 0.30), radius_m=radius,
        body_knots=_knots(rng, int(rng.integers(3, 6)), 0.75, 1.0), beads=_beads(rng, 0.3), steps=_steps(rng, 0.2),
        base_fillet_ratio=_u(rng, 0.08, 0.3), section_aspect=_u(rng, *aspect), section_exponent=_u(rng, *exponent),
        top="cap", shoulder_ratio=_u(rng, 0.45, 0.9), shoulder_exponent=_u(rng, 0.5, 2.5),
        neck_radius_m=_u(rng, 0.3, 0.5) * radius * min(aspect), neck_length_m=_u(rng, 0.005, 0.07),
        neck_offset_m=float(rng.choice([0.0, 0.0, _u(rng, -0.3, 0.3) * radius * (1 - 0.5 * min(aspect))])),
        dents=_dents(rng, 0.25, avoid_x=False), **_cap(rng))


def bottle_freeform(rng):
    """Round bottles of any smooth profile, with beads, steps, dents, plain or two-tier caps."""
    return _bottle(rng, "freeform", (0.9, 1.0), (2.0, 2.2))


def bottle_flask(rng):
    """Flattened bottles: elliptical sections, some with an off-centre neck."""
    return _bottle(rng, "flask", (0.5, 0.85), (2.0, 3.0))


def bottle_square(rng):
    """Held out: rounded-square bottles (square sections are trained only on cans and detergents)."""
    return _bottle(rng, "square", (0.8, 1.0), (4.0, 8.0))


# --- cans -------------------------------------------------------------------------------------

def _can(rng, family: str, aspect, exponent, height) -> FreeformParameters:
    radius = _u(rng, 0.025, 0.055)
    return FreeformParameters(
        category="can", family=family, height_m=_u(rng, *height), radius_m=radius,
        body_knots=_knots(rng, 3, 0.94, 1.0), beads=_beads(rng, 0.5, 4, 0.03), steps=_steps(rng, 0.2),
        base_fillet_ratio=_u(rng, 0.05, 0.2), section_aspect=_u(rng, *aspect), section_exponent=_u(rng, *exponent),
        top="lid", shoulder_ratio=_u(rng, 0.85, 0.97), shoulder_exponent=_u(rng, 0.8, 1.5),
        neck_radius_m=_u(rng, 0.8, 0.97) * radius * min(aspect), neck_length_m=_u(rng, 0.002, 0.012),
        dents=_dents(rng, 0.3, avoid_x=False))


def can_freeform(rng):
    """Round cans and tins: beads and grooves, steps, dents, slight tapers and bulges."""
    return _can(rng, "freeform", (0.95, 1.0), (2.0, 2.2), (0.06, 0.18))


def can_rectangular(rng):
    """Rectangular tins (rounded-rectangle sections)."""
    return _can(rng, "rectangular", (0.55, 1.0), (3.5, 8.0), (0.05, 0.14))


def can_oval(rng):
    """Held out: oval tins (ellipses are trained only on other categories)."""
    return _can(rng, "oval", (0.5, 0.8), (2.0, 2.6), (0.04, 0.12))


# --- cups -------------------------------------------------------------------------------------

def _cup(rng, family: str, handles, handle_probability: float) -> FreeformParameters:
    radius = _u(rng, 0.028, 0.055)
    handle = _handle(rng, handles, 1.0) if rng.random() < handle_probability else {}
    knots = (_u(rng, 0.55, 1.0),) + _knots(rng, int(rng.integers(1, 4)), 0.75, 1.0) + (_u(rng, 0.85, 1.0),)
    return FreeformParameters(
        category="cup", family=family, height_m=_u(rng, 0.06, 0.16), radius_m=radius, body_knots=knots,
        beads=_beads(rng, 0.15, 2, 0.03), steps=_steps(rng, 0.1), section_aspect=_u(rng, 0.88, 1.0),
        section_exponent=2.0, top="open", wall_thickness_m=_u(rng, 0.0018, 0.005),
        base_thickness_m=_u(rng, 0.005, 0.012), dents=_dents(rng, 0.1, avoid_x=True), **handle)


def cup_freeform(rng):
    """Cups, tumblers and mugs of any smooth profile; loop and ear handles of any size."""
    return _cup(rng, "freeform", ("loop", "ear"), 0.55)


def cup_square_handle(rng):
    """Held out: mugs with a D-shaped handle with a straight grip (trained only on detergents)."""
    return _cup(rng, "square-handle", ("square",), 1.0)


# --- wine glasses -----------------------------------------------------------------------------

def _glass(rng, family: str, bowl_depth, knots) -> FreeformParameters:
    height = _u(rng, 0.12, 0.25)
    return FreeformParameters(
        category="wineglass", family=family, height_m=height, radius_m=_u(rng, 0.025, 0.055),
        body_knots=knots, top="glass", stem_ratio=1.0 - _u(rng, *bowl_depth), stem_radius_m=_u(rng, 0.0035, 0.007),
        foot_radius_ratio=_u(rng, 0.65, 1.1), wall_thickness_m=_u(rng, 0.0015, 0.003),
        base_thickness_m=_u(rng, 0.004, 0.01))


def wineglass_freeform(rng):
    """Stemmed glasses with deep bowls of any smooth shape (flutes, tulips, balloons)."""
    knots = (0.1, _u(rng, 0.55, 0.9), _u(rng, 0.8, 1.0), _u(rng, 0.7, 1.0), _u(rng, 0.6, 1.0))
    return _glass(rng, "freeform", (0.4, 0.7), knots)


def wineglass_coupe(rng):
    """Held out: coupes, shallow wide bowls opening to the rim."""
    knots = (0.1, _u(rng, 0.7, 0.9), _u(rng, 0.92, 1.0), 1.0)
    return _glass(rng, "coupe", (0.22, 0.35), knots)


# --- spray bottles ----------------------------------------------------------------------------

def _spray(rng, family: str, aspect, exponent) -> FreeformParameters:
    radius = _u(rng, 0.028, 0.05)
    trigger = _trigger(rng, radius)
    return FreeformParameters(
        category="spray", family=family, height_m=_u(rng, 0.18, 0.29), radius_m=radius,
        body_knots=_knots(rng, int(rng.integers(3, 6)), 0.8, 1.0), beads=_beads(rng, 0.2), steps=_steps(rng, 0.15),
        base_fillet_ratio=_u(rng, 0.1, 0.3), section_aspect=_u(rng, *aspect), section_exponent=_u(rng, *exponent),
        top="trigger", shoulder_ratio=_u(rng, 0.55, 0.9), shoulder_exponent=_u(rng, 0.6, 2.0),
        neck_radius_m=trigger["collar_radius_m"] - 0.002, dents=_dents(rng, 0.15, avoid_x=True),
        trigger={k: v for k, v in trigger.items() if k != "radius_m"})


def spray_freeform(rng):
    """Round trigger sprays of any smooth profile."""
    return _spray(rng, "freeform", (0.92, 1.0), (2.0, 2.2))


def spray_flat(rng):
    """Held out: flattened trigger sprays (flat bodies are trained on bottles and detergents)."""
    return _spray(rng, "flat", (0.5, 0.8), (2.0, 4.0))


# --- detergents -------------------------------------------------------------------------------

def _detergent(rng, family: str, offset: bool) -> FreeformParameters:
    radius = _u(rng, 0.04, 0.075)
    aspect = _u(rng, 0.45, 0.85)
    handle = _handle(rng, ("loop", "square"), -1.0, span=(0.5, 0.9), clearance=(0.018, 0.035),
                     radius=(0.006, 0.011)) if rng.random() < 0.5 else {}
    neck = _u(rng, 0.013, 0.026)
    return FreeformParameters(
        category="detergent", family=family, height_m=_u(rng, 0.15, 0.29), radius_m=radius,
        body_knots=_knots(rng, int(rng.integers(3, 5)), 0.8, 1.0), beads=_beads(rng, 0.15), steps=_steps(rng, 0.2),
        base_fillet_ratio=_u(rng, 0.08, 0.3), section_aspect=aspect, section_exponent=_u(rng, 2.0, 5.0), top="cap",
        shoulder_ratio=_u(rng, 0.5, 0.85), shoulder_exponent=_u(rng, 0.5, 1.6), neck_radius_m=neck,
        neck_length_m=_u(rng, 0.005, 0.02),
        neck_offset_m=_u(rng, 0.3, 0.6) * (radius - neck) * float(rng.choice([-1.0, 1.0])) if offset else 0.0,
        dents=_dents(rng, 0.15, avoid_x=True), cap_height_m=_u(rng, 0.016, 0.035),
        cap_tier_ratio=float(rng.choice([0.0, _u(rng, 0.3, 0.55)])), **handle)


def detergent_freeform(rng):
    """Flattened containers (ellipses to rounded rectangles), with or without a handle."""
    return _detergent(rng, "freeform", offset=False)


def detergent_offset(rng):
    """Held out: flattened containers with an off-centre neck (trained only on bottles)."""
    return _detergent(rng, "offset-neck", offset=True)


#: Freeform families of each category: name -> (draw, weight among the training families).
FREEFORM_FAMILIES: dict[str, dict[str, tuple[Draw, float]]] = {
    "bottle": {"freeform": (bottle_freeform, 0.35), "flask": (bottle_flask, 0.25), "square": (bottle_square, 0.0)},
    "can": {"freeform": (can_freeform, 0.45), "rectangular": (can_rectangular, 0.15), "oval": (can_oval, 0.0)},
    "cup": {"freeform": (cup_freeform, 0.6), "square-handle": (cup_square_handle, 0.0)},
    "wineglass": {"freeform": (wineglass_freeform, 0.6), "coupe": (wineglass_coupe, 0.0)},
    "spray": {"freeform": (spray_freeform, 0.6), "flat": (spray_flat, 0.0)},
    "detergent": {"freeform": (detergent_freeform, 0.6), "offset-neck": (detergent_offset, 0.0)},
}
#: Weight of the parametric generator (the test objects' family) in training draws.
CLASSIC_WEIGHT = 0.4
#: The validation family of each category, never drawn for training.
HELD_OUT_FAMILIES: dict[str, str] = {"bottle": "square", "can": "oval", "cup": "square-handle",
                                     "wineglass": "coupe", "spray": "flat", "detergent": "offset-neck"}

_MAX_TRIES = 50


def families(category: str) -> tuple[str, ...]:
    """Every family of ``category``, ``"classic"`` first."""
    return ("classic",) + tuple(FREEFORM_FAMILIES[category])


def training_families(category: str) -> dict[str, float]:
    """The families drawn for training and their probabilities."""
    weights = {"classic": CLASSIC_WEIGHT, **{name: w for name, (_, w) in FREEFORM_FAMILIES[category].items()
                                             if name != HELD_OUT_FAMILIES[category]}}
    total = sum(weights.values())
    return {name: w / total for name, w in weights.items()}


def make_family_object(category: str, seed: int, family: str | None = None):
    """An instance of ``family`` of ``category`` (None: a training family drawn from the seed);
    the same arguments give the same mesh. A freeform draw whose profile or handle would be
    invalid is redrawn; draws inside a test object's held-out box are rejected as in the
    parametric generators."""
    from actor_drake.objects.catalog import build, check_category, sample_parameters
    from actor_drake.objects.test_objects import is_held_out

    check_category(category)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"seed must be a non-negative integer, got {seed!r}")
    rng = np.random.default_rng([int(seed), zlib.crc32(category.encode()), zlib.crc32(b"families")])
    drawn = _draw_training_family(category, rng)
    family = drawn if family is None else family
    if family == "classic":
        return build(sample_parameters(category, rng))
    if family not in FREEFORM_FAMILIES[category]:
        raise UnknownCategoryError(f"unknown family {family!r} of {category}; valid: {', '.join(families(category))}")
    draw = FREEFORM_FAMILIES[category][family][0]
    last_error: Exception | None = None
    for _ in range(_MAX_TRIES):
        params = draw(rng)
        if is_held_out(params):
            continue
        try:
            return build(params)
        except (ValueError, MeshError) as error:  # a crossing profile, a folding handle: draw again
            last_error = error
    raise RuntimeError(f"no valid {category} {family} instance in {_MAX_TRIES} draws: {last_error}")


def _draw_training_family(category: str, rng: np.random.Generator) -> str:
    names, weights = zip(*training_families(category).items())
    return names[int(rng.choice(len(names), p=np.asarray(weights)))]


def training_family(category: str, seed: int) -> str:
    """The family that :func:`make_training_object` draws for ``(category, seed)``."""
    return _draw_training_family(category, np.random.default_rng(
        [int(seed), zlib.crc32(category.encode()), zlib.crc32(b"families")]))


def make_training_object(category: str, seed: int = 0):
    """A training instance: a family drawn among the training families, then its shape."""
    return make_family_object(category, seed)


def make_held_out_family_object(category: str, seed: int = 0):
    """An instance of the category's held-out family (:data:`HELD_OUT_FAMILIES`)."""
    return make_family_object(category, seed, HELD_OUT_FAMILIES[category])


__all__ = ["CLASSIC_WEIGHT", "FREEFORM_FAMILIES", "HELD_OUT_FAMILIES", "families", "make_family_object",
           "make_held_out_family_object", "make_training_object", "training_families", "training_family"]
