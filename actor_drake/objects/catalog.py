"""The six categories: parameter types, training draws and mesh construction."""

from __future__ import annotations

import zlib

import numpy as np
import trimesh

from actor_drake.errors import ConfigError, UnknownCategoryError
from actor_drake.objects import sampling
from actor_drake.objects.bottle import BottleParameters, make_bottle
from actor_drake.objects.can import CanParameters, make_can
from actor_drake.objects.cup import CupParameters, make_cup
from actor_drake.objects.detergent import DetergentParameters, make_detergent
from actor_drake.objects.freeform import FreeformParameters, make_freeform
from actor_drake.objects.spray import SprayParameters, make_spray
from actor_drake.objects.test_objects import TEST_OBJECTS, TEST_PARAMETERS, is_held_out
from actor_drake.objects.wineglass import WineglassParameters, make_wineglass

PARAMETER_TYPES = {
    "bottle": BottleParameters,
    "can": CanParameters,
    "cup": CupParameters,
    "wineglass": WineglassParameters,
    "spray": SprayParameters,
    "detergent": DetergentParameters,
}
CATEGORIES: tuple[str, ...] = tuple(PARAMETER_TYPES)

_BUILDERS = {
    BottleParameters: make_bottle,
    CanParameters: make_can,
    CupParameters: make_cup,
    WineglassParameters: make_wineglass,
    SprayParameters: make_spray,
    DetergentParameters: make_detergent,
    FreeformParameters: make_freeform,
}

_MAX_DRAWS = 1000  # rejection of held-out draws; a box covers a few per cent of a range


def check_category(category: str) -> str:
    """Return ``category`` if known, else raise ``UnknownCategoryError`` listing the valid ones."""
    if category not in PARAMETER_TYPES:
        raise UnknownCategoryError(f"unknown category {category!r}; valid: {', '.join(CATEGORIES)}")
    return category


def sample_parameters(category: str, rng: np.random.Generator | int):
    """Draw training parameters of ``category`` (from a Generator or a seed), never inside
    a test object's held-out box."""
    cls = PARAMETER_TYPES[check_category(category)]
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    for _ in range(_MAX_DRAWS):
        params = sampling.draw(cls, rng)
        if not is_held_out(params):
            return params
    raise RuntimeError(f"could not draw {category} parameters outside the held-out boxes")


def build(params) -> trimesh.Trimesh:
    """The mesh of a parameter instance: metres, z up, resting on z = 0, axis on z."""
    mesh = _BUILDERS[type(params)](params)
    mesh.apply_translation([0.0, 0.0, -mesh.bounds[0, 2]])
    return mesh


def make_object(category: str, seed: int = 0) -> trimesh.Trimesh:
    """A random training instance of ``category``; the same (category, seed) gives the same mesh."""
    check_category(category)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"seed must be a non-negative integer, got {seed!r}")
    # Seeding with the category too keeps seed 0 of different categories independent.
    rng = np.random.default_rng([int(seed), zlib.crc32(category.encode())])
    return build(sample_parameters(category, rng))


def make_test_object(name: str) -> trimesh.Trimesh:
    """One of the paper's nine test objects (see ``TEST_OBJECTS``)."""
    if name not in TEST_PARAMETERS:
        raise UnknownCategoryError(f"unknown test object {name!r}; valid: {', '.join(TEST_OBJECTS)}")
    return build(TEST_PARAMETERS[name])
