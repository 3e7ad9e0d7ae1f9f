# evaluate with NBT as the paper gives it: the expected information gain alone, not corrected
# by what similar actions realised (actor-drake evaluate --scenario THIS --out DIR).
evaluation:
  explore:
    planner:
      gain_calibration:
        by_region: false
        by_kind: false
