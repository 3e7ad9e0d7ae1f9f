# evaluate with NBT as the paper gives it: the expected information gain of the paper's
# sensor model alone (no gripper-body feasibility), not corrected by what similar actions
# realised, after the paper's random start (no top probe)
# (actor-drake evaluate --scenario THIS --out DIR).
evaluation:
  explore:
    planner:
      top_probe: false
      body_blocking: false
      gain_calibration:
        by_region: false
        by_kind: false
