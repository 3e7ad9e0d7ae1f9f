"""Category-level objects: procedural training instances of six categories, the paper's
nine test objects, and loading (with repair) of user and ShapeNet meshes.

Every mesh is a ``trimesh.Trimesh`` in metres, z up, resting on z = 0 and centred on the
z axis: a generated object's body of revolution has the z axis as its axis (a mug's handle
and a spray's nozzle point along +x, a jug's handle along -x); a loaded user mesh has its
bounding box centred on the axis. Generated meshes are watertight closed volumes of 2k to
4k triangles. Cups and wineglasses are open vessels with a wall thickness (an inner
cavity), the other categories closed solids.

Modules: ``profiles`` (lathe geometry), ``parts`` (tubes, prisms, unions), one module per
category (``bottle``, ``can``, ``cup``, ``wineglass``, ``spray``, ``detergent``) with its
parameter dataclass, ``sampling`` (declaring and drawing parameters), ``test_objects`` (the
nine fixed, held-out instances), ``catalog`` (the registry), ``freeform`` (bodies with random
smooth profiles, non-circular sections, off-centre necks, dents, caps, trigger heads and
handles of several shapes), ``families`` (each category's generator families, the training
draws that mix them and the family held out of training), ``io`` (loading, repair, OBJ) and
``shapenet`` (ShapeNet-style folders). ``make_object`` draws from the parametric generator
only; the training data come from ``families.make_training_object``.
"""

from actor_drake.objects.bottle import BottleParameters
from actor_drake.objects.can import CanParameters
from actor_drake.objects.catalog import (
    CATEGORIES,
    PARAMETER_TYPES,
    build,
    check_category,
    make_object,
    make_test_object,
    sample_parameters,
)
from actor_drake.objects.cup import CupParameters
from actor_drake.objects.detergent import DetergentParameters
from actor_drake.objects.io import (
    MeshRepairWarning,
    load_mesh,
    load_object,
    place_on_table,
    repair_mesh,
    write_obj,
)
from actor_drake.objects.shapenet import (
    SHAPENET_SYNSETS,
    ShapeNetModel,
    iter_shapenet,
    load_shapenet_model,
)
from actor_drake.objects.shapenet import to_table as shapenet_to_table
from actor_drake.objects.spray import SprayParameters
from actor_drake.objects.test_objects import HELD_OUT_TOLERANCE, TEST_OBJECTS, TEST_PARAMETERS, is_held_out
from actor_drake.objects.wineglass import WineglassParameters

__all__ = [
    "CATEGORIES",
    "HELD_OUT_TOLERANCE",
    "PARAMETER_TYPES",
    "SHAPENET_SYNSETS",
    "TEST_OBJECTS",
    "TEST_PARAMETERS",
    "BottleParameters",
    "CanParameters",
    "CupParameters",
    "DetergentParameters",
    "MeshRepairWarning",
    "ShapeNetModel",
    "SprayParameters",
    "WineglassParameters",
    "build",
    "check_category",
    "is_held_out",
    "iter_shapenet",
    "load_mesh",
    "load_object",
    "load_shapenet_model",
    "make_object",
    "make_test_object",
    "place_on_table",
    "repair_mesh",
    "sample_parameters",
    "shapenet_to_table",
    "write_obj",
]
