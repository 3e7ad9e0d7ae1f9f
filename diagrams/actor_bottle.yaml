# The main job on the first test bottle: NBT exploration with 20 actions, ACTOR
# reconstruction and TIQF, the bottle turned by 30 degrees and off the origin.
#   actor-drake explore --scenario diagrams/actor_bottle.yaml --out out/bottle
#   actor-drake diagram --scenario diagrams/actor_bottle.yaml --out out/diagram.svg
world:
  object:
    name: bottle_1
    position_m: [0.02, -0.01, 0.0]
    rpy_deg: [0.0, 0.0, 30.0]
explore:
  actions: 20
  seed: 0
  planner: {strategy: nbt}
