"""The environment that runs a 2D task family (:class:`peril_envs.planar_family.PlanarFamily`) in pymunk.

Observation ``[(P - base) / (1280, 720), cos theta, sin theta]`` of the effector tip ``P`` (the goal is never in
it), with ``observe_handle`` the handle's angle after it; action ``[vx, vy, w]`` in ``[-1, 1]^3``, scaled to
+-100 px/s and +-5 pi/8 rad/s over a control step of 0.2 s.
The effector is a dynamic body driven through a kinematic control body (:mod:`peril_envs.driven_effector`), so the
task geometry pushes back.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import pymunk

from peril_envs.driven_effector import DrivenEffector
from peril_envs.overlap import convex_penetration, touching_pairs, union_penetration, world_polygon
from peril_envs.planar_arm import BASE, DOMAIN, clamp_to_workspace, is_reachable, turn_room
from peril_envs.planar_family import Obstacles, PlanarFamily
from peril_envs.planar_render import PlanarRenderer
from peril_envs.pymunk_fast import space_stepper
from peril_envs.task_env import TaskEnv
from peril_envs.tasks import Task

#: duration of one control step (seconds) and number of physics substeps in it
CONTROL_DT = 0.2
SUBSTEPS = 5
#: a substep in which the effector may meet the task geometry is split until no point of the effector moves more
#: than this in one piece (pixels): pymunk finds a contact only once shapes overlap, so this bounds how deep a new
#: contact starts
CONTACT_STEP = 0.8
MAX_REFINEMENT = 64
#: velocities of a unit action (px/s, rad/s)
MAX_SPEED = 100.0
MAX_ANGULAR_SPEED = 5.0 * math.pi / 8.0
#: the motion of a unit action over a control step: along each axis (px), in all (px, the diagonal) and turned (rad)
MAX_STEP = MAX_SPEED * CONTROL_DT
FULL_STEP = math.sqrt(2.0) * MAX_STEP
#: the arm's speed limit at the tip: a full diagonal action (px/s)
FULL_SPEED = FULL_STEP / CONTROL_DT
MAX_TURN = MAX_ANGULAR_SPEED * CONTROL_DT
#: largest linear (px/s^2) and angular (rad/s^2) accelerations of the effector drive
MAX_ACCELERATION = 500.0
MAX_ANGULAR_ACCELERATION = 12.0
#: the fraction of the drive's accelerations that a motion towards a workspace limit plans to brake with
BRAKING = 0.5
#: how far (pixels) beyond the limits of the commanded poses the effector may come to rest when it brakes; at most
#: ``BORDER`` and ``REACH_MARGIN`` less the drive's unplanned overshoot
STOPPING_SLACK = 10.0
#: the fractions ``(linear, angular)`` of a motion tried in turn until its stopping pose is reachable
SLOWER = ((1.0, 1.0), (1.0, 0.5), (1.0, 0.0), (0.5, 0.0), (0.25, 0.0))
DAMPING = 0.95
#: with ``observe_handle``, the handle's angle is observed as ``angle / HANDLE_ANGLE_SCALE``, clipped to [-1, 1]
#: (radians; every task's alpha is inside it)
HANDLE_ANGLE_SCALE = math.pi / 2
#: solver iterations and the fraction of an overlap left uncorrected after one second
SOLVER_ITERATIONS = 10
COLLISION_BIAS = 1e-4


def _part_groups(polygons: list[np.ndarray]) -> list[tuple[int, ...]]:
    """The parts of a body, alone and by touching pairs (which share a seam), by index into ``polygons``.

    :param polygons: the world vertices of the body's convex parts.
    """
    groups: list[tuple[int, ...]] = [(i,) for i in range(len(polygons))]
    groups.extend(touching_pairs(polygons))
    return groups


class PlanarTaskEnv(TaskEnv):
    """A 2D PERIL task family as a Gymnasium environment.

    ``reward`` is the dense reward of Table 4 (``-|G - P| / 100 px``; Key2D adds ``0.5 |theta_handle - alpha|``);
    ``info`` holds ``sparse_reward`` (1.0 at a step where the family's success test holds, else 0.0), ``is_success``
    (that test held for the family's ``success_hold_steps`` consecutive steps: Key2D's turn must stay at ``alpha``),
    ``task_descriptor`` (the normalised goal) and ``distance`` (``|G - P|`` in pixels). Episodes are truncated by
    the ``TimeLimit`` of the registered ids (60 steps).

    :param family: the task family to run.
    :param render_mode: ``None`` or ``"rgb_array"``.
    :param render_size: ``(width, height)`` of rendered frames.
    :param terminate_on_success: end the episode (``terminated=True``) at the first success.
    :param observe_handle: append the handle's angle to the observation (``angle / HANDLE_ANGLE_SCALE``, clipped to
        ``[-1, 1]``; 0 in a family without a handle), as a camera on the handle would see it.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": round(1.0 / CONTROL_DT)}

    def __init__(
        self,
        family: PlanarFamily,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (640, 360),
        terminate_on_success: bool = False,
        observe_handle: bool = False,
    ) -> None:
        super().__init__()
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self._default_family = family
        self.families = (family.name,)
        self.render_mode = render_mode
        self.terminate_on_success = bool(terminate_on_success)
        self.observe_handle = bool(observe_handle)
        self.observation_space = gym.spaces.Box(-1.0, 1.0, shape=(5 if self.observe_handle else 4,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        self._renderer = PlanarRenderer(render_size) if render_mode == "rgb_array" else None
        self._space: pymunk.Space | None = None
        self._effector: DrivenEffector | None = None
        self._obstacles = Obstacles()
        self._obstacle_boxes: list[tuple[float, ...]] = []
        self._active_family = family
        self._goal = (0.0, 0.0)
        self._steps_at_goal = 0
        self._descriptor = np.zeros(2, dtype=np.float32)
        self._probes: dict[str, tuple[pymunk.Body, list[pymunk.Shape]]] = {}
        self._step_space: Callable[[float], None] = lambda dt: None

    # ------------------------------------------------------------------ tasks
    @property
    def family(self) -> PlanarFamily:
        """The family of the current episode (Multi2D: of its task)."""
        return self._active_family

    def family_of(self, task: Task) -> PlanarFamily:
        """The family object that runs ``task``."""
        return self._default_family

    def _draw_task(self, rng: np.random.Generator, index: int | None = None) -> Task:
        return self._default_family.sample_task(rng)

    def altered_task(self, task: Task, rng: np.random.Generator) -> Task:
        """A valid task of ``task``'s family moved from it by the family's alteration (the ``altered`` meta-test
        condition: demonstrations of this task, the agent in ``task``), drawn from ``rng``."""
        return self.family_of(self._check_task(task)).altered_task(task, rng)

    def _check_task(self, task: Any) -> Task:
        """A task of one of :attr:`families` inside its family's task distribution (``set_task`` keeps the previous
        task when this raises)."""
        task = super()._check_task(task)
        self.family_of(task).check_task(task)
        return task

    def task_descriptor(self, task: Task | None = None) -> np.ndarray:
        goal = (task or self.get_task()).goal
        return np.array([(goal[0] - BASE[0]) / DOMAIN[0], (goal[1] - BASE[1]) / DOMAIN[1]], dtype=np.float32)

    # ------------------------------------------------------------------ world
    def _reset_world(self, task: Task) -> tuple[np.ndarray, dict[str, Any]]:
        family = self.family_of(task)
        space = pymunk.Space()
        space.damping = DAMPING
        space.iterations = SOLVER_ITERATIONS
        space.collision_bias = COLLISION_BIAS
        obstacles = family.build_obstacles(space, task)
        position, angle = self._sample_start(family, task, space)
        effector = DrivenEffector(
            space,
            position,
            angle,
            family.effector_shapes,
            MAX_ACCELERATION,
            MAX_ANGULAR_ACCELERATION,
            family.effector_friction,
        )
        self._space, self._effector, self._obstacles = space, effector, obstacles
        self._obstacle_boxes = [tuple(map(float, row)) for row in obstacles.bounds()]
        self._active_family, self._goal = family, (task.goal[0], task.goal[1])
        self._descriptor = self.task_descriptor(task)
        self._step_space = space_stepper(space)
        self._steps_at_goal = 0
        obs, _, info = self._observe(task)
        return obs, info

    def _sample_start(self, family: PlanarFamily, task: Task, space: pymunk.Space) -> tuple[tuple[float, float], float]:
        """An initial tip pose from the family's distribution that the arm can hold and that overlaps nothing."""
        rng = self.np_random
        ex, ey = family.entry_point(task)
        probe, probe_shapes = self._probe(family)
        space.add(probe, *probe_shapes)
        try:
            for _ in range(1000):
                radius = rng.uniform(*family.start_distance)
                direction = family.start_direction + rng.uniform(-family.start_cone, family.start_cone)
                x, y = ex + radius * math.cos(direction), ey + radius * math.sin(direction)
                angle = float(rng.uniform(-family.start_angle, family.start_angle))
                if not is_reachable(x, y, angle, family.tool_length):
                    continue
                probe.position, probe.angle = (x, y), angle
                space.reindex_shapes_for_body(probe)
                if not any(space.shape_query(shape) for shape in probe_shapes):
                    return (float(x), float(y)), angle
        finally:
            space.remove(probe, *probe_shapes)
        raise RuntimeError(f"could not draw an initial pose for {task} in 1000 tries")

    def _probe(self, family: PlanarFamily) -> tuple[pymunk.Body, list[pymunk.Shape]]:
        """A kinematic body with the family's effector shapes, to test initial poses for overlaps (kept per family)."""
        if family.name not in self._probes:
            probe = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            shapes = list(family.effector_shapes(probe))
            for shape in shapes:
                shape.filter = pymunk.ShapeFilter(group=1)  # the probe's own shapes do not count as overlaps
            self._probes[family.name] = (probe, shapes)
        return self._probes[family.name]

    def _observe(self, task: Task) -> tuple[np.ndarray, float, dict[str, Any]]:
        assert self._effector is not None
        x, y, angle = self._effector.access.state()[:3]
        # the tip never leaves the domain by more than a contact's push; the clip keeps the bounds exact
        ox = min(max((x - BASE[0]) / DOMAIN[0], -1.0), 1.0)
        oy = min(max((y - BASE[1]) / DOMAIN[1], -1.0), 1.0)
        distance = math.hypot(self._goal[0] - x, self._goal[1] - y)
        handle = self._obstacles.handle
        handle_angle = 0.0 if handle is None else float(handle.angle)
        values: tuple[float, ...] = (ox, oy, math.cos(angle), math.sin(angle))
        if self.observe_handle:
            values += (min(max(handle_angle / HANDLE_ANGLE_SCALE, -1.0), 1.0),)
        obs = np.array(values, dtype=np.float32)
        family = self._active_family
        at_goal = family.is_success(distance, handle_angle, task)
        self._steps_at_goal = self._steps_at_goal + 1 if at_goal else 0
        reward = family.dense_reward(distance, handle_angle, task)
        info = {
            "sparse_reward": 1.0 if at_goal else 0.0,
            "is_success": self._steps_at_goal >= family.success_hold_steps,
            "task_descriptor": self._descriptor.copy(),
            "distance": distance,
        }
        return obs, reward, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self._check_can_step()
        effector, task = self._effector, self._task
        assert effector is not None and task is not None
        ax, ay, aw = self._checked_action(action)
        state = effector.access.state()
        if self._obstacles.handle is not None:
            self._active_family.prepare_step(self._obstacles, state[0], state[1])
        vx, vy, omega = self._command(min(max(ax, -1.0), 1.0), min(max(ay, -1.0), 1.0), min(max(aw, -1.0), 1.0), state)
        effector.drive(vx, vy, omega, state[:3])
        self._advance(vx, vy, omega, state[3:])
        obs, reward, info = self._observe(task)
        terminated = self.terminate_on_success and info["is_success"]
        return obs, reward, terminated, False, info

    def _command(
        self, ax: float, ay: float, aw: float, state: tuple[float, float, float, float, float, float]
    ) -> tuple[float, float, float]:
        """The tip velocity and angular velocity the drive is given for a clipped action ``(ax, ay, aw)``.

        The action's motion over the control step is limited to poses the arm can hold, never faster than a full
        action: the tip position is clamped at the current orientation
        (:func:`~peril_envs.planar_arm.clamp_to_workspace`), then the turn, at that position and at the current one
        (:func:`~peril_envs.planar_arm.turn_room`). Near a limit the motion is slowed down so that the drive, which
        lags the command and brakes at bounded accelerations, still stops inside the workspace: the pose where the
        effector would come to rest if the next command were to stop (:meth:`_stopping_pose`) must be reachable,
        within :data:`STOPPING_SLACK`.

        :param state: the effector's ``(x, y, angle, vx, vy, angular_velocity)`` now.
        """
        x, y, angle, ux, uy, spin = state
        tool_length = self._active_family.tool_length
        tx, ty = clamp_to_workspace(x + ax * MAX_STEP, y + ay * MAX_STEP, angle, tool_length)
        dx, dy = tx - x, ty - y
        length = math.hypot(dx, dy)
        if length > FULL_STEP:  # only when contact or the drive's overshoot left the tip outside the workspace
            dx, dy = dx * FULL_STEP / length, dy * FULL_STEP / length
        low, high = turn_room(x + dx, y + dy, angle, tool_length)
        if low > 0.0 or high < 0.0:  # the orientation is out of reach there: turn back towards it, whatever the action
            turn = min(max(low if low > 0.0 else high, -MAX_TURN), MAX_TURN)
        else:
            here_low, here_high = turn_room(x, y, angle, tool_length)
            if here_low <= 0.0 <= here_high:  # and turn within reach from here too, should contact hold the tip back
                low, high = max(low, here_low), min(high, here_high)
            turn = aw * MAX_TURN
            room = high if turn > 0.0 else -low
            if room < math.inf:  # the fastest turn that can still be stopped inside the arc
                braking = BRAKING * MAX_ANGULAR_ACCELERATION
                fastest = braking * (math.sqrt(CONTROL_DT * CONTROL_DT + 2.0 * room / braking) - CONTROL_DT)
                turn = min(max(turn, -fastest * CONTROL_DT), fastest * CONTROL_DT)
        vx, vy, omega = dx / CONTROL_DT, dy / CONTROL_DT, turn / CONTROL_DT
        if not is_reachable(x, y, angle, tool_length, STOPPING_SLACK):
            return vx, vy, omega  # the clamped motion leads back into the workspace
        for linear, angular in SLOWER:
            sx, sy, sa = self._stopping_pose(x, y, angle, (ux, uy), spin, linear * vx, linear * vy, angular * omega)
            # where it comes to rest, and where it would if contact held the tip back
            if is_reachable(sx, sy, sa, tool_length, STOPPING_SLACK) and is_reachable(x, y, sa, tool_length, STOPPING_SLACK):
                return linear * vx, linear * vy, angular * omega
        return 0.0, 0.0, 0.0

    @staticmethod
    def _stopping_pose(
        x: float, y: float, angle: float, velocity: tuple[float, float], spin: float, vx: float, vy: float, omega: float
    ) -> tuple[float, float, float]:
        """Where the effector comes to rest if driven at ``(vx, vy, omega)`` for a control step, then told to stop.

        The drive takes the tip velocity from ``velocity`` towards the command at :data:`MAX_ACCELERATION`, the
        angular velocity from ``spin`` at :data:`MAX_ANGULAR_ACCELERATION`; the stop is planned at :data:`BRAKING`
        of those.
        """
        dt = CONTROL_DT
        ux, uy = velocity
        ex, ey = vx - ux, vy - uy
        error = math.hypot(ex, ey)
        reach = MAX_ACCELERATION * dt
        if error <= reach:  # the velocity reaches the command within the step
            lag = 0.5 / MAX_ACCELERATION
            x, y = x + vx * dt - ex * error * lag, y + vy * dt - ey * error * lag
            end_x, end_y = vx, vy
        else:
            ramp = reach / error
            x, y = x + (ux + 0.5 * ramp * ex) * dt, y + (uy + 0.5 * ramp * ey) * dt
            end_x, end_y = ux + ramp * ex, uy + ramp * ey
        stop = math.hypot(end_x, end_y) / (2.0 * BRAKING * MAX_ACCELERATION)
        error = omega - spin
        if abs(error) <= MAX_ANGULAR_ACCELERATION * dt:
            angle += omega * dt - error * abs(error) * 0.5 / MAX_ANGULAR_ACCELERATION
            end_spin = omega
        else:
            step = math.copysign(MAX_ANGULAR_ACCELERATION * dt, error)
            angle += (spin + 0.5 * step) * dt
            end_spin = spin + step
        angle += end_spin * abs(end_spin) / (2.0 * BRAKING * MAX_ANGULAR_ACCELERATION)
        return x + end_x * stop, y + end_y * stop, angle

    def _advance(self, vx: float, vy: float, omega: float, velocity: tuple[float, float, float]) -> None:
        """Run the physics of one control step: :data:`SUBSTEPS` substeps, each refined where contact may start in it.

        Where it may touch the geometry, the effector is held to the arm's speed limit (:data:`FULL_SPEED`,
        :data:`MAX_ANGULAR_SPEED`) after every piece of a substep; in free space the drive alone never exceeds it.

        :param velocity: the effector's ``(vx, vy, angular_velocity)`` at the start of the step.
        """
        assert self._effector is not None
        step, h = self._step_space, CONTROL_DT / SUBSTEPS
        if not self._may_touch(vx, vy, omega, CONTROL_DT, velocity):
            for _ in range(SUBSTEPS):
                step(h)
            return
        effector = self._effector
        for _ in range(SUBSTEPS):
            sweep = self._may_touch(vx, vy, omega, h, effector.access.velocity())
            pieces = min(MAX_REFINEMENT, math.ceil(sweep / CONTACT_STEP)) if sweep else 1
            for _ in range(pieces):
                step(h / pieces)
                effector.limit_speed(FULL_SPEED, MAX_ANGULAR_SPEED)

    def _may_touch(self, vx: float, vy: float, omega: float, duration: float, velocity: tuple[float, float, float]) -> float:
        """How far a point of the effector can move in ``duration`` if it may meet the task geometry then, else 0.

        :param velocity: the effector's ``(vx, vy, angular_velocity)`` now.
        """
        assert self._effector is not None
        if not self._obstacle_boxes:
            return 0.0
        effector = self._effector
        bx, by, bw = velocity
        speed = math.sqrt(max(vx * vx + vy * vy, bx * bx + by * by))
        spin = max(abs(omega), abs(bw))
        sweep = (speed + spin * effector.reach) * duration
        if sweep <= CONTACT_STEP:
            return 0.0
        for bounds in effector.shape_bounds:
            left, bottom, right, top = bounds()  # as of the last physics step
            left, bottom, right, top = left - sweep, bottom - sweep, right + sweep, top + sweep
            for o_left, o_bottom, o_right, o_top in self._obstacle_boxes:
                if left <= o_right and right >= o_left and bottom <= o_top and top >= o_bottom:
                    return sweep
        return 0.0

    # ------------------------------------------------------------------ state
    @property
    def tip_pose(self) -> tuple[float, float, float]:
        """``(x, y, theta)`` of the effector tip in pixels and radians."""
        if self._effector is None:
            raise RuntimeError("call reset() first")
        body = self._effector.body
        return float(body.position.x), float(body.position.y), float(body.angle)

    @property
    def handle_angle(self) -> float:
        """Angle of the hinged handle (Key2D), 0 for the other families."""
        handle = self._obstacles.handle
        return 0.0 if handle is None else float(handle.angle)

    def penetration(self) -> float:
        """Deepest overlap (pixels) between the effector and the task geometry now; 0 when nothing overlaps.

        Measured geometrically (:mod:`peril_envs.overlap`), not from the physics engine's contacts: for every part of
        the effector, or two touching parts, against every part of an obstacle body (static geometry, the handle), or
        two touching parts, the shortest translation that separates them, so the seams between the parts of a body
        (the three convex parts of Key2D's handle) are not taken for faces.
        """
        if self._effector is None or self._space is None:
            return 0.0
        effector = [world_polygon(shape) for shape in self._effector.shapes if isinstance(shape, pymunk.Poly)]
        bodies: dict[int, list[np.ndarray]] = {}
        for shape in self._obstacles.shapes:
            if isinstance(shape, pymunk.Poly):
                bodies.setdefault(id(shape.body), []).append(world_polygon(shape))
        deepest = 0.0
        for parts in bodies.values():
            overlaps = [[convex_penetration(a, b) > 0.0 for b in parts] for a in effector]
            if not any(map(any, overlaps)):
                continue
            for group_a in _part_groups(effector):
                for group_b in _part_groups(parts):
                    if any(overlaps[i][j] for i in group_a for j in group_b):
                        polygons, others = [effector[i] for i in group_a], [parts[j] for j in group_b]
                        deepest = max(deepest, union_penetration(polygons, others))
        return deepest

    # -------------------------------------------------------------- rendering
    def render(self) -> np.ndarray | None:  # type: ignore[override]
        """A frame of the current state in ``"rgb_array"`` mode, ``None`` (with a warning) without a render mode.

        :raises peril_envs.task_env.ResetNeeded: before the first ``reset()`` or after ``close()``.
        """
        if not self._can_render():
            return None
        assert self._renderer is not None and self._space is not None and self._effector is not None
        assert self._task is not None
        return self._renderer.draw(self._space, self._effector, self._active_family, self._task, self.handle_angle)

    def _has_world(self) -> bool:
        return self._space is not None and self._effector is not None and self._task is not None

    def close(self) -> None:
        self._space = None
        self._effector = None
        super().close()
