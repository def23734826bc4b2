"""Key2D: insert a key into the slot of a hinged handle, then turn the handle to the task's angle ``alpha``."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pymunk

from peril_envs.planar_env import PlanarTaskEnv
from peril_envs.planar_family import REWARD_DISTANCE_UNIT, SUCCESS_RADIUS, Obstacles, PlanarFamily, box, check_bound
from peril_envs.tasks import Task

#: region of the slot entry ``E``, ``(x_min, x_max), (y_min, y_max)`` in pixels
ENTRY_REGION = ((975.0, 1025.0), (200.0, 520.0))
#: the handle: a disc on a hinge at its centre, with a slot from its rim to the hinge
HANDLE_RADIUS = 60.0
SLOT_WIDTH = 28.0
HANDLE_MASS = 1.0
#: consecutive control steps the handle must stay within alpha's tolerance for the lock to count as opened
HOLD_STEPS = 5
#: torque that holds the unlocked handle still (a detent), below what the inserted key can apply
HANDLE_HOLDING_TORQUE = 2.0e4
#: the lock: the handle turns only while the key's tip is in the slot and at most this far from the hinge (pixels,
#: half the slot's depth); otherwise nothing can turn it
UNLOCK_DEPTH = HANDLE_RADIUS / 2
#: the locked handle is this much heavier (mass and moment), so that contacts cannot make it creep
LOCKED_MASS_FACTOR = 1.0e6
KEY_WIDTH = 24.0
KEY_LENGTH = 150.0
#: handle angles of the tasks: ``alpha = +-U(ALPHA_RANGE)`` (radians)
ALPHA_RANGE = (0.2, math.pi / 4)
#: the handle is at ``alpha`` when closer than this (radians)
ANGLE_TOLERANCE = 0.05
ANGLE_REWARD_WEIGHT = 0.5


def handle_shapes(body: pymunk.Body, segments: int = 12) -> list[pymunk.Poly]:
    """The handle in body coordinates (hinge at the origin): a disc less a slot along -x, as three convex parts."""
    r, half = HANDLE_RADIUS, SLOT_WIDTH / 2
    right = [(r * math.cos(a), r * math.sin(a)) for a in np.linspace(-math.pi / 2, math.pi / 2, segments + 1)]
    edge = math.pi - math.asin(half / r)
    arc = [(r * math.cos(a), r * math.sin(a)) for a in np.linspace(math.pi / 2, edge, segments // 2 + 1)]
    upper = [(0.0, half), *arc]
    lower = [(x, -y) for x, y in upper]
    return [pymunk.Poly(body, right), pymunk.Poly(body, upper), pymunk.Poly(body, lower)]


def _set_handle_mass(shapes: Sequence[pymunk.Shape], mass: float) -> None:
    total_area = sum(shape.area for shape in shapes)
    for shape in shapes:
        shape.mass = mass * shape.area / total_area


class Key2D(PlanarFamily):
    """A key must go into the slot of a hinged handle and turn it to ``alpha``; the goal ``G`` is the hinge.

    The handle is a real hinged body with a lock, as a pin-tumbler lock: it cannot turn at all unless the key's tip
    is in the slot, within :data:`UNLOCK_DEPTH` of the hinge (checked before every control step). Unlocked, a
    holding torque keeps it still until the inserted key turns it. So a key pressed or levered against the rim or
    the slot's mouth never turns it, and neither the success test nor the reward's angle term can be met that way.
    """

    name = "Key2D"
    tool_length = KEY_LENGTH
    effector_friction = 0.2
    goal_name = "the hinge"
    #: the handle can be swept through alpha's tolerance and past it: a turn counts once it holds
    success_hold_steps = HOLD_STEPS

    #: the ``altered`` condition redraws the handle's goal angle alpha at least this far from the task's (radians)
    alteration_angle = 0.3

    def sample_task(self, rng: np.random.Generator) -> Task:
        (x0, x1), (y0, y1) = ENTRY_REGION
        entry_x, y = float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1))
        alpha = float(rng.choice([-1.0, 1.0]) * rng.uniform(*ALPHA_RANGE))
        return Task(self.name, (entry_x + HANDLE_RADIUS, y), alpha=alpha)

    def goal_region(self) -> tuple[tuple[float, float], tuple[float, float]]:
        return ((ENTRY_REGION[0][0] + HANDLE_RADIUS, ENTRY_REGION[0][1] + HANDLE_RADIUS), ENTRY_REGION[1])

    def check_task(self, task: Task) -> None:
        """The goal as every family's, and ``|alpha|`` in :data:`ALPHA_RANGE` (radians, either sign)."""
        super().check_task(task)
        check_bound(f"{self.name}: |Task.alpha| (the handle angle, rad)", abs(task.alpha), *ALPHA_RANGE)

    def entry_point(self, task: Task) -> tuple[float, float]:
        return task.goal[0] - HANDLE_RADIUS, task.goal[1]

    def moved_task(self, task: Task, rng: np.random.Generator) -> Task:
        """``task`` with its goal angle alpha redrawn from the family's angles, at least :attr:`alteration_angle` away
        from it (the slot stays where it is; the angle range is too narrow for a fixed turn both ways)."""
        for _ in range(100):
            alpha = float(rng.choice([-1.0, 1.0]) * rng.uniform(*ALPHA_RANGE))
            if abs(alpha - task.alpha) >= self.alteration_angle:
                break
        return Task(task.family, task.goal, alpha=alpha)

    def effector_shapes(self, body: pymunk.Body) -> Sequence[pymunk.Shape]:
        return [box(body, -KEY_LENGTH, -KEY_WIDTH / 2, 0.0, KEY_WIDTH / 2)]

    def build_obstacles(self, space: pymunk.Space, task: Task) -> Obstacles:
        hinge_point = (task.goal[0], task.goal[1])
        handle = pymunk.Body()
        handle.position = hinge_point
        shapes = handle_shapes(handle)
        for shape in shapes:
            shape.friction = 0.0
        _set_handle_mass(shapes, HANDLE_MASS * LOCKED_MASS_FACTOR)  # locked until the key is in
        hinge = pymunk.PivotJoint(space.static_body, handle, hinge_point)
        holding = pymunk.SimpleMotor(space.static_body, handle, 0.0)
        holding.max_force = math.inf
        space.add(handle, *shapes, hinge, holding)
        return Obstacles(list(shapes), handle, holding, locked=True)

    def prepare_step(self, obstacles: Obstacles, x: float, y: float) -> None:
        """Unlock the handle while the key's tip is in the slot within :data:`UNLOCK_DEPTH` of the hinge, else lock it.

        Locked, the holding torque is infinite and the handle :data:`LOCKED_MASS_FACTOR` times heavier: the solver's
        correction of a contact's overlap, which no motor resists, would otherwise let a key pressed on it make it
        creep (by up to 2e-3 rad in a step).
        """
        handle, holding = obstacles.handle, obstacles.holding
        if handle is None or holding is None:
            return
        hx, hy = handle.position
        angle = handle.angle
        c, s = math.cos(angle), math.sin(angle)
        along, across = (x - hx) * c + (y - hy) * s, (hx - x) * s + (y - hy) * c  # the slot runs along -x
        inserted = -UNLOCK_DEPTH <= along <= 1.0 and abs(across) < SLOT_WIDTH / 2
        if inserted != obstacles.locked:
            return
        obstacles.locked = not inserted
        holding.max_force = math.inf if obstacles.locked else HANDLE_HOLDING_TORQUE
        _set_handle_mass(obstacles.shapes, HANDLE_MASS * (LOCKED_MASS_FACTOR if obstacles.locked else 1.0))
        handle.angular_velocity = 0.0

    def dense_reward(self, distance: float, handle_angle: float, task: Task) -> float:
        return -(distance / REWARD_DISTANCE_UNIT + ANGLE_REWARD_WEIGHT * abs(handle_angle - task.alpha))

    def is_success(self, distance: float, handle_angle: float, task: Task) -> bool:
        return distance < SUCCESS_RADIUS and abs(handle_angle - task.alpha) < ANGLE_TOLERANCE


class Key2DEnv(PlanarTaskEnv):
    """``Key2D-v0``; spaces, rewards and options as :class:`peril_envs.planar_env.PlanarTaskEnv`.

    The observation holds the key alone, as in every 2D family; ``gym.make("Key2D-v0", observe_handle=True)`` adds
    the handle's angle (a camera on the handle). Trained with it, PERIL still sweeps the handle past ``alpha``: the
    hidden angle is not what makes the turn hard, so the registered id keeps the observation of the other families.
    """

    def __init__(
        self,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (640, 360),
        terminate_on_success: bool = False,
        observe_handle: bool = False,
    ) -> None:
        super().__init__(Key2D(), render_mode, render_size, terminate_on_success, observe_handle)
