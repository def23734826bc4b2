"""An effector with honest contact physics: a dynamic body driven through a kinematic control body.

The control body moves at the commanded velocity; a pivot joint and a gear joint with ``max_bias = 0`` and finite
forces make the effector follow that velocity as long as nothing resists. Walls, hole sides and handles push back
through ordinary contacts, so the effector never tunnels, unlike a body whose velocity is written directly or a
kinematic effector (which static shapes cannot stop). The effector's centre of gravity is its tip, so the drive turns
it about the tip without pulling on the pivot.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import pymunk

from peril_envs.pymunk_fast import BodyAccess, shape_bounds


class DrivenEffector:
    """A dynamic effector whose origin (the tip ``P``) is driven at commanded linear and angular velocities.

    The drive is limited in acceleration: its largest force is ``max_acceleration * mass`` and its largest torque
    ``max_angular_acceleration`` times the moment of inertia about the tip. Anything that resists more (a wall, a
    jammed peg) stops the effector.

    :param space: the pymunk space to add the bodies and joints to.
    :param position: initial tip position.
    :param angle: initial orientation (radians).
    :param make_shapes: builds the effector's shapes on the given body, in body coordinates (tip at the origin,
        tool pointing along +x).
    :param max_acceleration: largest linear acceleration of the drive (px/s^2).
    :param max_angular_acceleration: largest angular acceleration of the drive (rad/s^2).
    :param friction: friction coefficient of the effector's shapes.
    :param mass: total mass of the effector.
    """

    def __init__(
        self,
        space: pymunk.Space,
        position: tuple[float, float],
        angle: float,
        make_shapes: Callable[[pymunk.Body], Sequence[pymunk.Shape]],
        max_acceleration: float,
        max_angular_acceleration: float,
        friction: float = 0.2,
        mass: float = 1.0,
    ) -> None:
        self.control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.control.position = position
        self.control.angle = angle
        # the mass is spread over the shapes by area but the body's centre of gravity is the tip: the drive then turns
        # the effector about the tip with no force at the pivot, so a spin in free space never drags the tip along
        self.body = pymunk.Body(mass, 1.0)  # the moment is set below, from the shapes
        self.body.position = position
        self.body.angle = angle
        #: the effector's shapes, massless: the body carries the mass and moment
        self.shapes = list(make_shapes(self.body))
        outlines: list[list[tuple[float, float]]] = []
        for shape in self.shapes:
            if not isinstance(shape, pymunk.Poly):
                raise TypeError(f"make_shapes must build pymunk.Poly shapes, got {type(shape).__name__}")
            outlines.append([(float(v.x), float(v.y)) for v in shape.get_vertices()])
            shape.friction = friction
        #: distance from the tip to the farthest point of the effector
        self.reach = float(max(math.hypot(x, y) for outline in outlines for x, y in outline))
        areas = [shape.area for shape in self.shapes]
        total_area = sum(areas)
        inertia_about_tip = 0.0
        for area, outline in zip(areas, outlines):
            inertia_about_tip += pymunk.moment_for_poly(mass * area / total_area, outline)
        self.body.moment = inertia_about_tip
        space.add(self.control, self.body, *self.shapes)
        #: fast access to the body's state, and to the shapes' bounding boxes (as of the last physics step)
        self.access = BodyAccess(self.body)
        self.shape_bounds = [shape_bounds(shape) for shape in self.shapes]
        self._control = BodyAccess(self.control)
        pivot = pymunk.PivotJoint(self.control, self.body, (0.0, 0.0), (0.0, 0.0))
        pivot.max_bias = 0.0
        pivot.max_force = max_acceleration * self.body.mass
        gear = pymunk.GearJoint(self.control, self.body, 0.0, 1.0)
        gear.max_bias = 0.0
        gear.max_force = max_angular_acceleration * inertia_about_tip
        space.add(pivot, gear)

    def limit_speed(self, max_speed: float, max_spin: float) -> None:
        """Slow the effector down to at most ``max_speed`` at the tip and ``max_spin`` in rotation.

        The arm's speed limit: contacts can push the effector (a tool turned against a wall pivots on it and drags
        the tip), but never faster than this. Slowing down cannot make shapes overlap (the solver's overlap
        correction runs apart from the velocities).
        """
        vx, vy, spin = self.access.velocity()  # the velocity of the centre of gravity, which is the tip
        speed_squared = vx * vx + vy * vy
        if speed_squared > max_speed * max_speed or abs(spin) > max_spin:
            scale = min(1.0, max_speed / math.sqrt(speed_squared)) if speed_squared > 0.0 else 1.0
            self.access.set_velocity(vx * scale, vy * scale, min(max(spin, -max_spin), max_spin))

    def drive(self, vx: float, vy: float, omega: float, pose: tuple[float, float, float] | None = None) -> None:
        """Command the tip velocity ``(vx, vy)`` and the angular velocity ``omega`` until the next call.

        :param pose: the effector's current ``(x, y, angle)`` if the caller has it (read from the body otherwise).
        """
        x, y, angle = pose if pose is not None else self.access.state()[:3]
        control = self._control
        control.set_pose(x, y, angle)
        control.set_velocity(vx, vy, omega)
