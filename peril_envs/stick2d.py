"""Stick2D: slide a socket over an extrusion down to its base; the goal is the extrusion base."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pymunk

from peril_envs.planar_env import PlanarTaskEnv
from peril_envs.planar_family import Obstacles, PlanarFamily, box
from peril_envs.tasks import Task

#: region of the extrusion tip ``E``, ``(x_min, x_max), (y_min, y_max)`` in pixels
TIP_REGION = ((975.0, 1025.0), (200.0, 520.0))
GIRTH = 28.0
EXTRUSION_LENGTH = 150.0
WALL_THICKNESS = 40.0
#: the socket: inner width, depth of its cavity, thickness of its walls
SOCKET_GAP = 36.0
SOCKET_DEPTH = 170.0
SOCKET_WALL = 10.0
WALL_FRICTION = 0.2


class Stick2D(PlanarFamily):
    """A socket effector must slide over an extrusion (girth 28 px) that sticks out of a wall towards the robot."""

    name = "Stick2D"
    tool_length = SOCKET_DEPTH + SOCKET_WALL
    goal_name = "the extrusion base"

    alteration_distance = 40.0
    alteration_along_wall = True

    def sample_task(self, rng: np.random.Generator) -> Task:
        (x0, x1), (y0, y1) = TIP_REGION
        tip_x, tip_y = float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1))
        return Task(self.name, (tip_x + EXTRUSION_LENGTH, tip_y))

    def goal_region(self) -> tuple[tuple[float, float], tuple[float, float]]:
        return ((TIP_REGION[0][0] + EXTRUSION_LENGTH, TIP_REGION[0][1] + EXTRUSION_LENGTH), TIP_REGION[1])

    def entry_point(self, task: Task) -> tuple[float, float]:
        return task.goal[0] - EXTRUSION_LENGTH, task.goal[1]

    def effector_shapes(self, body: pymunk.Body) -> Sequence[pymunk.Shape]:
        inner, outer, back = SOCKET_GAP / 2, SOCKET_GAP / 2 + SOCKET_WALL, -SOCKET_DEPTH
        return [
            box(body, back, inner, 0.0, outer),  # upper wall of the socket; its mouth (the tip P) is at the origin
            box(body, back, -outer, 0.0, -inner),  # lower wall
            box(body, back - SOCKET_WALL, -outer, back, outer),  # bottom of the socket
        ]

    def build_obstacles(self, space: pymunk.Space, task: Task) -> Obstacles:
        tip_x, y = self.entry_point(task)
        base_x = task.goal[0]
        static = space.static_body
        shapes = [
            box(static, base_x, -80.0, base_x + WALL_THICKNESS, 800.0),  # the wall
            box(static, tip_x, y - GIRTH / 2, base_x, y + GIRTH / 2),  # the extrusion
        ]
        for shape in shapes:
            shape.friction = WALL_FRICTION
        space.add(*shapes)
        return Obstacles(shapes)


class Stick2DEnv(PlanarTaskEnv):
    """``Stick2D-v0``; spaces, rewards and options as :class:`peril_envs.planar_env.PlanarTaskEnv`."""

    def __init__(
        self, render_mode: str | None = None, render_size: tuple[int, int] = (640, 360), terminate_on_success: bool = False
    ) -> None:
        super().__init__(Stick2D(), render_mode, render_size, terminate_on_success)
