"""The ACTOR diagram: one Drake Diagram from the plant to the pose estimate.

::

    NbtPlanner ── next_action ──> ActionExecutor ──> diff IK ──> MultibodyPlant (UR5, 2F-140,
        ▲                            ▲   │ action_result         pads, table, object)
        │ action_result              │   ▼                          │ contact results
        └────────────────────────────┼─ TactileCloudAccumulator     ▼
                        tactile_frame└──────────────── TactileSensor
                                         │ tactile_points
                       ReconstructionSystem ──> reconstruction
                                         │                 │
                                         ▼                 ▼ (in its own frame)
                                      TiqfEstimator ──> pose_estimate (category level)
                                         ▲ occupancy (free space), from the NbtPlanner
               object_model ──> TiqfEstimator ──> instance_pose_estimate (the known object)

Every connection is a named port; the robot itself (plant, sensor, motion, executor) is
one sub-Diagram, the action stack of :func:`actor_drake.actions.episode.make_action_stack`
(input ``action``, output ``action_result``), shared with the action-only
:class:`~actor_drake.actions.episode.Episode`. A run reads its results from
the exported output ports (:data:`OUTPUT_PORTS`) only; the reconstruction and both pose
estimates are cached outputs, computed when read after the tactile cloud changed.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantValueSource

from actor_drake.actions.episode import ActionStack, EpisodeConfig, make_action_stack, object_bounds_W
from actor_drake.estimation.initialization import GlobalInitConfig
from actor_drake.estimation.system import EstimatorConfig, TiqfEstimator
from actor_drake.pipeline.cloud import TactileCloudAccumulator
from actor_drake.pipeline.config import ExploreConfig
from actor_drake.planning.planner import GRID_MARGIN_ABOVE_M, PlannerConfig, fitted_to_box
from actor_drake.planning.system import NbtPlanner
from actor_drake.planning.visualization import OccupancyGridVisualizer
from actor_drake.pointcloud import N_IN, sample_surface
from actor_drake.reconstruction.system import ReconstructionSystem, ReconstructionSystemConfig
from actor_drake.world.builder import World


class ReconstructionFrame(LeafSystem):
    """Expresses the reconstruction (W) in its own frame R: origin at the centre of its
    footprint on the table, axes parallel to W, so the pose estimator places a model
    that carries no pose of its own.

    Ports: input ``points_W``; outputs ``points_R`` and ``X_WR`` (abstract 4x4)."""

    def __init__(self):
        super().__init__()
        empty = np.zeros((0, 3))
        self._input = self.DeclareAbstractInputPort("points_W", AbstractValue.Make(empty))
        self.DeclareAbstractOutputPort("points_R", lambda: AbstractValue.Make(empty), self._calc_points)
        self.DeclareAbstractOutputPort("X_WR", lambda: AbstractValue.Make(np.eye(4)), self._calc_pose)

    @staticmethod
    def frame_origin_W(points_W: np.ndarray) -> np.ndarray:
        if len(points_W) == 0:
            return np.zeros(3)
        lo, hi = points_W.min(axis=0), points_W.max(axis=0)
        return np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])

    def _calc_points(self, context, output):
        points = np.asarray(self._input.Eval(context), dtype=float).reshape(-1, 3)
        output.set_value(points - self.frame_origin_W(points))

    def _calc_pose(self, context, output):
        X = np.eye(4)
        X[:3, 3] = self.frame_origin_W(np.asarray(self._input.Eval(context), dtype=float).reshape(-1, 3))
        output.set_value(X)


#: The diagram's exported output ports: what a run reads of its results.
OUTPUT_PORTS = ("tactile_points", "tactile_normals", "action_results", "num_actions", "num_decisions",
                "occupancy", "reconstruction", "reconstruction_R", "reconstruction_frame", "pose_estimate",
                "model_points_O", "instance_pose_estimate", "body_poses", "gain_log")


@dataclass
class ActorDiagram:
    """The built diagram and its parts. Results are read from ``diagram``'s exported output
    ports (:data:`OUTPUT_PORTS`); the parts are for wiring, inspection and benchmarks."""

    diagram: Diagram
    stack: ActionStack
    planner: NbtPlanner
    cloud: TactileCloudAccumulator
    reconstruction: ReconstructionSystem
    reconstruction_frame: ReconstructionFrame
    estimator: TiqfEstimator
    instance_estimator: TiqfEstimator
    grid_visualizer: OccupancyGridVisualizer | None = None

    @property
    def world(self) -> World:
        return self.stack.world


def build_actor_diagram(scenario, *, planner_config: PlannerConfig,
                        reconstruction_config: ReconstructionSystemConfig,
                        estimator_config: EstimatorConfig,
                        instance_estimator_config: EstimatorConfig | None = None,
                        model_seed: int = 0,
                        episode_config: EpisodeConfig | None = None,
                        meshcat=None, grid_margin_above_m: float | None = GRID_MARGIN_ABOVE_M) -> ActorDiagram:
    """Build the full ACTOR diagram for a scenario (see the module docstring).

    The planner's grid reaches ``grid_margin_above_m`` above the object's bounding box
    (None: keep ``planner_config.grid_height_m``, the paper's preset height). The
    instance-level estimator (``instance_estimator_config``; by default the category
    estimator's settings at unit scale, with the global search) places the known object:
    ``N_IN`` samples of its surface in O drawn with ``model_seed`` (exported as
    ``model_points_O``)."""
    builder = DiagramBuilder()
    stack = make_action_stack(scenario, config=episode_config or EpisodeConfig(), meshcat=meshcat)
    builder.AddSystem(stack.diagram)
    bounds = object_bounds_W(stack.world)
    if grid_margin_above_m is not None:
        planner_config = fitted_to_box(planner_config, box_height_m=float(bounds.upper[2]),
                                       grid_margin_above_m=grid_margin_above_m)
    if instance_estimator_config is None:
        instance_estimator_config = replace(estimator_config, estimate_scale=False,
                                            initialization=estimator_config.initialization or GlobalInitConfig())
    # The planner knows the object's 2D bounding box a priori (as the paper assumes).
    planner = builder.AddSystem(NbtPlanner(planner_config, (bounds.lower[:2], bounds.upper[:2])))
    planner.set_name("nbt_planner")
    cloud = builder.AddSystem(TactileCloudAccumulator())
    cloud.set_name("tactile_cloud")
    reconstruction = builder.AddSystem(ReconstructionSystem(reconstruction_config))
    reconstruction.set_name("reconstruction")
    frame = builder.AddSystem(ReconstructionFrame())
    frame.set_name("reconstruction_frame")
    estimator = builder.AddSystem(TiqfEstimator(estimator_config))
    estimator.set_name("pose_estimator")
    model_O = sample_surface(stack.world.scene_object.mesh, N_IN, seed=model_seed)
    model = builder.AddSystem(ConstantValueSource(AbstractValue.Make(model_O)))
    model.set_name("object_model")
    instance_estimator = builder.AddSystem(TiqfEstimator(instance_estimator_config))
    instance_estimator.set_name("instance_pose_estimator")

    actions = stack.diagram
    builder.Connect(planner.GetOutputPort("next_action"), actions.GetInputPort("action"))
    builder.Connect(actions.GetOutputPort("action_result"), planner.GetInputPort("action_result"))
    builder.Connect(actions.GetOutputPort("action_result"), cloud.GetInputPort("action_result"))
    builder.Connect(cloud.GetOutputPort("tactile_points"), reconstruction.GetInputPort("tactile_points"))
    builder.Connect(reconstruction.GetOutputPort("reconstruction"), frame.GetInputPort("points_W"))
    for pose_estimator, model_port in ((estimator, frame.GetOutputPort("points_R")),
                                       (instance_estimator, model.get_output_port())):
        builder.Connect(cloud.GetOutputPort("tactile_points"), pose_estimator.GetInputPort("scene_points"))
        builder.Connect(model_port, pose_estimator.GetInputPort("model_points"))
        builder.Connect(planner.GetOutputPort("occupancy"), pose_estimator.GetInputPort("occupancy"))

    grid_visualizer = None
    if meshcat is not None:
        grid_visualizer = builder.AddSystem(OccupancyGridVisualizer(meshcat, period_s=0.1))
        grid_visualizer.set_name("occupancy_grid_visualizer")
        builder.Connect(planner.GetOutputPort("occupancy"), grid_visualizer.GetInputPort("occupancy"))

    exported = {"tactile_points": cloud.GetOutputPort("tactile_points"),
                "tactile_normals": cloud.GetOutputPort("tactile_normals"),
                "action_results": cloud.GetOutputPort("results"),
                "num_actions": cloud.GetOutputPort("num_actions"),
                "num_decisions": planner.GetOutputPort("num_decisions"),
                "occupancy": planner.GetOutputPort("occupancy"),
                "reconstruction": reconstruction.GetOutputPort("reconstruction"),
                "reconstruction_R": frame.GetOutputPort("points_R"),
                "reconstruction_frame": frame.GetOutputPort("X_WR"),
                "pose_estimate": estimator.GetOutputPort("pose_estimate"),
                "model_points_O": model.get_output_port(),
                "instance_pose_estimate": instance_estimator.GetOutputPort("pose_estimate"),
                "body_poses": actions.GetOutputPort("body_poses"),
                "gain_log": planner.GetOutputPort("gain_log")}
    assert tuple(exported) == OUTPUT_PORTS
    for name, port in exported.items():
        builder.ExportOutput(port, name)
    diagram = builder.Build()
    diagram.set_name("actor")
    return ActorDiagram(diagram, stack, planner, cloud, reconstruction, frame, estimator, instance_estimator,
                        grid_visualizer)


def build_from_scenario(actor_scenario, meshcat=None) -> ActorDiagram:
    """The ACTOR diagram of an :class:`~actor_drake.pipeline.scenario.ActorScenario`."""
    return build_for_explore(actor_scenario.explore, actor_scenario.world, meshcat)


def reconstruction_system_config(config: ExploreConfig) -> ReconstructionSystemConfig:
    """The reconstruction system's settings for an explore job: its section, told the job's category."""
    return replace(config.reconstruction, category=config.category)


def build_for_explore(config: ExploreConfig, scenario, meshcat=None) -> ActorDiagram:
    """The ACTOR diagram for an explore job's settings: each section of the tree is the
    config of its system; the planner is seeded by the job's seed, the network told its
    category and the episode its contact mode (pipeline.config.JOB_FILLED)."""
    return build_actor_diagram(
        scenario, planner_config=replace(config.planner, seed=config.seed),
        reconstruction_config=reconstruction_system_config(config),
        estimator_config=config.estimator,
        model_seed=config.seed,
        episode_config=replace(config.episode, contact=config.contact),
        meshcat=meshcat,
        grid_margin_above_m=config.grid_above_box_m)


def render_svg(diagram, max_depth: int = 1) -> str:
    """The diagram drawn by Graphviz's ``dot`` as SVG text (``max_depth`` levels of
    sub-diagrams expanded)."""
    import shutil
    import subprocess

    from actor_drake.errors import ConfigError

    dot = shutil.which("dot")
    if dot is None:
        raise ConfigError("Graphviz 'dot' is not installed (apt-get install graphviz); "
                          "use --dot to write the Graphviz source instead")
    graph = diagram.GetGraphvizString(max_depth=max_depth)
    done = subprocess.run([dot, "-Tsvg"], input=graph, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise ConfigError(f"dot failed: {done.stderr.strip().splitlines()[0] if done.stderr else done.returncode}")
    return done.stdout
