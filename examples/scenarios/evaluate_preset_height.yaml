# evaluate with the planner not told the object's height: its grid is the paper's preset
# 0.4 m tall and its action space assumes the object may fill it (actor-drake evaluate
# --scenario THIS --out DIR). The executor's collision envelope still uses the object's true
# box (see the README's limits).
evaluation:
  explore:
    grid_above_box_m: null
