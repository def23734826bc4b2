"""Geometry of the planar workspace shared by the 2D families: domain, robot base, the 3-link arm.

The arm is cosmetic: it is drawn from the effector pose by inverse kinematics. Its reach limits the poses the
effector may be commanded to: :func:`clamp_to_workspace` limits the tip position at a given orientation and
:func:`turn_room` the orientation at a given tip position.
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
#: margin kept between the commanded tip and the domain border; it holds the drive's overshoot when it brakes at a
#: workspace limit (pixels)
BORDER = 25.0
#: margin kept between the commanded wrist and the limits of the arm's reach; it holds the drive's overshoot when it
#: brakes at a reach limit (pixels)
REACH_MARGIN = 35.0
#: the commanded wrist (end of the second link) stays between these distances of the base
WRIST_REACH = LINKS[0] + LINKS[1] - REACH_MARGIN
WRIST_INNER = abs(LINKS[0] - LINKS[1]) + REACH_MARGIN
_TOLERANCE = 1e-6
_TAU = 2.0 * math.pi


def _wrist_offset(x: float, y: float, angle: float, tool_length: float) -> tuple[float, float]:
    back = tool_length + LINKS[2]
    return x - back * math.cos(angle) - BASE[0], y - back * math.sin(angle) - BASE[1]


def is_reachable(x: float, y: float, angle: float, tool_length: float, slack: float = 0.0) -> bool:
    """Whether the arm can hold the tool tip at ``(x, y)`` with orientation ``angle``, inside the domain less the
    border; ``slack`` (pixels) widens every limit (the border, the wrist's reach and its inner limit)."""
    edge = BORDER - slack - _TOLERANCE
    if x < edge or y < edge or x > DOMAIN[0] - edge or y > DOMAIN[1] - edge:
        return False
    back = tool_length + LINKS[2]
    wx, wy = x - back * math.cos(angle) - BASE[0], y - back * math.sin(angle) - BASE[1]
    wrist = math.sqrt(wx * wx + wy * wy)
    return WRIST_INNER - slack - _TOLERANCE <= wrist <= WRIST_REACH + slack + _TOLERANCE


def clamp_to_workspace(x: float, y: float, angle: float, tool_length: float) -> tuple[float, float]:
    """Move a target tip position ``(x, y)`` at orientation ``angle`` to a nearby pose the arm can hold.

    The hand holds the tool at ``tool_length`` behind its tip and the wrist is ``LINKS[2]`` behind the hand. At a
    fixed orientation the tips the arm can hold form a ring (wrist between :data:`WRIST_INNER` and
    :data:`WRIST_REACH` of the base), to be intersected with the domain less :data:`BORDER`; the target is projected
    on each in turn until it lies in both (a reachable target is returned as it is).

    :return: the clamped tip position.
    """
    for _ in range(64):
        if is_reachable(x, y, angle, tool_length):
            break
        wx, wy = _wrist_offset(x, y, angle, tool_length)
        dist = math.hypot(wx, wy)
        if dist > WRIST_REACH or dist < WRIST_INNER:
            if dist < 1e-9:
                wx, wy, dist = 1.0, 0.0, 1.0
            shift = min(max(dist, WRIST_INNER), WRIST_REACH) / dist - 1.0
            x, y = x + wx * shift, y + wy * shift
        x = min(max(x, BORDER), DOMAIN[0] - BORDER)
        y = min(max(y, BORDER), DOMAIN[1] - BORDER)
    return x, y


def turn_room(x: float, y: float, angle: float, tool_length: float) -> tuple[float, float]:
    """How far the tool may turn from ``angle`` with its tip at ``(x, y)`` while the wrist stays within reach.

    With the tip fixed, the wrist distance ``|w|`` to the base depends on the orientation only through
    ``cos(angle - phi)`` (``phi`` the direction of the tip from the base): ``|w|^2 = r^2 + b^2 - 2 b r cos(angle - phi)``
    with ``r`` the tip's distance to the base and ``b`` the tool plus the last link. The orientations the arm can
    hold are one or two arcs, found in closed form.

    :return: ``(low, high)``: the arc holding ``angle`` is ``[angle + low, angle + high]`` (``low <= 0 <= high``,
        infinite when every orientation is reachable); when ``angle`` is not reachable, the nearest arc (both of the
        same sign); ``(0, 0)`` when no orientation is reachable there.
    """
    dx, dy = x - BASE[0], y - BASE[1]
    r = math.hypot(dx, dy)
    b = tool_length + LINKS[2]
    if r < 1e-9:
        return (-math.inf, math.inf) if WRIST_INNER <= b <= WRIST_REACH else (0.0, 0.0)
    c_out = (r * r + b * b - WRIST_REACH * WRIST_REACH) / (2.0 * b * r)
    c_in = (r * r + b * b - WRIST_INNER * WRIST_INNER) / (2.0 * b * r)
    if c_out >= 1.0 or c_in <= -1.0:
        return 0.0, 0.0
    outer = math.pi if c_out <= -1.0 else math.acos(c_out)  # |angle - phi| <= outer: the wrist within WRIST_REACH
    relative = angle - math.atan2(dy, dx)
    if c_in >= 1.0:  # the inner limit binds nowhere: one arc around phi
        if outer == math.pi:
            return -math.inf, math.inf
        here = (relative + math.pi) % _TAU - math.pi
        return -outer - here, outer - here
    inner = math.acos(c_in)  # |angle - phi| >= inner: the wrist beyond WRIST_INNER
    if outer == math.pi:  # one arc around the far side, phi + pi
        here = relative % _TAU
        return inner - here, _TAU - inner - here
    best = (0.0, 0.0)
    best_gap = math.inf
    for low, high in ((inner, outer), (-outer, -inner)):
        centre = 0.5 * (low + high)
        here = centre + (relative - centre + math.pi) % _TAU - math.pi
        gap = max(low - here, here - high, 0.0)
        if gap < best_gap:
            best, best_gap = (low - here, high - here), gap
    return best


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
