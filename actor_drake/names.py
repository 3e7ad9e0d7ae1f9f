"""The names a user chooses from, listed once: the CLI's choices, the configs' checks and
the evaluation's tables all read them here."""

#: Action selection: next-best-touch (ACTOR's information gain) and its two baselines (the
#: paper's comparison, and the evaluation's default).
STRATEGIES = ("nbt", "uniform", "random")
#: A policy trained on the touch environment (actor_drake.gym), from its saved weights.
LEARNED_STRATEGY = "learned"
#: Every strategy known by name; a user's own is named ``path/to/file.py:ClassName`` or
#: ``module.name:ClassName`` (planning.strategy_plugins).
BUILTIN_STRATEGIES = STRATEGIES + (LEARNED_STRATEGY,)
#: Reconstruction in the explore pipeline: the network and its GPIS baseline.
RECONSTRUCTION_METHODS = ("actor", "gpis")
#: The evaluation's further reconstruction baselines: the input's convex hull, the input.
RECONSTRUCTION_BASELINES = ("hull", "input")
#: Pose estimation: the paper's TIQF and its ICP and Sparse ICP baselines.
POSE_METHODS = ("tiqf", "icp", "sparse-icp")
#: How actions execute contact: on the plant's hydroelastic step, or placed kinematically
#: with each stop found by a search on the contact reading (actions.quasi_static).
CONTACT_MODES = ("dynamic", "quasi_static")


def contact_mode(text: str) -> str:
    """A contact mode as the command line spells it (``quasi-static`` or ``quasi_static``)."""
    return text.replace("-", "_")
