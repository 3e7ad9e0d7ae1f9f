"""Run a scenario: build the diagram, drive it through its keyframes, summarise the touch."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder

from actor_drake.errors import ActorError, ConfigError
from actor_drake.tactile.sensor import TactileFrame
from actor_drake.world.builder import World, build_world
from actor_drake.world.commands import add_keyframe_commands
from actor_drake.world.scenario import Scenario


class SimulationError(ActorError, RuntimeError):
    """The simulation diverged (non-finite state)."""


def make_simulator(diagram, scenario: Scenario) -> Simulator:
    """A Simulator of ``diagram`` (a world of ``scenario``) with the scenario's
    ``simulator_config`` applied."""
    simulator = Simulator(diagram)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    return simulator


def build_simulation(scenario: Scenario, meshcat=None, scripted: bool = True):
    """The scenario's Diagram and World; ``scripted`` connects the keyframe commands."""
    builder = DiagramBuilder()
    world = build_world(scenario, builder, meshcat)
    if scripted:
        add_keyframe_commands(builder, world, scenario.keyframes)
    diagram = builder.Build()
    diagram.set_name("actor_drake_world")
    return diagram, world


def read_tactile(world: World, root_context) -> TactileFrame:
    """The sensor's current reading from the diagram's root context."""
    if world.sensor is None:
        raise ActorError("this world has no tactile sensor (sensor.enabled is false)")
    return world.sensor.GetOutputPort("tactile_frame").Eval(world.sensor.GetMyContextFromRoot(root_context))


def robot_contacts(world: World, plant_context) -> list[tuple[str, str]]:
    """``(robot or gripper body, other body)`` names of every contact the robot makes in
    this state with anything not its own (the object, the table), by the plant's own
    contact queries (hydroelastic surfaces, point pairs as the fallback)."""
    from pydrake.geometry import HydroelasticContactRepresentation

    plant = world.plant
    own = set(plant.GetBodyIndices(world.robot)) | set(plant.GetBodyIndices(world.gripper))
    inspector = world.scene_graph.model_inspector()
    query = plant.get_geometry_query_input_port().Eval(plant_context)
    surfaces, point_pairs = query.ComputeContactSurfacesWithFallback(HydroelasticContactRepresentation.kPolygon)
    pairs = [(s.id_M(), s.id_N()) for s in surfaces] + [(p.id_A, p.id_B) for p in point_pairs]
    touching = set()
    for ids in pairs:
        a, b = (plant.GetBodyFromFrameId(inspector.GetFrameId(g)).index() for g in ids)
        if (a in own) != (b in own):
            mine, other = (a, b) if a in own else (b, a)
            touching.add((plant.get_body(mine).name(), plant.get_body(other).name()))
    return sorted(touching)


def check_clear_start(world: World, plant_context) -> None:
    """A scenario whose robot starts inside the object or the table is an error: the
    first physics step would throw the object (a start is set by the first keyframe,
    ``ur5.initial_q_rad``, or the home pose)."""
    contacts = robot_contacts(world, plant_context)
    if contacts:
        names = {"world": "the table"}
        listed = ", ".join(f"{mine} touches {names.get(other, other)}" for mine, other in contacts[:3])
        raise ConfigError(f"scenario: the robot starts in collision ({listed}); start it clear of the object "
                          "and the table (first keyframe or ur5.initial_q_rad)")


@dataclass
class SimulationSummary:
    sim_time_s: float
    wall_time_s: float
    #: Largest magnitude of each pad's summed taxel force, newtons, by "finger_pad".
    max_pad_force_n: dict[str, float] = field(default_factory=dict)
    max_taxels_in_contact: int = 0
    #: Distinct tactile contact points (merged on a 2 mm grid) seen during the run.
    num_contact_points: int = 0
    object_displacement_m: float = 0.0

    @property
    def real_time_factor(self) -> float:
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else float("inf")

    def lines(self) -> list[str]:
        out = [f"simulated {self.sim_time_s:.3f} s in {self.wall_time_s:.2f} s "
               f"(real-time factor {self.real_time_factor:.2f})"]
        out += [f"  max force {name:12s} {force:7.3f} N" for name, force in self.max_pad_force_n.items()]
        out.append(f"  taxels in contact (max at once): {self.max_taxels_in_contact}")
        out.append(f"  tactile contact points: {self.num_contact_points}")
        out.append(f"  object displacement: {1000 * self.object_displacement_m:.2f} mm")
        return out


def run_scenario(scenario: Scenario, duration_s: float | None = None, meshcat=None,
                 html_path: str | Path | None = None) -> SimulationSummary:
    """Simulate ``scenario`` for ``duration_s`` (default: its end time) and summarise it.

    With a Meshcat and ``html_path``, the run is recorded and saved as a
    self-contained HTML replay.
    """
    diagram, world = build_simulation(scenario, meshcat)
    simulator = make_simulator(diagram, scenario)
    root = simulator.get_mutable_context()
    plant_context = world.plant.GetMyContextFromRoot(root)
    check_clear_start(world, plant_context)
    X_WO0 = world.X_WO(plant_context)
    if meshcat is not None:
        from actor_drake.world.visualization import frame_camera

        frame_camera(meshcat, *world.object_box_W())
    if meshcat is not None and html_path is not None:
        meshcat.StartRecording(frames_per_second=scenario.visualization.publish_rate_hz)
    simulator.Initialize()
    end = scenario.end_time_s() if duration_s is None else float(duration_s)
    step = 1.0 / scenario.sensor.update_rate_hz
    summary = SimulationSummary(sim_time_s=end, wall_time_s=0.0,
                                max_pad_force_n={f"{f}_{p}": 0.0 for f, p in (s.key for s in world.pads)})
    keys = set()
    start = time.perf_counter()
    t = 0.0
    while t < end - 1e-12:
        t = min(end, t + step)
        simulator.AdvanceTo(t)
        if world.sensor is not None:
            frame = read_tactile(world, root)
            for key, span in zip(frame.pad_keys, frame.pad_slices):
                name = f"{key[0]}_{key[1]}"
                force = float(np.linalg.norm(frame.forces_W[span].sum(axis=0)))
                summary.max_pad_force_n[name] = max(summary.max_pad_force_n[name], force)
            summary.max_taxels_in_contact = max(summary.max_taxels_in_contact, int(frame.contact.sum()))
            points, _ = frame.touched_points_W()
            keys.update(map(tuple, np.floor(points / 0.002).astype(np.int64)))
    summary.wall_time_s = time.perf_counter() - start
    state = plant_context.get_discrete_state_vector().CopyToVector()
    if not np.all(np.isfinite(state)):
        raise SimulationError(f"simulation diverged before t = {t:.3f} s (non-finite state)")
    summary.num_contact_points = len(keys)
    summary.object_displacement_m = float(np.linalg.norm(
        world.X_WO(plant_context).translation() - X_WO0.translation()))
    if meshcat is not None and html_path is not None:
        from actor_drake.world.visualization import record_html

        record_html(meshcat, html_path)
    return summary
