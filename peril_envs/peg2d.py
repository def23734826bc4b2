"""Peg2D: insert a peg into a hole in a wall; the goal is the hole bottom."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pymunk

from peril_envs.planar_env import PlanarTaskEnv
from peril_envs.planar_family import Obstacles, PlanarFamily, box
from peril_envs.tasks import Task

#: region of the hole mouth ``E``, ``(x_min, x_max), (y_min, y_max)`` in pixels
MOUTH_REGION = ((975.0, 1025.0), (200.0, 520.0))
HOLE_WIDTH = 40.0
HOLE_DEPTH = 200.0
#: wall material behind the hole bottom
BACK_THICKNESS = 40.0
PEG_WIDTH = 32.0
PEG_LENGTH = 230.0
WALL_FRICTION = 0.2


class Peg2D(PlanarFamily):
    """A peg held by its back end must go down a hole (width 40 px, depth 200 px) that opens towards the robot."""

    name = "Peg2D"
    tool_length = PEG_LENGTH
    goal_name = "the hole bottom"

    alteration_distance = 60.0
    alteration_along_wall = True

    def sample_task(self, rng: np.random.Generator) -> Task:
        (x0, x1), (y0, y1) = MOUTH_REGION
        mouth_x, mouth_y = float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1))
        return Task(self.name, (mouth_x + HOLE_DEPTH, mouth_y))

    def goal_region(self) -> tuple[tuple[float, float], tuple[float, float]]:
        return ((MOUTH_REGION[0][0] + HOLE_DEPTH, MOUTH_REGION[0][1] + HOLE_DEPTH), MOUTH_REGION[1])

    def entry_point(self, task: Task) -> tuple[float, float]:
        return task.goal[0] - HOLE_DEPTH, task.goal[1]

    def effector_shapes(self, body: pymunk.Body) -> Sequence[pymunk.Shape]:
        return [box(body, -PEG_LENGTH, -PEG_WIDTH / 2, 0.0, PEG_WIDTH / 2)]

    def build_obstacles(self, space: pymunk.Space, task: Task) -> Obstacles:
        mouth_x, y = self.entry_point(task)
        back_x, half = task.goal[0] + BACK_THICKNESS, HOLE_WIDTH / 2
        static = space.static_body
        shapes = [
            box(static, mouth_x, y + half, back_x, 800.0),  # above the hole
            box(static, mouth_x, -80.0, back_x, y - half),  # below the hole
            box(static, task.goal[0], y - half, back_x, y + half),  # the hole bottom
        ]
        for shape in shapes:
            shape.friction = WALL_FRICTION
        space.add(*shapes)
        return Obstacles(shapes)


class Peg2DEnv(PlanarTaskEnv):
    """``Peg2D-v0``; spaces, rewards and options as :class:`peril_envs.planar_env.PlanarTaskEnv`."""

    def __init__(
        self, render_mode: str | None = None, render_size: tuple[int, int] = (640, 360), terminate_on_success: bool = False
    ) -> None:
        super().__init__(Peg2D(), render_mode, render_size, terminate_on_success)
