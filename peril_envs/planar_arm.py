"""Geometry of the planar workspace shared by the 2D families: domain, robot base, the 3-link arm.

The arm is cosmetic: it is drawn from the effector pose by inverse kinematics. Its reach limits the poses the
effector may be commanded to (:func:`clamp_to_workspace`).
"""

from __future__ import annotations

import math

import numpy as np

#: size of the domain in pixels (the observation is normalised by it), y up
DOMAIN = (1280.0, 720.0)
#: position of the robot base
BASE = (200.0, 360.0)
#: lengths of the three links, base to hand
LINKS = (375.0, 385.0, 275.0)
#: margin kept between the effector tip and the domain border
BORDER = 5.0
#: the wrist (end of the second link) stays within this distance of the base
WRIST_REACH = LINKS[0] + LINKS[1] - 2.0


def clamp_to_workspace(x: float, y: float, angle: float, tool_length: float) -> tuple[float, float]:
    """Move a target tip position ``(x, y)`` at orientation ``angle`` to the nearest pose the arm can hold.

    The hand holds the tool at ``tool_length`` behind its tip; the wrist is ``LINKS[2]`` behind the hand. The wrist
    is kept within :data:`WRIST_REACH` of the base, and the tip inside the domain less :data:`BORDER`.

    :return: the clamped tip position.
    """
    back = tool_length + LINKS[2]
    wx = x - back * math.cos(angle) - BASE[0]
    wy = y - back * math.sin(angle) - BASE[1]
    dist = math.hypot(wx, wy)
    if dist > WRIST_REACH:
        shrink = WRIST_REACH / dist - 1.0
        x += wx * shrink
        y += wy * shrink
    x = min(max(x, BORDER), DOMAIN[0] - BORDER)
    y = min(max(y, BORDER), DOMAIN[1] - BORDER)
    return x, y


def is_reachable(x: float, y: float, angle: float, tool_length: float) -> bool:
    """Whether the arm can hold the tool tip at ``(x, y)`` with orientation ``angle``."""
    cx, cy = clamp_to_workspace(x, y, angle, tool_length)
    return abs(cx - x) < 1e-9 and abs(cy - y) < 1e-9


def arm_joints(x: float, y: float, angle: float, tool_length: float) -> np.ndarray:
    """Joint positions ``[base, elbow, wrist, hand]`` (shape ``(4, 2)``) of the arm holding the tool tip at ``(x, y)``.

    Two-link inverse kinematics from the base to the wrist (elbow up); the last link points along ``angle``.
    """
    c, s = math.cos(angle), math.sin(angle)
    hand = (x - tool_length * c, y - tool_length * s)
    wrist = (hand[0] - LINKS[2] * c, hand[1] - LINKS[2] * s)
    dx, dy = wrist[0] - BASE[0], wrist[1] - BASE[1]
    dist = min(max(math.hypot(dx, dy), abs(LINKS[0] - LINKS[1]) + 1e-6), LINKS[0] + LINKS[1] - 1e-6)
    cos_elbow = (LINKS[0] ** 2 + dist**2 - LINKS[1] ** 2) / (2.0 * LINKS[0] * dist)
    shoulder = math.atan2(dy, dx) + math.acos(min(max(cos_elbow, -1.0), 1.0))
    elbow = (BASE[0] + LINKS[0] * math.cos(shoulder), BASE[1] + LINKS[0] * math.sin(shoulder))
    return np.array([BASE, elbow, wrist, hand], dtype=np.float64)
