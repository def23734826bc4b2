"""What a 2D task family is made of: its task distribution, its geometry, its effector, its success test.

:class:`PlanarFamily` is the one thing that differs between Reach2D, Peg2D, Stick2D and Key2D;
:class:`peril_envs.planar_env.PlanarTaskEnv` runs any of them.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pymunk

from peril_envs.tasks import Task

#: distance unit of the dense reward: ``reward = -|G - P| / REWARD_DISTANCE_UNIT`` (pixels)
REWARD_DISTANCE_UNIT = 100.0
#: the tip is at the goal when closer than this (pixels)
SUCCESS_RADIUS = 10.0


def box(body: pymunk.Body, x0: float, y0: float, x1: float, y1: float) -> pymunk.Poly:
    """An axis-aligned box ``[x0, x1] x [y0, y1]`` on ``body`` (body coordinates)."""
    return pymunk.Poly(body, [(x0, y0), (x1, y0), (x1, y1), (x0, y1)])


@dataclass
class Obstacles:
    """The shapes of a family's world that the effector must not penetrate.

    :param shapes: static shapes and the shapes of ``handle``.
    :param handle: the hinged handle of Key2D, ``None`` elsewhere.
    :param holding: the motor that holds ``handle`` still (its ``max_force`` is the torque it resists).
    :param locked: whether ``handle`` is locked (Key2D's lock).
    """

    shapes: Sequence[pymunk.Shape] = field(default_factory=list)
    handle: pymunk.Body | None = None
    holding: pymunk.SimpleMotor | None = None
    locked: bool = False

    def bounds(self) -> np.ndarray:
        """Boxes ``[left, bottom, right, top]`` (shape ``(n, 4)``) that hold the obstacles wherever they can be.

        A static shape's box is its bounding box; the handle turns about its hinge (its body's position), so its
        shapes are bounded by the circle they sweep.
        """
        boxes = []
        for shape in self.shapes:
            body = shape.body
            if body is not None and body.body_type != pymunk.Body.STATIC and isinstance(shape, pymunk.Poly):
                radius = max(v.length for v in shape.get_vertices())
                x, y = body.position
                boxes.append((x - radius, y - radius, x + radius, y + radius))
            else:
                bb = shape.cache_bb()
                boxes.append((bb.left, bb.bottom, bb.right, bb.top))
        return np.array(boxes, dtype=np.float64).reshape(-1, 4)


def check_bound(field_name: str, value: float, low: float, high: float) -> None:
    """Raise a ``ValueError`` naming ``field_name`` unless ``low <= value <= high`` (to within float rounding).

    :param field_name: the field, as the message names it.
    :param value: its value.
    :param low: the lower bound.
    :param high: the upper bound.
    """
    slack = 1e-9 * max(abs(low), abs(high), 1.0)
    if not low - slack <= value <= high + slack:
        raise ValueError(f"{field_name} must be in [{low:g}, {high:g}] (the family's task distribution), got {value!r}")


class PlanarFamily(ABC):
    """A 2D task family.

    Class attributes describe the initial distribution of Table 2: the tip starts at a distance in
    ``start_distance`` of the entry point ``E``, in a direction within ``start_cone`` of ``start_direction``, with
    ``|theta_0| < start_angle``.
    """

    name: str = ""
    #: distance from the tool tip back to where the hand holds it (pixels)
    tool_length: float = 0.0
    start_distance: tuple[float, float] = (100.0, 250.0)
    start_direction: float = math.pi
    start_cone: float = math.pi / 3
    start_angle: float = math.pi / 4
    #: friction coefficient of the effector's shapes
    effector_friction: float = 0.2
    #: the move of the ``altered`` meta-test condition (:meth:`altered_task`): the goal's displacement (pixels), along
    #: the wall (``y``, either way) or in any direction
    alteration_distance: float = 0.0
    alteration_along_wall: bool = True
    #: the consecutive control steps :meth:`is_success` must hold for the task to be done (``info["is_success"]``):
    #: 1 where a goal reached is the task done, more where a goal can be passed through on the way past it
    success_hold_steps: int = 1

    #: what the goal ``G`` of a task of the family is, for messages
    goal_name: str = "the goal"

    @abstractmethod
    def sample_task(self, rng: np.random.Generator) -> Task:
        """Draw a task from the family's distribution."""

    @abstractmethod
    def goal_region(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """The goals ``G`` of the family's distribution: ``((x_min, x_max), (y_min, y_max))`` in pixels."""

    def check_task(self, task: Task) -> None:
        """Check that ``task`` lies in the family's task distribution (outside it the start poses, the geometry or
        the expert may not exist).

        :param task: a task of the family.
        :raises ValueError: naming the field, its bounds and its value.
        """
        for axis, (name, (low, high)) in enumerate(zip("xy", self.goal_region())):
            check_bound(f"{self.name}: Task.goal[{axis}] ({name} of {self.goal_name}, px)", task.goal[axis], low, high)

    @abstractmethod
    def entry_point(self, task: Task) -> tuple[float, float]:
        """The point of interaction ``E`` (hole mouth, extrusion tip, slot entry; the goal for Reach2D)."""

    @abstractmethod
    def effector_shapes(self, body: pymunk.Body) -> Sequence[pymunk.Shape]:
        """The effector's shapes in body coordinates: tip at the origin, tool pointing along +x."""

    def in_distribution(self, task: Task) -> bool:
        """Whether ``task`` lies in the family's task distribution (:meth:`check_task` accepts it)."""
        try:
            self.check_task(task)
        except ValueError:
            return False
        return True

    def moved_task(self, task: Task, rng: np.random.Generator) -> Task:
        """``task`` with its goal moved by :attr:`alteration_distance`, along the wall or in a random direction."""
        if self.alteration_along_wall:
            dx, dy = 0.0, float(rng.choice([-1.0, 1.0])) * self.alteration_distance
        else:
            angle = float(rng.uniform(-math.pi, math.pi))
            dx, dy = self.alteration_distance * math.cos(angle), self.alteration_distance * math.sin(angle)
        return Task(task.family, (task.goal[0] + dx, task.goal[1] + dy), alpha=task.alpha)

    def altered_task(self, task: Task, rng: np.random.Generator, tries: int = 100) -> Task:
        """A task of the family moved from ``task`` (:meth:`moved_task`), drawn from ``rng`` until it lies in the
        family's distribution.

        :raises ValueError: when ``tries`` draws all leave it.
        """
        for _ in range(tries):
            moved = self.moved_task(task, rng)
            if self.in_distribution(moved):
                return moved
        raise ValueError(f"{self.name}: no move of {task} stays in the family's task distribution in {tries} draws")

    def build_obstacles(self, space: pymunk.Space, task: Task) -> Obstacles:
        """Add the task's geometry to ``space``; none by default."""
        return Obstacles()

    def prepare_step(self, obstacles: Obstacles, x: float, y: float) -> None:
        """Update the task's mechanism before a control step, the tip at ``(x, y)``; called when it has a handle.

        Nothing to do by default.
        """
        return None

    def dense_reward(self, distance: float, handle_angle: float, task: Task) -> float:
        """Dense reward of Table 4 given the tip-goal distance (pixels)."""
        return -distance / REWARD_DISTANCE_UNIT

    def is_success(self, distance: float, handle_angle: float, task: Task) -> bool:
        """Whether the task is solved."""
        return distance < SUCCESS_RADIUS
