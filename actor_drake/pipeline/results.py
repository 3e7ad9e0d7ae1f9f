"""What one exploration episode produces (the explore job's in-memory result).

Frames: world W (z up, table top z = 0); object O (the mesh frame: z up, resting on
z = 0, centred on the z axis), at pose ``X_WO`` in W. Metres and seconds throughout.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from actor_drake.actions.types import ActionResult


@dataclass
class ExploreConfig:
    """One episode of the main job (the defaults are the paper's)."""

    #: A test object name (``bottle_1``...), ``category:seed``, or a mesh file (metres, z up).
    object: str = "bottle_1"
    #: The object's category (known for test objects; needed by the network for user meshes).
    category: str | None = None
    #: Action selection: ``nbt`` (information gain), ``uniform`` or ``random``.
    strategy: str = "nbt"
    #: The random baseline draws its patches with replacement (default: each patch once
    #: before any repeats; see planning.planner.PlannerConfig).
    random_with_replacement: bool = False
    #: Action budget.
    actions: int = 20
    seed: int = 0
    #: Reconstruction method: ``actor`` (the network) or ``gpis`` (the baseline).
    reconstruction: str = "actor"
    #: Pose method: ``tiqf``, ``icp`` or ``sparse-icp``.
    pose_method: str = "tiqf"
    #: Reconstruct after every action from this one on (the paper: the 4th).
    reconstruct_from_action: int = 4
    #: Minimum tactile points before the network runs (the paper's N_min).
    n_min_points: int = 20
    #: Record a Meshcat replay (replay.html).
    html: bool = True
    #: Network weights (None: the shipped ones).
    weights: str | None = None
    #: Height of the planner's occupancy grid above the table (the paper's preset height,
    #: metres). None: 3 cm above the object's bounding box, which the planner knows a priori
    #: (pipeline.diagram.GRID_MARGIN_ABOVE_M); the planner's own default is 0.4 m.
    grid_height_m: float | None = None
    #: Simulate every step on the full contact physics, free motion included (the slow
    #: reference, about twice the wall time); by default free space is driven kinematically
    #: and the object held while the robot is away (actions.free_space), with the same result.
    full_physics: bool = False


@dataclass
class ActionRecord:
    """The state of the episode after one action."""

    index: int
    result: ActionResult
    #: Tactile points collected so far (cumulative).
    num_points: int
    #: Reconstruction metrics against the true surface after this action, or None
    #: before ``reconstruct_from_action`` / ``n_min_points``.
    metrics: dict[str, float] | None = None
    #: Simulated time at which the episode received the action's result (its start is this
    #: less ``result.sim_duration_s``).
    end_time_s: float = 0.0
    #: How far the object has moved since the episode began, when the result arrived: the
    #: largest distance of a point of its surface from where it was (the paper's actions
    #: must leave the object where it is; the truth every metric uses is its start pose).
    object_displacement_m: float = 0.0


@dataclass
class ExploreResult:
    config: ExploreConfig
    category: str | None
    X_WO: np.ndarray                      # (4, 4) true object pose
    truth_points_W: np.ndarray            # (2048, 3) samples of the true surface in W
    model_points_O: np.ndarray            # (2048, 3) the same samples in O
    tactile_points_W: np.ndarray          # (N, 3)
    tactile_normals_W: np.ndarray         # (N, 3)
    records: list[ActionRecord] = field(default_factory=list)
    reconstruction_W: np.ndarray | None = None   # (2048, 3)
    surface: object | None = None                 # trimesh.Trimesh (ball pivoting) or None
    pose: dict | None = None                      # see pipeline.explore.estimate_poses
    metrics: dict = field(default_factory=dict)
    wall_time_s: float = 0.0
    sim_time_s: float = 0.0
    stage_wall_s: dict[str, float] = field(default_factory=dict)
    #: The object's axis-aligned bounding box in W at the start, ``(lower, upper)``.
    object_bounds_W: tuple[np.ndarray, np.ndarray] | None = None
