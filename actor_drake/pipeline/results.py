"""What one exploration episode produces (the explore job's in-memory result).

Frames: world W (z up, table top z = 0); object O (the mesh frame: z up, resting on
z = 0, centred on the z axis), at pose ``X_WO`` in W. Metres and seconds throughout.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from actor_drake.actions.types import ActionResult
from actor_drake.pipeline.config import ExploreConfig

if TYPE_CHECKING:
    import trimesh
    from pydrake.math import RigidTransform

    from actor_drake.planning.gain_calibration import GainRecord


@dataclass
class ActionRecord:
    """The state of the episode after one action."""

    index: int
    result: ActionResult
    #: Tactile points collected so far (cumulative).
    num_points: int
    #: Reconstruction metrics against the true surface after this action, or None
    #: before ``reconstruct_from_action`` / ``reconstruction.n_min``.
    metrics: dict[str, float] | None = None
    #: Simulated time at which the episode received the action's result (its start is this
    #: less ``result.sim_duration_s``).
    end_time_s: float = 0.0
    #: How far the object was moved from where the episode began, at the most, during this
    #: action (sampled every ``EpisodeConfig.poll_s``): the largest distance of a point of
    #: its surface from where it was (the paper's actions must leave the object where it
    #: is; the truth every metric uses is its start pose; a pinch can tip an object that
    #: falls back once it is released).
    object_displacement_m: float = 0.0
    #: Whether this was the last of the results the run loop took in at one poll: the loop
    #: measures the reconstruction after the last of them only.
    end_of_poll: bool = True
    #: The planner's predicted and realised gain of this action (planning.gain_calibration),
    #: or None where the planner had not taken the result in.
    gain: "GainRecord | None" = None


@dataclass
class ExploreResult:
    config: ExploreConfig
    category: str | None
    X_WO: RigidTransform                  # the true object pose
    truth_points_W: np.ndarray            # (2048, 3) samples of the true surface in W
    model_points_O: np.ndarray            # (2048, 3) the same samples in O
    tactile_points_W: np.ndarray          # (N, 3)
    tactile_normals_W: np.ndarray         # (N, 3)
    records: list[ActionRecord] = field(default_factory=list)
    reconstruction_W: np.ndarray | None = None   # (2048, 3)
    surface: trimesh.Trimesh | None = None        # ball pivoting, or None
    pose: dict | None = None                      # see pipeline.explore.pose_document
    metrics: dict = field(default_factory=dict)
    wall_time_s: float = 0.0
    sim_time_s: float = 0.0
    stage_wall_s: dict[str, float] = field(default_factory=dict)
    #: The object's axis-aligned bounding box in W at the start, ``(lower, upper)``.
    object_bounds_W: tuple[np.ndarray, np.ndarray] | None = None
