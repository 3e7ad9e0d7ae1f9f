"""GripperContactMonitor: the contact force on the parts of the gripper that carry no taxels.

The pads sense what they touch, but not everything the gripper can touch is a pad: the
finger links between and around the pads, a pad's rim (where its pressure field is zero),
the housing. A touch whose leading finger meets a shoulder or a flare of the object below
or above its outer pad would push the object without any taxel noticing. A real UR5 stops
on the force it estimates at the tool; this system is that estimate's stand-in: it sums the
contact forces on the gripper's collision geometries that are not pads, and the
:class:`~actor_drake.actions.executor.ActionExecutor` stops a guarded move (and aborts a
transit) once it passes ``MotionConfig.unsensed_force_n``.

Ports: input ``contact_results`` (the plant's ContactResults); output ``unsensed_force``
(1-vector, newtons: the sum of the contact force magnitudes on those geometries).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ContactResults
from pydrake.systems.framework import BasicVector, LeafSystem


def unsensed_geometry_ids(plant, scene_graph, gripper_instance) -> frozenset:
    """Collision geometries of the gripper's bodies, pads excepted (names ending ``_pad``)."""
    inspector = scene_graph.model_inspector()
    ids = set()
    for body_index in plant.GetBodyIndices(gripper_instance):
        for geometry in plant.GetCollisionGeometriesForBody(plant.get_body(body_index)):
            if not inspector.GetName(geometry).endswith("_pad"):
                ids.add(geometry)
    return frozenset(ids)


def hydroelastic_ids(scene_graph, ids) -> frozenset:
    """Those of the geometries ``ids`` that have hydroelastic properties (the others only
    ever touch by point contact)."""
    inspector = scene_graph.model_inspector()
    return frozenset(g for g in ids
                     if inspector.GetProximityProperties(g).HasProperty("hydroelastic", "compliance_type"))


def unsensed_force_n(contact_results: ContactResults, ids: frozenset, hydroelastic: bool = True) -> float:
    """Sum of the contact force magnitudes on the geometries ``ids`` (``hydroelastic``:
    whether any of them can be in a hydroelastic contact)."""
    total = 0.0
    for i in range(contact_results.num_point_pair_contacts()):
        info = contact_results.point_pair_contact_info(i)
        pair = info.point_pair()
        if pair.id_A in ids or pair.id_B in ids:
            total += float(np.linalg.norm(info.contact_force()))
    if not hydroelastic:
        return total
    for i in range(contact_results.num_hydroelastic_contacts()):
        info = contact_results.hydroelastic_contact_info(i)
        surface = info.contact_surface()
        if surface.id_M() in ids or surface.id_N() in ids:
            total += float(np.linalg.norm(info.F_Ac_W().translational()))
    return total


class GripperContactMonitor(LeafSystem):
    """See the module docstring."""

    def __init__(self, geometry_ids: frozenset, hydroelastic: bool = True):
        """``hydroelastic``: whether any of the geometries has hydroelastic properties (see
        :func:`hydroelastic_ids`); if not, hydroelastic contacts are not searched."""
        super().__init__()
        self._ids = frozenset(geometry_ids)
        self._hydroelastic = hydroelastic
        self._input = self.DeclareAbstractInputPort("contact_results", AbstractValue.Make(ContactResults()))
        self.DeclareVectorOutputPort("unsensed_force", 1, self._calc)

    def _calc(self, context, output: BasicVector):
        output.SetAtIndex(0, unsensed_force_n(self._input.Eval(context), self._ids, self._hydroelastic))
