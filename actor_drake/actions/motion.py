"""Cartesian motion of the gripper for tactile actions: poses, straight lines, transit, checks.

Pure NumPy planning, no Drake systems. Every motion keeps the fingers pointing down
(G's z along -W z), so a gripper pose is its origin ``p_WG`` and a yaw about W z
(:class:`GripperPose`); ``yaw = 0`` puts G's x along W x. A motion is a chain of
straight-line segments at constant speed (:class:`CartesianPath`), each capped at
the paper's 250 mm/s safety limit.

Collision checks are against the object's axis-aligned bounding box (:class:`Aabb`),
which the executor knows (in the paper from the 2-D bounding box and a preset height):
the gripper's body (everything above the fingers) and, in transit, the fingers are
swept along each segment as boxes in G (:class:`GripperEnvelope`). Transit between
actions goes straight when that is clear, else up to a safe height above the box,
over, and down (:func:`plan_transit`); it never passes through the box.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from actor_drake.actions.types import PinchAction, TouchAction
from actor_drake.tactile.layout import DEFAULT_GRIPPER, GripperGeometry


class MotionRejected(Exception):
    """A motion that cannot be executed safely; ``str(error)`` is the reason."""


@dataclass(frozen=True)
class MotionConfig:
    """Speeds and clearances of tactile actions (SI units)."""

    #: The paper's safety limit on the tool speed.
    max_speed_m_per_s: float = 0.25
    #: Speed of the guarded part of a touch, inside ``guard_margin_m`` of the bounding
    #: box: slow enough that the stop after the first taxel contact (one sensor period
    #: plus the arm's braking) does not push the object, and that a finger link without
    #: taxels striking an overhang first (the wine glass's bowl, over a touch at its stem)
    #: does not kick a light object (at 0.05, uniform's wine-glass touches moved the
    #: glass 1.12 mm in the protocol).
    guarded_speed_m_per_s: float = 0.04
    #: Speed of a pinch's descent inside the margin: only the small fingertip pads lead,
    #: and they press the object onto the table rather than push it sideways.
    descent_speed_m_per_s: float = 0.06
    #: A guarded move runs at the full speed until it is this far from the box.
    guard_margin_m: float = 0.01
    max_yaw_rate_rad_per_s: float = 2.5
    #: Least distance kept between the gripper (body, or all of it in transit) and the box.
    clearance_m: float = 0.02
    #: Clearance of the vertical legs of a transit, which pass beside the box.
    vertical_clearance_m: float = 0.003
    #: Least height of the fingertips above the table top (z = 0).
    table_clearance_m: float = 0.004
    #: Opening held during touches: fully open (the 2F-140's stroke), so that the
    #: leading outer pad protrudes 36 mm beyond the body (the knuckle block) and a touch
    #: can reach the object's side well below its top. Closed (0), the body would
    #: overhang the pad by 34 mm and only the top few centimetres would be reachable.
    touch_opening_m: float = 0.140
    #: A guarded move whose tool lags this far behind its slow line has met something
    #: that no taxel reports (a finger link, a pad's insensitive rim): it stops there
    #: as if on contact and records no points. Free motion lags under 0.3 mm there.
    blocked_tolerance_m: float = 0.003
    #: Contact force on the gripper's parts without taxels (finger links, pad rims; see
    #: actions.contact_guard) at which a guarded move stops and a transit aborts; a
    #: touch's guarded move stops at no more than ``touch_force_limit_n`` at its height,
    #: and its press counts that force in the push on the object.
    unsensed_force_n: float = 1.0
    #: Closing speed of a pinch (change of the opening per second), guarded by the
    #: inner pads; and the speed of all other finger motion (2F-140: up to 0.25).
    closing_speed_m_per_s: float = 0.15
    #: Closing speed (change of the opening per second) while a finger is within
    #: ``guard_margin_m`` of the box or across it: the guarded speed, so that a finger's
    #: link without taxels that meets the object first (a pinch centred off its axis) is
    #: stopped, on ``unsensed_force_n``, before it shoves a light object aside.
    guarded_closing_speed_m_per_s: float = 0.05
    finger_speed_m_per_s: float = 0.25
    #: A pinch closes each finger until its inner pad's first taxel contact and holds it
    #: there; once both pads rest on the object, both fingers squeeze at
    #: ``press_speed_m_per_s`` until each pad carries ``pinch_force_n`` (newtons) or has
    #: moved ``pinch_squeeze_cap_m`` past its contact. A finger that pushed on alone until
    #: the force was reached would slide a light cup (cup_1 slides at 1.04 N) or tip a
    #: tall glass across the gap before the other finger arrived; squeezed from both
    #: sides, the pushes balance.
    pinch_force_n: float = 1.0
    pinch_squeeze_cap_m: float = 0.0025
    #: A pinch whose descent stopped on a fingertip rises this far (at the descent speed)
    #: before it closes, so that the tip, unloaded, is not dragged across the object: past
    #: the stop's overshoot after the first contact (under a millimetre at the descent speed).
    tip_lift_m: float = 0.003
    #: After a touch's first taxel contact the gripper goes on pressing along the line, at
    #: ``press_speed_m_per_s``, so that the soft pad conforms to the surface and several
    #: taxels read it, until its pads push the object with ``touch_force_limit_n`` (the
    #: leading pad's force, in a clean touch) or the pad has gone
    #: ``touch_indentation_cap_m`` past the first contact. The limit is set by what keeps
    #: the objects still, far below the sensors' ranges (XELA uSkin and Contactile
    #: PapillArray taxels read up to a few newtons each): a push F at height h slides an
    #: object of mass m once F > mu m g and tips it once F h > m g r (r: its foot's
    #: radius). The lightest test object, cup_1 (172 g, foot 31 mm, on a table whose
    #: friction against glass is 0.62), slides at 1.04 N and has a righting moment m g r
    #: of 0.052 N m; the wine glass (245 g) 1.48 N and 0.084 N m. Hence a force of at most
    #: ``touch_force_n`` = 0.6 of the smallest sliding force, and a moment about the
    #: table of at most ``touch_moment_nm`` = 0.8 of the smallest righting moment: 0.4 N
    #: at 10 cm, 0.21 N at the wine glass's bowl (19 cm). ``benchmarks/bench_actions.py``
    #: measures the displacement per touch on every test object.
    touch_force_n: float = 0.6
    touch_moment_nm: float = 0.04
    #: Speed of that press: a 100 Hz sensor period moves the pad 0.1 mm, a few hundredths
    #: of a newton on the soft pads (the approach's own overshoot after the first contact,
    #: at ``guarded_speed_m_per_s``, is larger).
    press_speed_m_per_s: float = 0.01
    #: The press ends this far past where the first taxel contact was read (metres),
    #: whatever the force: less than the pads' half-thickness (3 mm, where their pressure
    #: field peaks; see world.gripper_model), so a pad never bottoms out, and a bound on
    #: how far an object that gives way is pushed.
    touch_indentation_cap_m: float = 0.0025
    #: Pause after a stop before recording, so that the sensor reads the settled contact.
    settle_s: float = 0.03
    #: A phase of an action still running this long after its planned end (its motion, the
    #: finger ramps or the settling time) is aborted: the action ends as rejected, the
    #: fingers open and the gripper retreats. Phases end on time by construction; this
    #: keeps one that cannot (a contact that never releases a finger) from stalling the run.
    phase_overrun_limit_s: float = 2.0

    def __post_init__(self):
        from dataclasses import fields

        from actor_drake.errors import ConfigError

        # A speed of zero would never end a ramp or a line (a division by zero in its duration).
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name.endswith("_m_per_s") and not (np.isfinite(value) and value > 0):
                raise ConfigError(f"MotionConfig.{f.name} must be a positive speed, got {value}")
        # A negative lift would drive the fingertips down into the object they stopped on.
        if not (np.isfinite(self.tip_lift_m) and self.tip_lift_m >= 0):
            raise ConfigError(f"MotionConfig.tip_lift_m must be a distance of 0 or more, got {self.tip_lift_m}")

    def touch_force_limit_n(self, height_m: float) -> float:
        """The force at which a touch's press stops, for a pad centre ``height_m`` above the
        table: ``touch_force_n``, less where ``touch_moment_nm`` binds."""
        return min(self.touch_force_n, self.touch_moment_nm / max(height_m, 1e-3))


def R_WG(yaw_rad: float | np.ndarray) -> np.ndarray:
    """Rotation of G with the fingers down (G z = -W z) and G x at ``yaw`` from W x;
    ``(3, 3)``, or ``(N, 3, 3)`` for ``N`` yaws (the same numbers, to the last bit)."""
    if np.ndim(yaw_rad) == 0:  # the executor's many single poses: no array machinery
        c, s = np.cos(yaw_rad), np.sin(yaw_rad)
        # Columns: G x, G y = G z x G x, G z.
        return np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])
    yaw = np.asarray(yaw_rad, dtype=float).reshape(-1)
    R = np.zeros((len(yaw), 3, 3))
    R[:, 0, 0] = R[:, 1, 1] = np.cos(yaw)
    R[:, 1, 1] *= -1.0
    R[:, 0, 1] = R[:, 1, 0] = np.sin(yaw)
    R[:, 2, 2] = -1.0
    return R


def wrap_angle(angle: float | np.ndarray) -> float | np.ndarray:
    """The same angle in [-pi, pi); an array of angles element by element."""
    wrapped = (np.asarray(angle, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi
    return float(wrapped) if np.ndim(angle) == 0 else wrapped


@dataclass(frozen=True)
class GripperPose:
    """A fingers-down gripper pose: origin of G in W (metres) and yaw about W z (rad)."""

    p_WG: np.ndarray
    yaw_rad: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "p_WG", np.asarray(self.p_WG, dtype=float).reshape(3))

    @property
    def rotation(self) -> np.ndarray:
        return R_WG(self.yaw_rad)

    def matrix(self) -> np.ndarray:
        """The 4x4 homogeneous transform X_WG."""
        X = np.eye(4)
        X[:3, :3], X[:3, 3] = self.rotation, self.p_WG
        return X

    def transform(self, points_G: np.ndarray) -> np.ndarray:
        """Points given in G, expressed in W."""
        return np.asarray(points_G) @ self.rotation.T + self.p_WG

    def moved(self, delta_W=(0.0, 0.0, 0.0), yaw_rad: float | None = None) -> "GripperPose":
        return GripperPose(self.p_WG + np.asarray(delta_W, dtype=float),
                           self.yaw_rad if yaw_rad is None else yaw_rad)

    @staticmethod
    def from_matrix(X_WG: np.ndarray) -> "GripperPose":
        """The nearest fingers-down pose to any X_WG (its yaw from G's x)."""
        X_WG = np.asarray(X_WG)
        x = X_WG[:3, 0]
        return GripperPose(X_WG[:3, 3], float(np.arctan2(x[1], x[0])))


@dataclass(frozen=True)
class Aabb:
    """An axis-aligned box in W, ``lower <= p <= upper`` (metres)."""

    lower: np.ndarray
    upper: np.ndarray

    def __post_init__(self):
        lower = np.asarray(self.lower, dtype=float).reshape(3)
        upper = np.asarray(self.upper, dtype=float).reshape(3)
        if np.any(upper < lower):
            raise ValueError(f"box upper {upper} below lower {lower}")
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)

    @staticmethod
    def of_points(points: np.ndarray) -> "Aabb":
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        return Aabb(points.min(axis=0), points.max(axis=0))

    @property
    def center(self) -> np.ndarray:
        return (self.lower + self.upper) / 2.0

    @property
    def top_z(self) -> float:
        return float(self.upper[2])

    def inflated(self, margin_m: float) -> "Aabb":
        return Aabb(self.lower - margin_m, self.upper + margin_m)

    def contains(self, p: np.ndarray) -> bool:
        p = np.asarray(p, dtype=float)
        return bool(np.all(p >= self.lower) and np.all(p <= self.upper))

    def overlaps(self, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        """Whether each box ``[lower[i], upper[i]]`` overlaps this one, ``(n,)`` bool."""
        return np.all((np.asarray(lower) <= self.upper) & (np.asarray(upper) >= self.lower), axis=-1)

    def ray_entries(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """:meth:`ray_entry` of many rays, ``(..., 3)`` origins and unit directions
        (broadcast): the entry distances, NaN where a ray misses the box."""
        origins, directions = np.broadcast_arrays(np.asarray(origins, float), np.asarray(directions, float))
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (self.lower - origins) / directions
            t2 = (self.upper - origins) / directions
        parallel = np.abs(directions) < 1e-12
        inside_slab = (origins >= self.lower) & (origins <= self.upper)
        outside = np.any(parallel & ~inside_slab, axis=-1)
        t_near = np.where(parallel, -np.inf, np.minimum(t1, t2)).max(axis=-1)
        t_far = np.where(parallel, np.inf, np.maximum(t1, t2)).min(axis=-1)
        t_enter = np.maximum(t_near, 0.0)
        return np.where(outside | (t_far < t_enter), np.nan, t_enter)

    def ray_entry(self, origin: np.ndarray, direction: np.ndarray) -> float | None:
        """Distance along a unit ``direction`` at which a ray from ``origin`` enters the
        box (0 if it starts inside), or None if it misses it (slab method)."""
        origin, direction = np.asarray(origin, float), np.asarray(direction, float)
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (self.lower - origin) / direction
            t2 = (self.upper - origin) / direction
        parallel = np.abs(direction) < 1e-12
        inside_slab = (origin >= self.lower) & (origin <= self.upper)
        if np.any(parallel & ~inside_slab):
            return None
        t_near = np.where(parallel, -np.inf, np.minimum(t1, t2)).max()
        t_far = np.where(parallel, np.inf, np.maximum(t1, t2)).min()
        if t_far < max(t_near, 0.0):
            return None
        return float(max(t_near, 0.0))


@dataclass(frozen=True)
class GripperEnvelope:
    """Boxes in G that bound the gripper: its body, and the fingers at an opening.

    ``body_lower_G``/``body_upper_G`` bound everything fixed to the gripper base (the
    world builder reads them from the model's collision geometry); the fingers follow
    the layout's :class:`GripperGeometry`.
    """

    body_lower_G: np.ndarray
    body_upper_G: np.ndarray
    geometry: GripperGeometry = DEFAULT_GRIPPER

    def __post_init__(self):
        object.__setattr__(self, "body_lower_G", np.asarray(self.body_lower_G, float).reshape(3))
        object.__setattr__(self, "body_upper_G", np.asarray(self.body_upper_G, float).reshape(3))

    def fingers_box_G(self, opening_m: float) -> tuple[np.ndarray, np.ndarray]:
        """One box around both fingers (pads included) at ``opening_m``."""
        g = self.geometry
        half_x = g.finger_inner_x(opening_m) + g.finger_thickness_m
        half_y = g.finger_width_m / 2.0
        return (np.array([-half_x, -half_y, g.body_length_m]),
                np.array([half_x, half_y, g.tcp_z_m]))


def box_corners(lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """The 8 corners of a box, ``(8, 3)``."""
    pick = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=bool)
    return np.where(pick, np.asarray(upper, float), np.asarray(lower, float))


@dataclass(frozen=True)
class Segment:
    """A straight line from ``start`` to ``end`` at constant speed, in ``duration_s``."""

    start: GripperPose
    end: GripperPose
    duration_s: float

    @property
    def length_m(self) -> float:
        return float(np.linalg.norm(self.end.p_WG - self.start.p_WG))

    def pose_at(self, s: float) -> GripperPose:
        """The pose at fraction ``s`` in [0, 1].

        The yaw is interpolated between the two values as given, not the short way
        round: action yaws lie in [-pi, pi], so the last wrist joint never winds up
        towards its limits over many actions."""
        s = float(np.clip(s, 0.0, 1.0))
        dyaw = self.end.yaw_rad - self.start.yaw_rad
        return GripperPose(self.start.p_WG + s * (self.end.p_WG - self.start.p_WG),
                           self.start.yaw_rad + s * dyaw)

    def samples(self, spacing_m: float = 0.01) -> list[GripperPose]:
        n = max(2, int(np.ceil(self.length_m / spacing_m)) + 1)
        return [self.pose_at(s) for s in np.linspace(0.0, 1.0, n)]


def segment_to(start: GripperPose, end: GripperPose, speed_m_per_s: float,
               config: MotionConfig) -> Segment:
    """A straight segment at ``speed`` (capped at the safety limit), slower if the yaw needs it."""
    speed = min(speed_m_per_s, config.max_speed_m_per_s)
    length = float(np.linalg.norm(end.p_WG - start.p_WG))
    dyaw = abs(end.yaw_rad - start.yaw_rad)
    duration = max(length / speed, dyaw / config.max_yaw_rate_rad_per_s, 1e-3)
    return Segment(start, end, duration)


@dataclass(frozen=True)
class CartesianPath:
    """Segments run back to back from time ``t0_s``; before and after, the end poses hold."""

    segments: tuple[Segment, ...]
    t0_s: float = 0.0
    _ends: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if not self.segments:
            raise ValueError("a path needs at least one segment")
        object.__setattr__(self, "_ends", np.cumsum([s.duration_s for s in self.segments]))

    @staticmethod
    def through(start: GripperPose, waypoints: list[tuple[GripperPose, float]],
                config: MotionConfig, t0_s: float = 0.0) -> "CartesianPath":
        """From ``start`` through ``(pose, speed)`` waypoints, straight lines between them."""
        segments, current = [], start
        for pose, speed in waypoints:
            segments.append(segment_to(current, pose, speed, config))
            current = pose
        return CartesianPath(tuple(segments), t0_s)

    @property
    def duration_s(self) -> float:
        return float(self._ends[-1])

    @property
    def end_time_s(self) -> float:
        return self.t0_s + self.duration_s

    @property
    def start(self) -> GripperPose:
        return self.segments[0].start

    @property
    def end(self) -> GripperPose:
        return self.segments[-1].end

    def speed_at(self, t_s: float) -> tuple[float, float]:
        """Commanded tool speed at ``t_s`` (0 before and after the path) and how long the
        segment at ``t_s`` has been running."""
        tau = t_s - self.t0_s
        i = int(np.searchsorted(self._ends, tau))
        if tau <= 0.0 or i >= len(self.segments):
            return 0.0, 0.0
        segment = self.segments[i]
        begin = self._ends[i - 1] if i > 0 else 0.0
        return segment.length_m / segment.duration_s, float(tau - begin)

    def peak_speeds(self, t0_s: float, t1_s: float) -> tuple[float, float]:
        """The largest commanded tool speed (m/s) and yaw rate (rad/s) between ``t0_s`` and
        ``t1_s`` (0 where the path holds before its start or after its end)."""
        begins = np.concatenate([[0.0], self._ends[:-1]]) + self.t0_s
        ends = self._ends + self.t0_s
        linear, angular = 0.0, 0.0
        for segment, begin, end in zip(self.segments, begins, ends):
            if end > t0_s and begin < t1_s:
                linear = max(linear, segment.length_m / segment.duration_s)
                angular = max(angular, abs(segment.end.yaw_rad - segment.start.yaw_rad) / segment.duration_s)
        return linear, angular

    def pose_at(self, t_s: float) -> GripperPose:
        tau = t_s - self.t0_s
        if tau <= 0.0:
            return self.start
        i = int(np.searchsorted(self._ends, tau))
        if i >= len(self.segments):
            return self.end
        begin = self._ends[i - 1] if i > 0 else 0.0
        segment = self.segments[i]
        return segment.pose_at((tau - begin) / segment.duration_s)

    @staticmethod
    def hold(pose: GripperPose, t0_s: float = 0.0) -> "CartesianPath":
        """Stay at ``pose``."""
        return CartesianPath((Segment(pose, pose, 1e-3),), t0_s)

    def starting_at(self, t0_s: float) -> "CartesianPath":
        return CartesianPath(self.segments, t0_s)

    def samples(self, spacing_m: float = 0.01) -> list[GripperPose]:
        return [pose for segment in self.segments for pose in segment.samples(spacing_m)]


def swept_hits(segment: Segment, lower_G: np.ndarray, upper_G: np.ndarray, obstacle: Aabb,
               spacing_m: float = 0.005) -> bool:
    """Whether a box in G, carried along ``segment``, overlaps ``obstacle``.

    The box is sampled every ``spacing_m`` (less than any clearance used) and each
    sample is bounded by the axis-aligned box of its rotated corners (conservative).
    """
    poses = segment.samples(spacing_m)
    corners_G = box_corners(lower_G, upper_G)
    R = np.stack([p.rotation for p in poses])
    t = np.stack([p.p_WG for p in poses])
    corners_W = np.einsum("nij,kj->nki", R, corners_G) + t[:, None, :]
    return bool(obstacle.overlaps(corners_W.min(axis=1), corners_W.max(axis=1)).any())


def touch_pose(action: TouchAction, config: MotionConfig = MotionConfig(),
               geometry: GripperGeometry = DEFAULT_GRIPPER) -> GripperPose:
    """G's pose at a touch's start: the left outer pad centred on ``start_W``, facing ``direction_W``."""
    yaw = float(np.arctan2(action.direction_W[1], action.direction_W[0]))
    p_GP = geometry.pad_frames_G(config.touch_opening_m)[("left", "outer")][:3, 3]
    return GripperPose(action.start_W - R_WG(yaw) @ p_GP, yaw)


def pinch_pose(action: PinchAction, geometry: GripperGeometry = DEFAULT_GRIPPER) -> GripperPose:
    """G's pose at a pinch's start: the tool centre point (between the fingertips) at ``start_W``."""
    return GripperPose(action.start_W + np.array([0.0, 0.0, geometry.tcp_z_m]), wrap_angle(action.yaw_rad))


def safe_height(obstacle: Aabb, envelope: GripperEnvelope, config: MotionConfig) -> float:
    """Height of G at which the whole gripper (fingertips lowest) clears the box."""
    # A millimetre more, so that the sampled sweep does not graze the inflated box.
    return obstacle.top_z + config.clearance_m + envelope.geometry.tcp_z_m + 1e-3


@dataclass(frozen=True)
class Transit:
    """Waypoints (pose, speed) of a transit, and when in it the fingers may change their
    opening (seconds after its start): at once on a straight transit, after the climb
    on an up-over-down one (opening fingers beside the object could hit it)."""

    waypoints: list
    fingers_from_s: float = 0.0


def plan_transit(current: GripperPose, target: GripperPose, obstacle: Aabb,
                 envelope: GripperEnvelope, opening_now_m: float, opening_target_m: float,
                 config: MotionConfig) -> Transit:
    """A collision-free transit from ``current`` to ``target``.

    Straight when the whole gripper (at the larger of the two openings) stays
    ``clearance_m`` clear of the box; otherwise up to the safe height (or the higher
    of the two poses) with the current opening, across, and down. The vertical legs
    only need to miss the box itself (by ``vertical_clearance_m``): they start or end
    beside it, where a touch begins and ends. Raises :class:`MotionRejected` if the
    path touches the box (a start whose vertical approach is blocked).
    """
    speed = config.max_speed_m_per_s
    widest = max(opening_now_m, opening_target_m)

    def clear(a: GripperPose, b: GripperPose, margin_m: float, opening_m: float) -> bool:
        segment, inflated = segment_to(a, b, speed, config), obstacle.inflated(margin_m)
        boxes = ((envelope.body_lower_G, envelope.body_upper_G), envelope.fingers_box_G(opening_m))
        return not any(swept_hits(segment, lower, upper, inflated) for lower, upper in boxes)

    if clear(current, target, config.clearance_m, widest):
        return Transit([(target, speed)], 0.0)
    vertical = config.vertical_clearance_m
    # Cross at the safe height (or the target's, if higher). From above that height (the
    # home pose) go across and down in one line to above the target, turning on the way,
    # rather than across at the arm's outermost reach.
    z = max(safe_height(obstacle, envelope, config), target.p_WG[2])
    over = GripperPose([target.p_WG[0], target.p_WG[1], z], target.yaw_rad)
    if (current.p_WG[2] > z + 1e-9 and clear(current, over, config.clearance_m, widest)
            and clear(over, target, vertical, widest)):
        waypoints = [(over, speed)] + ([(target, speed)] if z - target.p_WG[2] > 1e-9 else [])
        return Transit(waypoints, segment_to(current, over, speed, config).duration_s)
    z = max(z, current.p_WG[2])
    up = GripperPose([current.p_WG[0], current.p_WG[1], z], current.yaw_rad)
    over = GripperPose([target.p_WG[0], target.p_WG[1], z], target.yaw_rad)
    legs = (((current, up), vertical, opening_now_m), ((up, over), config.clearance_m, widest),
            ((over, target), vertical, widest))
    for (a, b), margin, opening in legs:
        if not clear(a, b, margin, opening):
            raise MotionRejected("no collision-free transit: the vertical approach to the start "
                                 "passes through the object's bounding box")
    waypoints, previous = [], current
    for pose in (up, over, target):
        if (np.linalg.norm(pose.p_WG - previous.p_WG) > 1e-9
                or abs(pose.yaw_rad - previous.yaw_rad) > 1e-9):
            waypoints.append((pose, speed))
        previous = pose
    return Transit(waypoints, segment_to(current, up, speed, config).duration_s)


def guarded_waypoints(start: GripperPose, direction_W: np.ndarray, travel_m: float,
                      entry_m: float | None, slow_speed_m_per_s: float,
                      config: MotionConfig) -> list[tuple[GripperPose, float]]:
    """A guarded straight line of ``travel_m`` along ``direction_W``: full speed up to
    ``guard_margin_m`` before the box (``entry_m`` along the line; None if the line
    misses it, then all at full speed), ``slow_speed_m_per_s`` after that."""
    direction_W = np.asarray(direction_W, dtype=float)
    end = start.moved(direction_W * travel_m)
    if entry_m is None:
        return [(end, config.max_speed_m_per_s)]
    fast = float(np.clip(entry_m - config.guard_margin_m, 0.0, travel_m))
    waypoints = []
    if fast > 1e-6:
        waypoints.append((start.moved(direction_W * fast), config.max_speed_m_per_s))
    if travel_m - fast > 1e-6 or not waypoints:
        waypoints.append((end, slow_speed_m_per_s))
    return waypoints


def closing_segments(center_W: np.ndarray, yaw_rad: float, q_fingers_m: tuple[float, float], obstacle: Aabb,
                     geometry: GripperGeometry, config: MotionConfig) -> tuple[tuple[tuple[float, float], ...], ...]:
    """How each finger (left, right) closes from its position in ``q_fingers_m`` (half an
    opening each) to shut: ``((q_m, speed_m_per_s), ...)``, at ``closing_speed_m_per_s``
    except from ``guard_margin_m`` before the box, and across it, at
    ``guarded_closing_speed_m_per_s`` (both changes of the opening: a finger moves at half).
    The left finger's inner face is at ``+q`` along G x (at ``yaw_rad`` from W x), the right
    one's at ``-q``; a finger whose width (along G y, plus the margin) passes beside the box
    closes at full speed."""
    fast, slow = config.closing_speed_m_per_s / 2.0, config.guarded_closing_speed_m_per_s / 2.0
    margin = config.guard_margin_m
    corners = box_corners(obstacle.lower, obstacle.upper)[:, :2] - np.asarray(center_W, float)[:2]
    along = corners @ np.array([np.cos(yaw_rad), np.sin(yaw_rad)])
    across = corners @ np.array([np.sin(yaw_rad), -np.cos(yaw_rad)])
    half_width = geometry.finger_width_m / 2.0 + margin
    beside = across.max() < -half_width or across.min() > half_width
    segments = []
    for sign, q0 in zip((1.0, -1.0), q_fingers_m):
        # The finger's face at q is inside the box's extent along G x for q in [near, far].
        far, near = max(sign * along), min(sign * along)
        slow_from, slow_to = min(q0, far + margin), max(near, 0.0)
        if beside or slow_from <= slow_to:
            segments.append(((0.0, fast),))
            continue
        steps = [(slow_from, fast), (slow_to, slow), (0.0, fast)]
        segments.append(tuple(step for i, step in enumerate(steps)
                              if abs(step[0] - (q0 if i == 0 else steps[i - 1][0])) > 1e-9))
    return tuple(segments)


def max_clear_travel(start: GripperPose, direction_W: np.ndarray, travel_m: float,
                     lower_G: np.ndarray, upper_G: np.ndarray, obstacle: Aabb,
                     spacing_m: float = 0.002) -> float:
    """How far a box in G can move from ``start`` along ``direction_W`` (up to
    ``travel_m``) before it overlaps ``obstacle``."""
    steps = np.linspace(0.0, travel_m, max(2, int(np.ceil(travel_m / spacing_m)) + 1))
    corners_G = box_corners(lower_G, upper_G) @ start.rotation.T
    p = start.p_WG[None, :] + steps[:, None] * np.asarray(direction_W, float)[None, :]
    corners_W = corners_G[None, :, :] + p[:, None, :]
    hits = obstacle.overlaps(corners_W.min(axis=1), corners_W.max(axis=1))
    if not hits.any():
        return float(travel_m)
    first = int(np.argmax(hits))
    return float(steps[first - 1]) if first > 0 else 0.0


def check_body_clear(path_segments, envelope: GripperEnvelope, obstacle: Aabb,
                     config: MotionConfig, what: str) -> None:
    """Raise MotionRejected if the gripper body comes within ``clearance_m`` of the box."""
    inflated = obstacle.inflated(config.clearance_m)
    for segment in path_segments:
        if swept_hits(segment, envelope.body_lower_G, envelope.body_upper_G, inflated):
            raise MotionRejected(f"the gripper body would hit the object's bounding box during {what}")


def check_above_table(poses: list[GripperPose], geometry: GripperGeometry, config: MotionConfig,
                      what: str) -> None:
    lowest = min(p.p_WG[2] for p in poses) - geometry.tcp_z_m
    if lowest < config.table_clearance_m - 1e-9:
        raise MotionRejected(f"{what} would drive the fingertips {1000 * -lowest:.0f} mm into "
                             f"the table" if lowest < 0 else
                             f"{what} would bring the fingertips within "
                             f"{1000 * config.table_clearance_m:.0f} mm of the table")
