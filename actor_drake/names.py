"""The names a user chooses from, listed once: the CLI's choices, the configs' checks and
the evaluation's tables all read them here."""

#: Action selection: next-best-touch (ACTOR's information gain) and its two baselines.
STRATEGIES = ("nbt", "uniform", "random")
#: Reconstruction in the explore pipeline: the network and its GPIS baseline.
RECONSTRUCTION_METHODS = ("actor", "gpis")
#: The evaluation's further reconstruction baselines: the input's convex hull, the input.
RECONSTRUCTION_BASELINES = ("hull", "input")
#: Pose estimation: the paper's TIQF and its ICP and Sparse ICP baselines.
POSE_METHODS = ("tiqf", "icp", "sparse-icp")
