"""TactileSensor: taxel forces, signals, contacts and contact points from hydroelastic contact.

The system is a thin adapter over :mod:`actor_drake.tactile.taxels`. At every
periodic update (default 100 Hz, see :class:`TactileSensorConfig`) it

1. gathers, for every hydroelastic contact surface that involves a pad geometry, the
   faces' areas, centroids, normals and pressures (one pass over the faces, the
   only Python loop: Drake exposes faces one by one); point contacts on a pad (Drake's
   fallback where hydroelastic contact is unsupported, e.g. a pad on the compliant
   table) count as one face carrying their force;
2. forms each face's pressure force on the pad, ``p * A * n`` (``n`` out of the
   object), for the faces Drake's discrete solver lets push: those where the pad's
   pressure grows along the normal (``grad p . n > 0``; faces in a pad's rim, where
   the pressure field's gradient runs sideways, carry no force in Drake);
3. matches Drake's force per contact surface, ``F_Ac_W``: the pressure forces are
   scaled by the ratio of Drake's force along their sum to that sum (1 within 0.5 %
   for a pad pressed flat; the lagged solver's per-face model departs from the
   pressure integral on the few faces with a near-zero slope), and the rest of
   Drake's force, perpendicular to it (friction, the shear), is shared among the
   faces in proportion to their normal load (Coulomb friction with one coefficient).
   So the taxel forces of a pad sum to the force Drake applied, and their spatial
   distribution is the hydroelastic pressure field's;
4. bins faces into taxel cells in the pad frame (see
   :func:`~actor_drake.tactile.taxels.taxel_indices`) and stores the result in
   discrete state, which the output ports read.

Outputs, all over the taxels of all pads in the order of ``pads`` (row-major within
a pad, see :class:`~actor_drake.tactile.taxels.TaxelGrid`):

- ``taxel_forces`` (3 per taxel): the force the taxel applies to what it touches,
  in its pad frame ``P``: ``z`` the normal (compressive, >= 0), ``x``/``y`` the shear.
- ``taxel_signal``: the paper's normalised reading ``(baseline + |F|) / baseline``.
- ``contact``: 1 where ``taxel_signal >= tau_f`` (1.1), else 0.
- ``contact_points_W`` (3 per taxel): the pressure-weighted centroid of the taxel's
  contact faces, in W, on the touched surface; zero where not in contact.
- ``contact_normals_W`` (3 per taxel): unit direction of the force on the taxel,
  pointing out of the touched object; zero where not in contact.
- ``tactile_frame``: all of the above as one :class:`TactileFrame`.

Inputs: ``contact_results`` (the plant's ``ContactResults``) and ``body_poses``
(the plant's body poses). The plant must use a discrete approximation whose
pressure field matches the applied force (``lagged`` or ``similar``; see the notes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import GeometryId
from pydrake.math import RigidTransform
from pydrake.multibody.plant import ContactResults
from pydrake.systems.framework import BasicVector, LeafSystem

from actor_drake.tactile.layout import PadLayout
from actor_drake.tactile.taxels import (TAU_F, TaxelGrid, bin_faces, contact_flags,
                                        distribute_by_share, normalised_signal, taxel_indices)


@dataclass(frozen=True)
class TactileSensorConfig:
    #: Periodic update rate; the XELA and Contactile arrays stream at about 100 Hz.
    update_rate_hz: float = 100.0
    #: Baseline of the normalised signal, newtons: with tau_f = 1.1 a taxel reports contact
    #: from 0.1 x baseline = 0.02 N, a couple of grams, about what the real arrays resolve.
    #: (The first release used 0.5 N, contact from 0.05 N: a touch light enough to leave a
    #: 172 g cup standing spreads over too few taxels at that threshold; 0.3 N over six
    #: taxels is 0.05 N each.)
    baseline_force_n: float = 0.2
    tau_f: float = TAU_F


@dataclass(frozen=True)
class PadSpec:
    """One sensorised pad: where it is and which geometry it is in the plant."""

    finger: str
    layout: PadLayout
    #: Index of the body the pad is fixed to, into the plant's ``body_poses``.
    body_index: int
    #: Pose of the pad frame P in that body's frame.
    X_BP: RigidTransform
    #: The pad's collision geometry id.
    geometry_id: GeometryId

    @property
    def key(self) -> tuple[str, str]:
        return (self.finger, self.layout.name)


@dataclass
class TactileFrame:
    """One reading of all taxels (see the module docstring for the meaning of each)."""

    time_s: float
    pad_keys: tuple[tuple[str, str], ...]
    pad_slices: tuple[slice, ...]
    forces_P: np.ndarray        # (N, 3)
    forces_W: np.ndarray        # (N, 3), force on the touched object, in W
    signal: np.ndarray          # (N,)
    contact: np.ndarray         # (N,) bool
    points_W: np.ndarray        # (N, 3)
    normals_W: np.ndarray       # (N, 3)

    @classmethod
    def at_rest(cls, pad_keys=(), pad_slices=(), num_taxels: int = 0, time_s: float = 0.0) -> "TactileFrame":
        """A reading with no force on any taxel."""
        zeros = np.zeros((num_taxels, 3))
        return cls(time_s, tuple(pad_keys), tuple(pad_slices), zeros, zeros.copy(), np.ones(num_taxels),
                   np.zeros(num_taxels, bool), zeros.copy(), zeros.copy())

    def pad(self, finger: str, name: str) -> slice:
        """The slice of the flat arrays that belongs to one pad."""
        return self.pad_slices[self.pad_keys.index((finger, name))]

    @property
    def in_contact(self) -> bool:
        return bool(self.contact.any())

    def touched_points_W(self) -> tuple[np.ndarray, np.ndarray]:
        """Contact points and normals of the taxels in contact, ``(K, 3)`` each."""
        return self.points_W[self.contact], self.normals_W[self.contact]


def gather_faces(contact_results, pad_of_geometry: dict):
    """Face arrays of every contact surface (and point contact) in the plant's
    ``contact_results`` that touches a pad, with the force Drake applied to each.

    Returns ``pad (F,)``, ``contact (F,)``, ``area (F,)``, ``centroid_W (F,3)``,
    ``normal_into_pad_W (F,3)``, ``pressure (F,)``, the pad pressure's slope along that
    normal ``slope (F,)`` and, per contact, its ``pad (C,)`` and the force on the pad
    ``F_pad_W (C,3)``.
    """
    surfaces = []
    for i in range(contact_results.num_hydroelastic_contacts()):
        info = contact_results.hydroelastic_contact_info(i)
        surfaces.append((info.contact_surface(), info.F_Ac_W().translational()))
    points = []
    for i in range(contact_results.num_point_pair_contacts()):
        info = contact_results.point_pair_contact_info(i)
        pair = info.point_pair()
        points.append((pair.id_A, pair.id_B, np.asarray(info.contact_force()), info.contact_point()))
    return _gather(surfaces, points, pad_of_geometry)


def gather_query_faces(surfaces, point_pairs, pad_of_geometry: dict, point_stiffness_n_per_m: float):
    """What :func:`gather_faces` returns, from SceneGraph's contact queries at a
    configuration, with no dynamics (``QueryObject.ComputeContactSurfacesWithFallback``):
    each surface's force is its pressure field's integral (the elastic force at rest: no
    damping, and no friction, which a configuration alone does not fix), and a point
    contact's is ``point_stiffness_n_per_m`` times its depth."""
    hydroelastic = [(surface, None) for surface in surfaces]
    points = []
    for pair in point_pairs:
        # nhat_BA_W points out of B into A; the force on B pushes it away from A.
        force_on_B = -point_stiffness_n_per_m * float(pair.depth) * np.asarray(pair.nhat_BA_W)
        points.append((pair.id_A, pair.id_B, force_on_B, (np.asarray(pair.p_WCa) + np.asarray(pair.p_WCb)) / 2.0))
    return _gather(hydroelastic, points, pad_of_geometry)


def _gather(surfaces, point_contacts, pad_of_geometry: dict):
    """The face arrays of :func:`gather_faces` from ``surfaces`` (``(ContactSurface,
    F_Ac_W or None)``: None, the pressure integral) and ``point_contacts`` (``(id_A, id_B,
    force on B (3,), point (3,))``)."""
    face_pad, face_contact, areas, centroids, normals, pressures, slopes = [], [], [], [], [], [], []
    contact_pad, contact_force = [], []
    for surface, F_Ac_W in surfaces:
        # Drake's face normals point out of N into M, and F_Ac_W acts on M.
        if surface.id_M() in pad_of_geometry:
            pad, sign = pad_of_geometry[surface.id_M()], 1.0
        elif surface.id_N() in pad_of_geometry:
            pad, sign = pad_of_geometry[surface.id_N()], -1.0
        else:
            continue
        n = surface.num_faces()
        if n == 0:
            continue
        c = len(contact_pad)
        face_centroids = [surface.centroid(f) for f in range(n)]
        if surface.is_triangle():
            field = surface.tri_e_MN()
            p = [field.Evaluate(f, np.full(3, 1.0 / 3.0)) for f in range(n)]
        else:
            field = surface.poly_e_MN()
            p = [field.EvaluateCartesian(f, x) for f, x in zip(range(n), face_centroids)]
        gradient = surface.EvaluateGradE_M_W if sign > 0 else surface.EvaluateGradE_N_W
        normal_into_pad = sign * np.asarray([surface.face_normal(f) for f in range(n)])
        slope = np.einsum("ij,ij->i", np.asarray([gradient(f) for f in range(n)]), normal_into_pad)
        area = [surface.area(f) for f in range(n)]
        if F_Ac_W is None:
            # The force the pressure field puts on the pad, over the faces that push (see compute_taxels).
            weight = np.where(slope > 0.0, np.clip(np.asarray(p, float), 0.0, None) * np.asarray(area, float), 0.0)
            F_pad = weight @ normal_into_pad
        else:
            F_pad = sign * np.asarray(F_Ac_W)
        contact_pad.append(pad)
        contact_force.append(F_pad)
        slopes.append(slope)
        face_pad.append(np.full(n, pad))
        face_contact.append(np.full(n, c))
        areas.append(area)
        centroids.append(face_centroids)
        normals.append(normal_into_pad)
        pressures.append(p)
    # Drake falls back to point contact where hydroelastic contact is unsupported (a pad
    # on the compliant table). Each such contact is one face of unit area whose
    # "pressure" is its force, so it is binned, and matched to itself, like the others.
    for id_A, id_B, force_on_B, point in point_contacts:
        if id_B in pad_of_geometry:
            pad, F_pad = pad_of_geometry[id_B], np.asarray(force_on_B)
        elif id_A in pad_of_geometry:
            pad, F_pad = pad_of_geometry[id_A], -np.asarray(force_on_B)
        else:
            continue
        magnitude = float(np.linalg.norm(F_pad))
        if magnitude == 0.0:
            continue
        face_pad.append([pad])
        face_contact.append([len(contact_pad)])
        contact_pad.append(pad)
        contact_force.append(F_pad)
        areas.append([1.0])
        centroids.append([point])
        normals.append([F_pad / magnitude])
        pressures.append([magnitude])
        slopes.append([1.0])
    if not face_pad:
        empty = np.zeros((0, 3))
        return (np.zeros(0, int), np.zeros(0, int), np.zeros(0), empty, empty, np.zeros(0),
                np.zeros(0), np.zeros(0, int), empty)
    return (np.concatenate(face_pad), np.concatenate(face_contact),
            np.concatenate(areas).astype(float), np.concatenate(centroids).reshape(-1, 3),
            np.concatenate(normals).reshape(-1, 3), np.concatenate(pressures).astype(float),
            np.concatenate(slopes), np.asarray(contact_pad, int), np.asarray(contact_force, float).reshape(-1, 3))


def compute_taxels(grid: TaxelGrid, R_WP: np.ndarray, p_WP: np.ndarray, faces) -> dict[str, np.ndarray]:
    """Per-taxel force (W and P), weight and centroid from gathered faces (pure NumPy).

    ``R_WP (pads, 3, 3)`` and ``p_WP (pads, 3)`` are the pad poses; ``faces`` is what
    :func:`gather_faces` returns. Forces are those on the pads.
    """
    face_pad, face_contact, area, centroid_W, normal_W, pressure, slope, contact_pad, F_pad_W = faces
    weight = np.where(slope > 0.0, np.clip(pressure, 0.0, None) * area, 0.0)
    face_force_W = weight[:, None] * normal_W
    pressure_sum = np.zeros_like(F_pad_W)
    np.add.at(pressure_sum, face_contact, face_force_W)
    norm = np.linalg.norm(pressure_sum, axis=1)
    direction = pressure_sum / np.where(norm > 0.0, norm, 1.0)[:, None]
    along = np.einsum("ci,ci->c", F_pad_W, direction)
    scale = np.where(norm > 0.0, along / np.where(norm > 0.0, norm, 1.0), 0.0)
    shear = F_pad_W - along[:, None] * direction
    face_force_W = scale[face_contact, None] * face_force_W + distribute_by_share(face_contact, weight, shear)
    # Bin in each pad's own frame.
    centroid_P = np.einsum("fji,fj->fi", R_WP[face_pad], centroid_W - p_WP[face_pad])
    index = taxel_indices(grid, face_pad, centroid_P)
    bins = bin_faces(index, face_force_W, weight, centroid_W, grid.num_taxels)
    R_taxel = R_WP[grid.taxel_pad_index()]
    force_P = np.einsum("tji,tj->ti", R_taxel, bins.force)
    return {"force_on_pad_W": bins.force, "force_on_pad_P": force_P, "weight": bins.weight,
            "centroid_W": bins.centroid}


def pad_poses_W(body_poses, pads) -> tuple[np.ndarray, np.ndarray]:
    """Rotations ``(pads, 3, 3)`` and origins ``(pads, 3)`` in W of the frames of ``pads``
    (:class:`PadSpec`), from the plant's body poses."""
    X = [body_poses[int(pad.body_index)] @ pad.X_BP for pad in pads]
    return np.stack([x.rotation().matrix() for x in X]), np.stack([x.translation() for x in X])


def taxel_state(grid: TaxelGrid, R_WP: np.ndarray, p_WP: np.ndarray, faces) -> np.ndarray:
    """The sensor's state ``(9N,)`` from gathered faces: the force each taxel applies to
    what it touches (compression along +z_P) in P (3N) and in W (3N), and the taxels'
    contact centroids in W (3N). An empty ``faces`` gives the untouched state."""
    n = grid.num_taxels
    if len(faces[0]) == 0:  # no pad touches anything: what compute_taxels gives for no faces
        return np.concatenate([-np.zeros(6 * n), np.zeros(3 * n)])
    taxels = compute_taxels(grid, R_WP, p_WP, faces)
    return np.concatenate([(-taxels["force_on_pad_P"]).ravel(), (-taxels["force_on_pad_W"]).ravel(),
                           taxels["centroid_W"].ravel()])


def frame_from_state(x: np.ndarray, *, time_s: float, pad_keys, pad_slices,
                     config: "TactileSensorConfig") -> TactileFrame:
    """The :class:`TactileFrame` of a sensor state (see :func:`taxel_state`)."""
    n = len(x) // 9
    forces_P = x[:3 * n].reshape(n, 3)
    forces_W = x[3 * n:6 * n].reshape(n, 3)
    magnitude = np.linalg.norm(forces_P, axis=1)
    signal = normalised_signal(magnitude, config.baseline_force_n)
    contact = contact_flags(signal, config.tau_f)
    points = np.where(contact[:, None], x[6 * n:].reshape(n, 3), 0.0)
    safe = np.where(magnitude > 0, magnitude, 1.0)
    normals = np.where(contact[:, None], -forces_W / safe[:, None], 0.0)
    return TactileFrame(time_s=time_s, pad_keys=pad_keys, pad_slices=pad_slices,
                        forces_P=forces_P.copy(), forces_W=forces_W.copy(), signal=signal,
                        contact=contact, points_W=points, normals_W=normals)


class TactileSensor(LeafSystem):
    """Taxel arrays on the gripper's pads (see the module docstring for the ports)."""

    def __init__(self, pads: list[PadSpec], config: TactileSensorConfig = TactileSensorConfig()):
        super().__init__()
        if not pads:
            raise ValueError("TactileSensor needs at least one pad")
        self._pads = tuple(pads)
        self._config = config
        self._grid = TaxelGrid(tuple(pad.layout for pad in pads))
        self._pad_of_geometry = {pad.geometry_id: i for i, pad in enumerate(pads)}
        n = self._grid.num_taxels
        self._n = n
        # Fixed for the system's life: built once, not on every read.
        self._pad_keys = tuple(pad.key for pad in self._pads)
        self._pad_slices = tuple(self._grid.pad_slice(i) for i in range(len(self._pads)))
        # The state with no face on any pad: forces negated (-0.0) and centroids, as _update makes it.
        self._untouched_state = np.concatenate([-np.zeros(6 * n), np.zeros(3 * n)])

        self._contact_results_port = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults()))
        self._body_poses_port = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()]))
        # State: forces in P (3N) | forces on the object in W (3N) | centroids in W (3N).
        self._state = self.DeclareDiscreteState(9 * n)
        period = 1.0 / config.update_rate_hz
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareInitializationDiscreteUpdateEvent(self._update)

        self.DeclareVectorOutputPort("taxel_forces", 3 * n, self._calc_forces,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("taxel_signal", n, self._calc_signal,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("contact", n, self._calc_contact,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("contact_points_W", 3 * n, self._calc_points,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("contact_normals_W", 3 * n, self._calc_normals,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareAbstractOutputPort("tactile_frame", lambda: AbstractValue.Make(self._empty_frame()),
                                       self._calc_frame, prerequisites_of_calc={self.xd_ticket()})

    @property
    def pads(self) -> tuple[PadSpec, ...]:
        return self._pads

    @property
    def grid(self) -> TaxelGrid:
        return self._grid

    @property
    def config(self) -> TactileSensorConfig:
        return self._config

    # -- the update -------------------------------------------------------------------

    def pad_poses_W(self, body_poses) -> tuple[np.ndarray, np.ndarray]:
        """Rotations ``(pads, 3, 3)`` and origins ``(pads, 3)`` of the pad frames in W."""
        return pad_poses_W(body_poses, self._pads)

    def _update(self, context, discrete_state):
        faces = gather_faces(self._contact_results_port.Eval(context), self._pad_of_geometry)
        if len(faces[0]) == 0:
            discrete_state.set_value(self._state, self._untouched_state)
            return
        R_WP, p_WP = self.pad_poses_W(self._body_poses_port.Eval(context))
        discrete_state.set_value(self._state, taxel_state(self._grid, R_WP, p_WP, faces))

    # -- outputs ----------------------------------------------------------------------

    def _read(self, context) -> TactileFrame:
        return frame_from_state(context.get_discrete_state(self._state).get_value(), time_s=context.get_time(),
                                pad_keys=self._pad_keys, pad_slices=self._pad_slices, config=self._config)

    def _empty_frame(self) -> TactileFrame:
        return TactileFrame.at_rest(self._pad_keys, self._pad_slices, self._n)

    def _calc_forces(self, context, output: BasicVector):
        output.SetFromVector(context.get_discrete_state(self._state).get_value()[:3 * self._n])

    def _calc_signal(self, context, output: BasicVector):
        output.SetFromVector(self._read(context).signal)

    def _calc_contact(self, context, output: BasicVector):
        output.SetFromVector(self._read(context).contact.astype(float))

    def _calc_points(self, context, output: BasicVector):
        output.SetFromVector(self._read(context).points_W.ravel())

    def _calc_normals(self, context, output: BasicVector):
        output.SetFromVector(self._read(context).normals_W.ravel())

    def _calc_frame(self, context, output):
        output.set_value(self._read(context))
