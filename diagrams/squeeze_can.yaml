# Close the gripper on the test-object can, its inner pads at mid-height, then lift it.
robot: rig
object:
  name: can
gripper:
  max_grip_force_n: 2.0
keyframes:
  - {time_s: 0.0, position_m: [0.0, 0.0, 0.275], opening_m: 0.14}
  - {time_s: 0.5, position_m: [0.0, 0.0, 0.275], opening_m: 0.0}
  - {time_s: 0.7, position_m: [0.0, 0.0, 0.275], opening_m: 0.0}
  - {time_s: 1.0, position_m: [0.0, 0.0, 0.305], opening_m: 0.0}
