"""Fast paths into chipmunk for the step loop of the 2D environments.

pymunk's properties and ``Space.step`` wrap each chipmunk call in Python (about 0.5 us each: a ``Vec2d`` built, the
space's pending additions and callbacks checked); a control step makes a few dozen of them. These helpers call the
same chipmunk functions through pymunk's own cffi library (about 0.1 us), and fall back to pymunk's public API when
that library is not there. ``Space.step``'s extras are not needed by the envs: they add and remove nothing during a
step and set no collision callbacks.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pymunk

try:  # pymunk 7 keeps its cffi library here
    from pymunk._chipmunk import lib as _chipmunk_lib
except ImportError:  # pragma: no cover - other pymunk layouts take the public API
    _chipmunk_lib = None
_lib: Any = _chipmunk_lib


def space_stepper(space: pymunk.Space) -> Callable[[float], None]:
    """A function that steps ``space`` by its argument (seconds), as ``space.step``."""
    if _lib is None or not hasattr(space, "_space"):  # pragma: no cover
        return space.step
    pointer, step = space._space, _lib.cpSpaceStep

    def step_space(dt: float) -> None:
        step(pointer, dt)

    return step_space


class BodyAccess:
    """Reads and writes the state of one body (its origin and velocities) without pymunk's property overhead."""

    __slots__ = ("_body", "_pointer")

    def __init__(self, body: pymunk.Body) -> None:
        self._body = body
        self._pointer = getattr(body, "_body", None) if _lib is not None else None

    def state(self) -> tuple[float, float, float, float, float, float]:
        """``(x, y, angle, vx, vy, angular_velocity)``: the position is the body's origin, the velocity its centre of
        gravity's."""
        pointer = self._pointer
        if pointer is None:  # pragma: no cover
            body = self._body
            x, y = body.position
            vx, vy = body.velocity
            return float(x), float(y), float(body.angle), float(vx), float(vy), float(body.angular_velocity)
        position, velocity = _lib.cpBodyGetPosition(pointer), _lib.cpBodyGetVelocity(pointer)
        return (
            position.x,
            position.y,
            _lib.cpBodyGetAngle(pointer),
            velocity.x,
            velocity.y,
            _lib.cpBodyGetAngularVelocity(pointer),
        )

    def velocity(self) -> tuple[float, float, float]:
        """``(vx, vy, angular_velocity)`` of the centre of gravity."""
        pointer = self._pointer
        if pointer is None:  # pragma: no cover
            vx, vy = self._body.velocity
            return float(vx), float(vy), float(self._body.angular_velocity)
        velocity = _lib.cpBodyGetVelocity(pointer)
        return velocity.x, velocity.y, _lib.cpBodyGetAngularVelocity(pointer)

    def set_velocity(self, vx: float, vy: float, angular_velocity: float) -> None:
        """Set the velocity of the centre of gravity and the angular velocity."""
        pointer = self._pointer
        if pointer is None:  # pragma: no cover
            self._body.velocity = vx, vy
            self._body.angular_velocity = angular_velocity
            return
        _lib.cpBodySetVelocity(pointer, (vx, vy))
        _lib.cpBodySetAngularVelocity(pointer, angular_velocity)

    def set_pose(self, x: float, y: float, angle: float) -> None:
        """Move a body whose centre of gravity is its origin (a kinematic control body) to ``(x, y, angle)``."""
        pointer = self._pointer
        if pointer is None:  # pragma: no cover
            self._body.angle = angle
            self._body.position = x, y
            return
        _lib.cpBodySetAngle(pointer, angle)
        _lib.cpBodySetPosition(pointer, (x, y))


def shape_bounds(shape: pymunk.Shape) -> Callable[[], tuple[float, float, float, float]]:
    """A function returning ``(left, bottom, right, top)`` of ``shape``'s bounding box as of the last physics step."""
    pointer = getattr(shape, "_shape", None) if _lib is not None else None
    if pointer is None:  # pragma: no cover

        def public_bounds() -> tuple[float, float, float, float]:
            bb = shape.bb
            return bb.left, bb.bottom, bb.right, bb.top

        return public_bounds
    get = _lib.cpShapeGetBB

    def bounds() -> tuple[float, float, float, float]:
        bb = get(pointer)
        return bb.l, bb.b, bb.r, bb.t

    return bounds
