"""The fast chipmunk paths of :mod:`peril_envs.pymunk_fast` read and write what pymunk's public API does."""

from __future__ import annotations

import math

import pymunk
import pytest

from peril_envs.pymunk_fast import BodyAccess, shape_bounds, space_stepper


def _world() -> tuple[pymunk.Space, pymunk.Body, pymunk.Shape]:
    space = pymunk.Space()
    space.damping = 0.9
    body = pymunk.Body(2.0, 50.0)
    body.position = (10.0, -4.0)
    body.angle = 0.3
    body.velocity = (5.0, 7.0)
    body.angular_velocity = -1.5
    shape = pymunk.Poly.create_box(body, (30.0, 8.0))
    wall = pymunk.Segment(space.static_body, (0.0, -20.0), (60.0, -20.0), 2.0)
    space.add(body, shape, wall)
    return space, body, shape


def test_state_and_velocity_match_the_properties() -> None:
    _, body, _ = _world()
    access = BodyAccess(body)
    x, y, angle, vx, vy, spin = access.state()
    assert (x, y) == tuple(body.position) and angle == body.angle
    assert (vx, vy) == tuple(body.velocity) and spin == body.angular_velocity
    assert access.velocity() == (vx, vy, spin)
    assert all(isinstance(v, float) for v in access.state())


def test_writes_match_the_properties() -> None:
    _, body, _ = _world()
    access = BodyAccess(body)
    access.set_velocity(-3.0, 4.5, 0.25)
    assert tuple(body.velocity) == (-3.0, 4.5) and body.angular_velocity == 0.25
    control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    BodyAccess(control).set_pose(12.0, 13.0, -0.7)
    assert tuple(control.position) == (12.0, 13.0) and control.angle == -0.7


def test_stepper_steps_like_space_step() -> None:
    fast_space, fast_body, fast_shape = _world()
    slow_space, slow_body, slow_shape = _world()
    step = space_stepper(fast_space)
    for _ in range(50):
        step(0.02)
        slow_space.step(0.02)
    assert tuple(fast_body.position) == tuple(slow_body.position)
    assert fast_body.angle == slow_body.angle and math.isfinite(fast_body.angle)
    assert tuple(fast_body.position) != (10.0, -4.0)  # it moved
    bounds = shape_bounds(fast_shape)()
    bb = slow_shape.bb
    assert bounds == pytest.approx((bb.left, bb.bottom, bb.right, bb.top))
