# evaluate with the planner not told the object's height but finding it by touch: the grid
# starts at the paper's preset 0.4 m, and NBT's first action, the top probe, comes down on
# the footprint's centre from there; its highest point is taken for the height (the grid
# then ends 3 cm above it). The random and uniform baselines keep the preset height. The
# executor's collision envelope still uses the object's true box (see the README's limits)
# (actor-drake evaluate --scenario THIS --out DIR).
evaluation:
  explore:
    grid_above_box_m: null
    planner:
      height_from_probe: true
