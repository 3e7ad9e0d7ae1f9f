"""Scripted commands: drive the rig (or hold the UR5) and the fingers through keyframes.

This is what ``actor-drake simulate`` uses; the action executor drives the same
``desired_state`` ports with its own motion.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from actor_drake.world.builder import World
from actor_drake.world.scenario import Keyframe, start_keyframes


def _state_source(builder, times: np.ndarray, positions: np.ndarray, name: str):
    """A source of ``[q, v]``: positions linear between keyframes, v their slope."""
    if len(times) == 1:  # hold
        source = ConstantVectorSource(np.concatenate([positions[:, 0], np.zeros(len(positions))]))
    else:
        source = TrajectorySource(PiecewisePolynomial.FirstOrderHold(times, positions),
                                  output_derivative_order=1, zero_derivatives_beyond_limits=True)
    source.set_name(name)
    return builder.AddSystem(source)


def add_keyframe_commands(builder, world: World, keyframes: list[Keyframe]):
    """Connect sources for the robot's and the gripper's desired states."""
    if not keyframes:  # hold the home pose the world starts in
        keyframes = start_keyframes(world.scenario)
    times = np.array([k.time_s for k in keyframes], float)
    opening = np.array([k.opening_m for k in keyframes], float)
    fingers = _state_source(builder, times, np.vstack([opening / 2.0, opening / 2.0]), "finger_commands")
    builder.Connect(fingers.get_output_port(), world.gripper_desired_state_port())
    if world.scenario.robot == "rig":
        pose = np.array([[*k.position_m, k.yaw_rad] for k in keyframes], float).T
        robot = _state_source(builder, times, pose, "rig_commands")
    else:
        q0 = world.plant.GetDefaultPositions(world.robot)
        robot = _state_source(builder, np.zeros(1), np.asarray(q0, float)[:, None], "ur5_hold")
    builder.Connect(robot.get_output_port(), world.robot_desired_state_port())
    return robot, fingers
