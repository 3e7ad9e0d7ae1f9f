"""Typed scenario configuration, loaded from YAML (Drake style).

A scenario file names only what differs from the defaults; unknown keys and values
of the wrong type are errors. Example (``diagrams/squeeze_can.yaml``)::

    object: {name: can}
    keyframes:
      - {time_s: 0.0, position_m: [0, 0, 0.27], opening_m: 0.14}
      - {time_s: 0.6, position_m: [0, 0, 0.27], opening_m: 0.0}

Frames: world ``W`` (z up, table top at z = 0), gripper ``G`` and pads ``P`` as in
:mod:`actor_drake.tactile.layout`.
"""

# No "from __future__ import annotations": pydrake.common.yaml reads the field types.

import math
from dataclasses import dataclass, field
from pathlib import Path

from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.analysis import SimulatorConfig

from actor_drake.errors import ConfigError

ROBOTS = ("rig", "ur5")
CONTACT_APPROXIMATIONS = ("lagged", "similar", "sap", "tamsi")
CONTACT_MODELS = ("hydroelastic_with_fallback", "hydroelastic", "point")
SURFACE_REPRESENTATIONS = ("polygon", "triangle")


def default_plant_config() -> MultibodyPlantConfig:
    """The MultibodyPlant's settings (Drake's own config, applied by ``AddMultibodyPlant``):
    a 1 ms step; ``lagged`` keeps the pressure integral equal to the force Drake applies
    (``sap`` does not); polygon surfaces are 2-3 times faster; point contact (rigid-rigid
    pairs such as the object on the table) penetrates by 0.5 mm."""
    return MultibodyPlantConfig(time_step=1e-3, discrete_contact_approximation="lagged",
                                contact_model="hydroelastic_with_fallback",
                                contact_surface_representation="polygon", penetration_allowance=5e-4)


@dataclass
class GripperSettings:
    """Robotiq 2F-140 drive: two prismatic fingers under in-plant PD."""

    #: Effort limit of each finger actuator, i.e. the largest grip force (2F-140: 10-125 N).
    max_grip_force_n: float = 40.0
    kp_n_per_m: float = 4000.0
    kd_n_s_per_m: float = 60.0
    #: Inner-surface gap at t = 0, metres (0 closed, 0.14 fully open).
    initial_opening_m: float = 0.14
    #: The gripper's SDFormat file; empty: the shipped model (``models/robotiq_2f140``, written
    #: by ``actor_drake.world.gripper_model``, which can write variants with other pad
    #: materials). Its pads must sit where ``actor_drake.tactile.layout`` puts them.
    model_sdf: str = ""


@dataclass
class RigSettings:
    """The test rig: the gripper on x, y, z prismatic joints and a yaw joint.

    ``X_WG = Translation(position) * RotZ(yaw) * RollPitchYaw(rpy_deg)``; the default
    points the fingers down (G z along -W z).
    """

    rpy_deg: list[float] = field(default_factory=lambda: [180.0, 0.0, 0.0])
    kp_n_per_m: float = 20000.0
    kd_n_s_per_m: float = 600.0
    max_force_n: float = 400.0
    kp_yaw_nm_per_rad: float = 200.0
    kd_yaw_nm_s_per_rad: float = 20.0
    max_torque_nm: float = 50.0


@dataclass
class Ur5Settings:
    """The arm: its joint positions at t = 0 (held by its own PD controllers)."""

    #: Empty: the arm's home (``actor_drake.world.ur5.UR5_HOME_Q``).
    initial_q_rad: list[float] = field(default_factory=list)


@dataclass
class SensorSettings:
    """TactileSensor parameters."""

    enabled: bool = True
    #: Rate of the sensor's periodic update (XELA uSkin streams at about 100 Hz).
    update_rate_hz: float = 100.0
    #: Baseline of the normalised reading ``(baseline + |F|) / baseline``: with the
    #: paper's tau_f = 1.1 a taxel reports contact from 0.1 x baseline = 0.02 N, about
    #: what the XELA and Contactile arrays resolve (see tactile.sensor).
    baseline_force_n: float = 0.2
    tau_f: float = 1.1


@dataclass
class ObjectSettings:
    """The (transparent) object: a named test object, a category instance, or a mesh file."""

    #: A test object name (``can``, ``bottle_1``, ...; it wins over a category of the same
    #: name), ``category:seed`` (``cup:12``), or a category (then ``seed`` is used).
    name: str = "can"
    #: A mesh file (OBJ, STL, PLY), relative to the scenario file; overrides ``name``.
    mesh: str = ""
    #: Category of a user mesh (informational, passed on to the pipeline).
    category: str = ""
    seed: int = 0
    #: Pose of the mesh frame in W (meshes rest on their z = 0 plane).
    position_m: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    #: Welded to the world instead of free. Free is the honest default: the tests
    #: check that touching does not push it.
    fixed: bool = False
    #: Glass; a free object's mass is volume x density unless ``mass_kg`` > 0.
    density_kg_per_m3: float = 2500.0
    mass_kg: float = 0.0
    #: Coulomb friction of glass; Drake combines two materials' coefficients as
    #: 2 a b / (a + b): 0.85 against the pads (0.9), 0.62 on the table (0.5).
    friction: float = 0.8
    #: Drawn glass-like: light blue, mostly transparent.
    rgba: list[float] = field(default_factory=lambda: [0.75, 0.9, 1.0, 0.3])


@dataclass
class TableSettings:
    """The table: drawn as a box whose top is the z = 0 plane; it collides as a stiff
    compliant half-space (see ``actor_drake.world.builder``)."""

    size_m: list[float] = field(default_factory=lambda: [1.2, 0.9, 0.05])
    center_xy_m: list[float] = field(default_factory=lambda: [0.0, 0.0])
    friction: float = 0.5


#: Where the rig holds G (W frame) when a scenario has no keyframes: 50 cm above the table
#: top, so the fingertips (18 cm below G) clear every test object (the tallest is 27 cm).
RIG_HOME_POSITION_M = (0.0, 0.0, 0.5)


@dataclass
class Keyframe:
    """A commanded state at a time; commands are linear between keyframes.

    ``position_m`` (G's origin in W) and ``yaw_rad`` drive the rig and are ignored
    with the UR5; ``opening_m`` drives the fingers.
    """

    time_s: float = 0.0
    position_m: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.4])
    yaw_rad: float = 0.0
    opening_m: float = 0.14


def start_keyframes(scenario: "Scenario") -> list[Keyframe]:
    """The scenario's keyframes, or, without any, one that holds the home pose (the rig at
    :data:`RIG_HOME_POSITION_M`, the UR5 at its home joints) with the initial opening."""
    if scenario.keyframes:
        return scenario.keyframes
    return [Keyframe(position_m=list(RIG_HOME_POSITION_M), opening_m=scenario.gripper.initial_opening_m)]


@dataclass
class VisualizationSettings:
    """What Meshcat shows when a Meshcat is given."""

    publish_rate_hz: float = 30.0
    contact_forces: bool = True
    #: Taxel boxes coloured by force, and the tactile points as they accrue.
    taxels: bool = True
    #: Force drawn at full colour, newtons per taxel.
    taxel_full_scale_n: float = 2.0


@dataclass
class Scenario:
    robot: str = "rig"
    plant_config: MultibodyPlantConfig = field(default_factory=default_plant_config)
    #: The Simulator's settings (Drake's own config, applied by ``ApplySimulatorConfig``;
    #: the plant is discrete, so the integrator only spans the steps between its updates).
    simulator_config: SimulatorConfig = field(default_factory=SimulatorConfig)
    gripper: GripperSettings = field(default_factory=GripperSettings)
    rig: RigSettings = field(default_factory=RigSettings)
    ur5: Ur5Settings = field(default_factory=Ur5Settings)
    sensor: SensorSettings = field(default_factory=SensorSettings)
    object: ObjectSettings = field(default_factory=ObjectSettings)
    table: TableSettings = field(default_factory=TableSettings)
    visualization: VisualizationSettings = field(default_factory=VisualizationSettings)
    keyframes: list[Keyframe] = field(default_factory=list)
    #: Simulated time of ``actor-drake simulate``; 0 means up to the last keyframe.
    duration_s: float = 0.0

    def end_time_s(self) -> float:
        if self.duration_s > 0:
            return self.duration_s
        return max((k.time_s for k in self.keyframes), default=1.0)


def _check(condition: bool, message: str) -> None:
    if not condition:
        raise ConfigError(message)


def _finite(values, count: int, name: str) -> None:
    _check(len(values) == count and all(math.isfinite(float(v)) for v in values),
           f"scenario: {name} must be {count} finite numbers, got {values!r}")


def validate(scenario: Scenario) -> Scenario:
    """Raise :class:`ConfigError` naming the first invalid value; returns the scenario."""
    s = scenario
    _check(s.robot in ROBOTS, f"scenario: robot must be one of {ROBOTS}, got {s.robot!r}")
    p = s.plant_config
    _check(math.isfinite(p.time_step) and p.time_step > 0,
           f"scenario: plant_config.time_step must be positive (a discrete plant), got {p.time_step}")
    _check(p.discrete_contact_approximation in CONTACT_APPROXIMATIONS,
           f"scenario: plant_config.discrete_contact_approximation must be one of {CONTACT_APPROXIMATIONS}")
    _check(p.contact_model in CONTACT_MODELS,
           f"scenario: plant_config.contact_model must be one of {CONTACT_MODELS}")
    _check(p.contact_surface_representation in SURFACE_REPRESENTATIONS,
           f"scenario: plant_config.contact_surface_representation must be one of {SURFACE_REPRESENTATIONS}")
    _check(math.isfinite(p.penetration_allowance) and p.penetration_allowance > 0,
           f"scenario: plant_config.penetration_allowance must be positive, got {p.penetration_allowance}")
    g = s.gripper
    _check(0 < g.max_grip_force_n <= 125.0,
           f"scenario: gripper.max_grip_force_n must be in (0, 125] N, got {g.max_grip_force_n}")
    _check(g.kp_n_per_m > 0 and g.kd_n_s_per_m >= 0, "scenario: gripper gains must be positive")
    _check(0 <= g.initial_opening_m <= 0.14,
           f"scenario: gripper.initial_opening_m must be in [0, 0.14] m, got {g.initial_opening_m}")
    _check(not g.model_sdf or Path(g.model_sdf).is_file(),
           f"scenario: gripper.model_sdf not found: {g.model_sdf}")
    _finite(s.rig.rpy_deg, 3, "rig.rpy_deg")
    if s.ur5.initial_q_rad:
        _finite(s.ur5.initial_q_rad, 6, "ur5.initial_q_rad")
    sen = s.sensor
    _check(sen.update_rate_hz > 0, f"scenario: sensor.update_rate_hz must be positive, got {sen.update_rate_hz}")
    _check(sen.baseline_force_n > 0, f"scenario: sensor.baseline_force_n must be positive, got {sen.baseline_force_n}")
    _check(sen.tau_f > 1.0, f"scenario: sensor.tau_f must exceed 1 (the resting signal), got {sen.tau_f}")
    o = s.object
    _check(bool(o.name or o.mesh), "scenario: object needs a name or a mesh")
    _finite(o.position_m, 3, "object.position_m")
    _finite(o.rpy_deg, 3, "object.rpy_deg")
    _finite(o.rgba, 4, "object.rgba")
    _check(not isinstance(o.seed, bool) and o.seed >= 0,
           f"scenario: object.seed must be a non-negative integer, got {o.seed!r}")
    _check(o.density_kg_per_m3 > 0 and o.mass_kg >= 0, "scenario: object density must be positive")
    _check(o.friction >= 0 and s.table.friction >= 0, "scenario: friction must be non-negative")
    _finite(s.table.size_m, 3, "table.size_m")
    _check(min(s.table.size_m) > 0, "scenario: table.size_m must be positive")
    _finite(s.table.center_xy_m, 2, "table.center_xy_m")
    times = [k.time_s for k in s.keyframes]
    _check(all(b > a for a, b in zip(times, times[1:])),
           f"scenario: keyframe times must increase, got {times}")
    for k in s.keyframes:
        _finite(k.position_m, 3, "keyframe position_m")
        _check(0 <= k.opening_m <= 0.14, f"scenario: keyframe opening_m must be in [0, 0.14] m, got {k.opening_m}")
    _check(s.duration_s >= 0, f"scenario: duration_s must be non-negative, got {s.duration_s}")
    return s


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file."""
    from actor_drake.files import read_text

    path = Path(path)
    if not path.exists():
        raise ConfigError(f"scenario file not found: {path}")
    scenario = loads_scenario(read_text(path, "scenario"), source=str(path))
    mesh = Path(scenario.object.mesh)
    if scenario.object.mesh and not mesh.is_absolute():  # relative to the scenario file
        scenario.object.mesh = str(path.parent / mesh)
    return scenario


#: Top-level keys of an ACTOR scenario (the world and the explore settings; see pipeline.scenario).
EXPLORATION_SECTIONS = ("world", "explore")


def yaml_error_text(error) -> str:
    """A YAML syntax error in a few words: the problem and its line."""
    problem = getattr(error, "problem", None) or str(error).splitlines()[0]
    mark = getattr(error, "problem_mark", None)
    return f"{problem} at line {mark.line + 1}" if mark is not None else problem


def scenario_mapping(text: str, source: str) -> dict:
    """The top-level mapping of scenario YAML text (empty for an empty file), or a
    :class:`ConfigError` for text that is not valid YAML or not a mapping; the typed read
    (``yaml_load_typed``) follows."""
    import yaml

    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ConfigError(f"scenario {source}: not valid YAML ({yaml_error_text(error)})") from None
    if data is not None and not isinstance(data, dict):
        raise ConfigError(f"scenario {source}: expected a mapping of settings at the top level, "
                          f"got {type(data).__name__}")
    return data or {}


def loads_scenario(text: str, source: str = "<string>") -> Scenario:
    """Parse and validate scenario YAML text."""
    from pydrake.common.yaml import yaml_load_typed

    data = scenario_mapping(text, source)
    if any(key in data for key in EXPLORATION_SECTIONS):
        raise ConfigError(f"scenario {source} is an exploration scenario (sections {list(EXPLORATION_SECTIONS)}): "
                          f"run it with `actor-drake explore --scenario {source}`")
    try:
        scenario = yaml_load_typed(schema=Scenario, data=text) if data else Scenario()
    except (RuntimeError, ValueError, TypeError) as error:
        message = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise ConfigError(f"scenario {source}: {message}") from None
    return validate(scenario)
