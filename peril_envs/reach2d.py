"""Reach2D: reach a hidden goal in free space."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pymunk

from peril_envs.planar_env import PlanarTaskEnv
from peril_envs.planar_family import PlanarFamily, box
from peril_envs.tasks import Task

#: region of the goals, ``(x_min, x_max), (y_min, y_max)`` in pixels
GOAL_REGION = ((800.0, 1100.0), (200.0, 520.0))


class Reach2D(PlanarFamily):
    """A gripper must reach a goal that it does not observe."""

    name = "Reach2D"
    tool_length = 30.0
    start_distance = (250.0, 500.0)
    start_cone = math.pi
    start_angle = math.pi
    goal_name = "the goal"

    alteration_distance = 60.0
    alteration_along_wall = False

    def sample_task(self, rng: np.random.Generator) -> Task:
        (x0, x1), (y0, y1) = GOAL_REGION
        return Task(self.name, (float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1))))

    def goal_region(self) -> tuple[tuple[float, float], tuple[float, float]]:
        return GOAL_REGION

    def entry_point(self, task: Task) -> tuple[float, float]:
        return task.goal[0], task.goal[1]

    def effector_shapes(self, body: pymunk.Body) -> Sequence[pymunk.Shape]:
        # a palm and two fingers, open towards +x; the tip is between the finger ends
        return [box(body, -30.0, -16.0, -22.0, 16.0), box(body, -22.0, 10.0, 0.0, 16.0), box(body, -22.0, -16.0, 0.0, -10.0)]


class Reach2DEnv(PlanarTaskEnv):
    """``Reach2D-v0``; spaces, rewards and options as :class:`peril_envs.planar_env.PlanarTaskEnv`."""

    def __init__(
        self, render_mode: str | None = None, render_size: tuple[int, int] = (640, 360), terminate_on_success: bool = False
    ) -> None:
        super().__init__(Reach2D(), render_mode, render_size, terminate_on_success)
