"""The touch environment's settings (SI units)."""

from __future__ import annotations

from dataclasses import dataclass

from actor_drake.errors import ConfigError
from actor_drake.names import CONTACT_MODES, contact_mode


@dataclass(frozen=True)
class TouchEnvConfig:
    """One touch environment (:class:`~actor_drake.gym.env.TouchReconstructionEnv`).

    ``object`` names the object as ``explore --object`` does (a test object, ``category:seed``
    or a mesh file), the same at every reset; None draws a new procedural training object at
    each reset (``actor_drake.objects.families.make_training_object``: the training families
    only, never a test object), of ``category`` if given, else of a category drawn too.
    """

    object: str | None = None
    category: str | None = None
    #: ``quasi_static`` (default: about 0.1 s of wall time per action) or ``dynamic``
    #: (the 1 ms hydroelastic step, about 2 s per action); see EpisodeConfig.contact.
    contact: str = "quasi_static"
    #: Steps per episode: every step is one action (a rejected one too).
    max_actions: int = 20
    #: The base reward of a step is minus this (a small cost per action); the prediction's
    #: loss is taken off it (ap_gym's convention).
    cost_per_action: float = 0.01
    #: Rows of the observation's tactile cloud (the points after this many are dropped,
    #: and ``info["tactile_points_dropped"]`` counts them).
    max_tactile_points: int = 1024
    #: Cells of the observation's occupancy window (x, y, z), at the planner's resolution,
    #: centred on the box and starting at the table: 32 x 32 x 40 cm at 1 cm holds every
    #: category's training range (a larger grid is cropped about its centre).
    occupancy_cells: tuple[int, int, int] = (32, 32, 40)
    #: Points of the ground truth surface the prediction is scored against.
    target_points: int = 2048

    def __post_init__(self):
        object.__setattr__(self, "contact", contact_mode(self.contact))
        if self.contact not in CONTACT_MODES:
            raise ConfigError(f"contact must be one of {', '.join(CONTACT_MODES)}, got {self.contact!r}")
        for name in ("max_actions", "max_tactile_points", "target_points"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"{name} must be a positive integer, got {value!r}")
        if not self.cost_per_action >= 0:
            raise ConfigError(f"cost_per_action must be non-negative, got {self.cost_per_action!r}")
        cells = tuple(self.occupancy_cells)
        if len(cells) != 3 or any(isinstance(n, bool) or not isinstance(n, int) or n < 1 for n in cells):
            raise ConfigError(f"occupancy_cells must be 3 positive integers, got {self.occupancy_cells!r}")
        object.__setattr__(self, "occupancy_cells", cells)
        if self.category is not None:
            from actor_drake.objects import check_category

            check_category(self.category)
