# evaluate with the planner not told the object's height but finding it by touch: the grid
# starts at the paper's preset 0.4 m, and NBT's first two actions, the top probes, come down
# from there on the footprint's centre and on the middle of its longer edge (a vessel's rim,
# which the centre probe passes inside); their highest point is taken for the height (the
# grid then ends 3 cm above it). The settings were chosen on the held-out families
# (benchmarks/ablate_nbt.py). The random and uniform baselines keep the preset height; the
# executor's collision envelope still uses the object's true box (see the README's limits)
# (actor-drake evaluate --scenario THIS --out DIR).
evaluation:
  explore:
    grid_above_box_m: null
    planner:
      height_from_probe: true
      edge_probe: true
