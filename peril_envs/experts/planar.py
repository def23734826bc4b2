"""Scripted experts of the 2D families: stateless controllers that read the task (privileged) and the observation.

Insertion families (Peg2D, Stick2D, Key2D) share one plan: align the tool with the axis of the hole, extrusion or
slot (+x) at a point in front of the entry, go in to the goal, and for Key2D turn the handle to ``alpha``.
"""

from __future__ import annotations

import math

import numpy as np

from peril_envs.key2d import HANDLE_RADIUS
from peril_envs.peg2d import HOLE_DEPTH
from peril_envs.planar_arm import BASE, DOMAIN
from peril_envs.planar_env import CONTROL_DT, MAX_ANGULAR_SPEED, MAX_SPEED
from peril_envs.stick2d import EXTRUSION_LENGTH
from peril_envs.tasks import Task

#: how far in front of the entry the tool lines up (pixels)
STANDOFF = 25.0
#: fraction of the remaining error the controller asks to remove in one control step
GAIN = 0.6
#: the tool goes in only when this well aligned: lateral offset (pixels) and angle (radians)
LATERAL_TOLERANCE = 3.0
ANGLE_TOLERANCE = 0.04
#: how far the tip reaches into the entry before the plan counts it as inside (pixels)
INSIDE_MARGIN = 8.0

_ENTRY_DEPTH = {"Peg2D": HOLE_DEPTH, "Stick2D": EXTRUSION_LENGTH, "Key2D": HANDLE_RADIUS}


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def tip_pose(obs: np.ndarray) -> tuple[float, float, float]:
    """``(x, y, theta)`` of the tip from a 2D observation."""
    return (
        float(obs[0]) * DOMAIN[0] + BASE[0],
        float(obs[1]) * DOMAIN[1] + BASE[1],
        math.atan2(float(obs[3]), float(obs[2])),
    )


def _command(
    x: float, y: float, theta: float, target: tuple[float, float], target_angle: float, lateral_first: bool = False
) -> np.ndarray:
    """Action moving the tip towards ``target`` and turning it towards ``target_angle`` (saturated, in [-1, 1]).

    With ``lateral_first`` the y correction gets the speed it needs and x the rest (lining up before going in).
    """
    vx = GAIN * (target[0] - x) / CONTROL_DT
    vy = GAIN * (target[1] - y) / CONTROL_DT
    if lateral_first:
        vy = min(max(vy, -MAX_SPEED), MAX_SPEED)
        room = math.sqrt(MAX_SPEED**2 - vy**2)
        vx = min(max(vx, -room), room)
    speed = math.hypot(vx, vy)
    if speed > MAX_SPEED:
        vx, vy = vx * MAX_SPEED / speed, vy * MAX_SPEED / speed
    omega = GAIN * _wrap(target_angle - theta) / CONTROL_DT
    w = min(max(omega / MAX_ANGULAR_SPEED, -1.0), 1.0)
    return np.array([vx / MAX_SPEED, vy / MAX_SPEED, w], dtype=np.float32)


def reach2d_action(task: Task, obs: np.ndarray) -> np.ndarray:
    """Straight to the goal, turning the gripper towards +x so that the arm can hold it there."""
    x, y, theta = tip_pose(obs)
    return _command(x, y, theta, (task.goal[0], task.goal[1]), 0.0)


def insertion_action(task: Task, obs: np.ndarray, handle_angle: float = 0.0) -> np.ndarray:
    """Peg2D, Stick2D and Key2D: line up in front of the entry, go in to the goal, turn the Key2D handle.

    :param handle_angle: the Key2D handle's angle (privileged; the key turns in its slot with some play).
    """
    x, y, theta = tip_pose(obs)
    gx, gy = task.goal
    entry_x = gx - _ENTRY_DEPTH[task.family]
    if x > entry_x + INSIDE_MARGIN:  # in: go on to the goal, and turn the handle once there
        if task.family == "Key2D" and math.hypot(gx - x, gy - y) < 4.0:
            return _command(x, y, theta, (gx, gy), theta + task.alpha - handle_angle)
        return _command(x, y, theta, (gx, gy), 0.0, lateral_first=True)
    lined_up = abs(y - gy) < LATERAL_TOLERANCE and abs(_wrap(theta)) < ANGLE_TOLERANCE
    if x > entry_x - INSIDE_MARGIN and not lined_up:  # at the entry but not lined up: back off
        return _command(x, y, theta, (entry_x - 2.0 * STANDOFF, gy), 0.0, lateral_first=True)
    if lined_up and x > entry_x - 2.0 * STANDOFF:
        return _command(x, y, theta, (gx, gy), 0.0, lateral_first=True)
    return _command(x, y, theta, (entry_x - STANDOFF, gy), 0.0)
