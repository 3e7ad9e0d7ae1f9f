"""Procedural category generators and the nine test objects."""

import dataclasses

import numpy as np
import pytest

from actor_drake.errors import ConfigError, UnknownCategoryError
from actor_drake.objects import (
    CATEGORIES,
    HELD_OUT_TOLERANCE,
    PARAMETER_TYPES,
    TEST_OBJECTS,
    TEST_PARAMETERS,
    is_held_out,
    make_object,
    make_test_object,
    sample_parameters,
)
from actor_drake.objects import profiles
from actor_drake.objects.sampling import as_vector

SEEDS = range(10)
MAX_FACES = 4500


def _check_valid(mesh, label):
    assert mesh.is_watertight, f"{label} is not watertight"
    assert mesh.is_volume, f"{label} is not a closed, consistently wound volume"
    assert mesh.volume > 0, label
    assert abs(mesh.bounds[0, 2]) < 1e-9, f"{label} does not rest on z = 0"
    extent = mesh.extents
    assert 0.05 <= extent.max() <= 0.30, f"{label} size {extent} m outside 5 to 30 cm"
    assert 500 <= len(mesh.faces) <= MAX_FACES, f"{label} has {len(mesh.faces)} faces"
    # No vertices closer than trimesh's merge tolerance: what an OBJ reader merges would
    # otherwise leave degenerate triangles.
    merged = mesh.copy()
    merged.merge_vertices()
    assert len(merged.vertices) == len(mesh.vertices), f"{label} has near-duplicate vertices"


@pytest.mark.parametrize("category", CATEGORIES)
def test_training_instances_are_valid_and_distinct(category):
    meshes = [make_object(category, seed) for seed in SEEDS]
    for seed, mesh in zip(SEEDS, meshes):
        _check_valid(mesh, f"{category} seed {seed}")
        # The body's axis is the z axis: the bounding box of the revolved part is centred
        # there; handles and trigger heads extend along x only.
        assert abs(mesh.bounds[:, 1].sum()) < 1e-3, f"{category} seed {seed} is off the z axis"
    sizes = np.array([np.r_[m.extents, m.volume] for m in meshes])
    assert len(np.unique(sizes.round(6), axis=0)) == len(meshes), f"{category} seeds repeat a shape"


@pytest.mark.parametrize("category", CATEGORIES)
def test_same_seed_gives_same_mesh(category):
    a, b = make_object(category, 3), make_object(category, 3)
    np.testing.assert_array_equal(a.vertices, b.vertices)
    np.testing.assert_array_equal(a.faces, b.faces)


def test_categories_and_seed_zero_are_independent():
    bottle = sample_parameters("bottle", np.random.default_rng([0, 1]))
    assert set(CATEGORIES) == {"bottle", "can", "cup", "wineglass", "spray", "detergent"}
    assert make_object("bottle", 0).volume != make_object("bottle", 1).volume
    assert bottle.CATEGORY == "bottle"


@pytest.mark.parametrize("name", list(TEST_OBJECTS))
def test_test_objects_are_valid_and_fixed(name):
    mesh = make_test_object(name)
    _check_valid(mesh, name)
    again = make_test_object(name)
    np.testing.assert_array_equal(mesh.vertices, again.vertices)
    assert TEST_PARAMETERS[name].CATEGORY == TEST_OBJECTS[name]


def test_test_objects_realistic_sizes():
    height_cm = {name: 100 * make_test_object(name).extents[2] for name in TEST_OBJECTS}
    assert 10 < height_cm["can"] < 13  # 330 ml can
    assert 18 < height_cm["bottle_1"] < 23  # 0.5 l bottle
    assert 18 < height_cm["wineglass"] < 23
    assert all(8 < height_cm[c] < 14 for c in ("cup_1", "cup_2", "cup_3"))


def test_test_objects_are_held_out_of_training_draws():
    for name, params in TEST_PARAMETERS.items():
        assert is_held_out(params), name
        # Nudged just outside its box, a draw is no longer held out.
        outside = dataclasses.replace(params, height_m=params.height_m * (1 + 1.5 * HELD_OUT_TOLERANCE))
        assert not is_held_out(outside), name
    rng = np.random.default_rng(7)
    for category in CATEGORIES:
        tests = [p for p in TEST_PARAMETERS.values() if p.CATEGORY == category]
        draws = [sample_parameters(category, rng) for _ in range(400)]
        assert not any(is_held_out(d) for d in draws), category
        for test in tests:
            vector = as_vector(test)
            assert not any(np.allclose(as_vector(d), vector) for d in draws)
            # The held-out box is not empty of the raw distribution: the sampler rejects there.
            heights = np.array([d.height_m for d in draws])
            radii = np.array([d.radius_m for d in draws])
            inside = (np.abs(heights - test.height_m) <= HELD_OUT_TOLERANCE * test.height_m) & (
                np.abs(radii - test.radius_m) <= HELD_OUT_TOLERANCE * test.radius_m)
            assert not inside.any(), category


def test_parameter_defaults_build():
    from actor_drake.objects import build

    for category, cls in PARAMETER_TYPES.items():
        _check_valid(build(cls()), f"default {category}")


def test_vessels_have_an_inner_cavity():
    # A ray down the axis of an open vessel hits its floor above z = 0 first (the cavity is
    # open at the top); on a closed bottle it hits the cap at the top.
    for name in ("cup_1", "cup_2", "cup_3", "wineglass"):
        mesh = make_test_object(name)
        top = mesh.bounds[1, 2] + 0.01
        hits, _, _ = mesh.ray.intersects_location([[0, 0, top]], [[0, 0, -1]])
        highest = hits[:, 2].max()
        assert highest < mesh.bounds[1, 2] - 0.05, name
    bottle = make_test_object("bottle_1")
    hits, _, _ = bottle.ray.intersects_location([[0, 0, 0.3]], [[0, 0, -1]])
    assert hits[:, 2].max() == pytest.approx(bottle.bounds[1, 2], abs=1e-6)


def test_unknown_category_and_name_list_valid_ones():
    with pytest.raises(UnknownCategoryError, match="valid: bottle, can, cup"):
        make_object("teapot", 0)
    with pytest.raises(UnknownCategoryError, match="bottle_1"):
        make_test_object("bottle_9")
    with pytest.raises(ConfigError):
        make_object("bottle", -1)


def test_profile_checks_reject_bad_profiles():
    with pytest.raises(ValueError, match="axis"):
        profiles.revolve(np.array([[0.01, 0.0], [0.02, 0.1], [0.0, 0.1]]))
    crossing = np.array([[0, 0], [0.03, 0], [0.03, 0.1], [0.01, -0.02], [0, 0.1]], float)
    with pytest.raises(ValueError, match="crosses"):
        profiles.revolve(crossing)


def test_revolve_matches_cylinder_volume():
    r, h = 0.03, 0.1
    mesh = profiles.revolve(np.array([[0, 0], [r, 0], [r, h], [0, h]], float), segments=64)
    assert mesh.is_volume
    polygon_area = 0.5 * 64 * np.sin(2 * np.pi / 64) * r ** 2  # inscribed 64-gon
    assert mesh.volume == pytest.approx(polygon_area * h, rel=1e-9)


def test_mug_handle_stays_out_of_the_cavity():
    import dataclasses as dc

    from actor_drake.objects import build
    from actor_drake.objects.cup import outer_radius

    params = TEST_PARAMETERS["cup_2"]
    mug, body = build(params), build(dc.replace(params, has_handle=False))
    off_body = mug.vertices[np.abs(body.nearest.signed_distance(mug.vertices)) > 1e-6]
    assert len(off_body) > 50  # the handle's own vertices
    depth = outer_radius(params, off_body[:, 2]) - np.hypot(off_body[:, 0], off_body[:, 1])
    assert depth.max() < 0.1 * params.wall_thickness_m  # nothing reaches into or through the wall


def test_tube_refuses_to_fold_onto_itself():
    from actor_drake.objects import parts

    t = np.linspace(0, np.pi, 12)
    tight = np.column_stack([0.01 * np.cos(t), np.zeros_like(t), 0.01 * np.sin(t)])
    assert parts.sweep_tube(tight, 0.005).is_volume
    with pytest.raises(ValueError, match="fold"):
        parts.sweep_tube(tight, 0.012)


def test_defaults_and_test_objects_lie_inside_the_training_ranges():
    # Held-out boxes sit inside the ranges: the test objects probe generalisation within a
    # category (interpolation), not shapes no training range covers.
    instances = [(name, p) for name, p in TEST_PARAMETERS.items()]
    instances += [(f"default {c}", cls()) for c, cls in PARAMETER_TYPES.items()]
    for label, params in instances:
        for f in dataclasses.fields(params):
            value = getattr(params, f.name)
            if "range" in f.metadata:
                low, high = f.metadata["range"]
                assert low <= value <= high, f"{label}.{f.name} = {value} outside [{low}, {high}]"
            else:
                assert value in f.metadata["options"], f"{label}.{f.name}"


# --- generator families -------------------------------------------------------------------------

FAMILY_SEEDS = range(3)


@pytest.mark.parametrize("category", CATEGORIES)
def test_every_family_builds_valid_distinct_meshes(category):
    from actor_drake.objects.families import families, make_family_object

    for family in families(category):
        meshes = [make_family_object(category, seed, family) for seed in FAMILY_SEEDS]
        for seed, mesh in zip(FAMILY_SEEDS, meshes):
            _check_valid(mesh, f"{category} {family} seed {seed}")
            # The body's axis is z: its lowest ring is centred there (a neck may sit off it).
            base = mesh.vertices[mesh.vertices[:, 2] < 0.002]
            assert np.abs(base[:, :2].max(axis=0) + base[:, :2].min(axis=0)).max() < 0.01, (category, family)
        volumes = {round(m.volume, 9) for m in meshes}
        assert len(volumes) == len(meshes), f"{category} {family} seeds repeat a shape"
    again = make_family_object(category, 1, families(category)[-1])
    np.testing.assert_array_equal(again.vertices, meshes[1].vertices)


def test_training_draws_mix_families_but_never_the_held_out_one():
    from actor_drake.objects.families import HELD_OUT_FAMILIES, make_training_object, training_families, training_family

    for category in CATEGORIES:
        drawn = {training_family(category, seed) for seed in range(60)}
        assert HELD_OUT_FAMILIES[category] not in training_families(category)
        assert HELD_OUT_FAMILIES[category] not in drawn
        assert "classic" in drawn and len(drawn) >= 2, (category, drawn)
    mesh = make_training_object("cup", 4)
    np.testing.assert_array_equal(mesh.vertices, make_training_object("cup", 4).vertices)


def test_freeform_draws_stay_out_of_the_test_objects_boxes():
    from actor_drake.objects.families import FREEFORM_FAMILIES

    rng = np.random.default_rng(3)
    for category, members in FREEFORM_FAMILIES.items():
        for draw, _ in members.values():
            params = draw(rng)
            assert params.CATEGORY == category
    # A freeform draw with a test object's height and radius is held out like a parametric one.
    from actor_drake.objects.freeform import FreeformParameters

    can = TEST_PARAMETERS["can"]
    assert is_held_out(FreeformParameters(category="can", family="freeform", height_m=can.height_m,
                                          radius_m=can.radius_m, top="lid"))


def test_freeform_features_change_the_shape_where_they_should():
    from actor_drake.objects.catalog import build
    from actor_drake.objects.freeform import FreeformParameters

    round_body = FreeformParameters(category="bottle", family="freeform", height_m=0.2, radius_m=0.035)
    flat = dataclasses.replace(round_body, section_aspect=0.6)
    square = dataclasses.replace(round_body, section_exponent=6.0)
    offset = dataclasses.replace(round_body, neck_offset_m=0.01)
    handled = dataclasses.replace(round_body, handle="square", handle_side=-1.0)
    meshes = {name: build(p) for name, p in [("round", round_body), ("flat", flat), ("square", square),
                                              ("offset", offset), ("handled", handled)]}
    extents = {name: m.extents for name, m in meshes.items()}
    assert extents["flat"][1] == pytest.approx(0.6 * extents["round"][1], rel=0.02)
    assert extents["flat"][0] == pytest.approx(extents["round"][0], rel=0.02)
    assert meshes["square"].volume > 1.1 * meshes["round"].volume  # corners fill out
    top = meshes["offset"].vertices[meshes["offset"].vertices[:, 2] > 0.19]
    assert top[:, 0].mean() == pytest.approx(0.01, abs=1e-3)
    assert meshes["handled"].bounds[0, 0] < meshes["round"].bounds[0, 0] - 0.02  # a handle on -x
    for name, mesh in meshes.items():
        _check_valid(mesh, name)
