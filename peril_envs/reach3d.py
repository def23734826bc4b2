"""Reach3D-v0: reach a hidden goal in 3D with a point effector (MuJoCo).

The effector is a small sphere on three slide joints (x, y, z) driven by velocity actuators; there is no gravity and
no contact, the joint ranges bound the workspace. A 3-link arm is drawn from the effector position by inverse
kinematics in the frames (cosmetic only, it has no dynamics). Figures (metres, seconds; world frame z up, floor at 0):

- base (shoulder) ``BASE = (0, 0, 0.2)``; workspace, relative to the base: x in [0.1, 0.6], y in [-0.3, 0.3],
  z in [-0.15, 0.35] (the joint ranges of ``assets/reach3d.xml``), within reach of the drawn arm (links 0.35, 0.3, 0.2);
- goals ``G`` uniform in the box x in [0.2, 0.5], y in [-0.2, 0.2], z in [-0.05, 0.25] relative to the base (0.1 inside
  the workspace on every side), the initial effector position ``P0`` uniform in the shell ``0.05 < |P0 - G| < 0.1``
  (Table 2 of the paper, ``E = G`` for Reach), which therefore always lies inside the workspace;
- observation ``(P - BASE) / WORKSPACE_SCALE`` with ``WORKSPACE_SCALE = 0.6`` (float32, within ``[-1, 1]``), the goal is
  never observed; the task descriptor is the goal normalised the same way, ``(G - BASE) / WORKSPACE_SCALE``;
- action: cartesian velocity in ``[-1, 1]^3``, times ``MAX_SPEED = 0.1`` m/s; control step ``CONTROL_DT = 0.1`` s
  (5 physics steps of 0.02 s), so the effector moves at most 1 cm per axis and step;
- dense reward ``-|G - P| / REWARD_SCALE``, the distance to the goal in units of ``REWARD_SCALE = 0.05`` m (so about -1
  to -2 at the start of an episode); ``info["sparse_reward"]`` is 1.0 when ``|G - P| < SUCCESS_RADIUS = 0.01`` m, else
  0.0, and ``info["is_success"]`` the same as a bool.

Frames (``render_mode="rgb_array"``, camera ``side``) show the base, the arm, the effector (blue, radius 2.2 cm) and the
goal (a translucent red sphere of radius 3 cm, visual only: it has no collision and is never observed).
"""

from __future__ import annotations

import itertools
import math
import os

os.environ.setdefault("MUJOCO_GL", "egl")

from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces

from peril_envs.task_env import TaskEnv
from peril_envs.tasks import Task

__all__ = [
    "BASE",
    "CONTROL_DT",
    "GOAL_HIGH",
    "GOAL_LOW",
    "MAX_SPEED",
    "REWARD_SCALE",
    "SUCCESS_RADIUS",
    "WORKSPACE_SCALE",
    "Reach3DEnv",
]

#: the MuJoCo model
XML_PATH = Path(__file__).resolve().parent / "assets" / "reach3d.xml"
#: position of the arm's base (shoulder) in the world frame, metres
BASE = np.array([0.0, 0.0, 0.2])
#: observation and task descriptor: positions relative to the base divided by this (metres)
WORKSPACE_SCALE = 0.6
#: goal region, relative to the base (metres)
GOAL_LOW = np.array([0.2, -0.2, -0.05])
GOAL_HIGH = np.array([0.5, 0.2, 0.25])
#: initial distance to the goal, metres (Table 2)
INIT_DISTANCE = (0.05, 0.1)
#: physical speed of a unit action, m/s (per axis)
MAX_SPEED = 0.1
#: physics steps per control step
FRAME_SKIP = 5
#: control step, seconds (FRAME_SKIP times the model's 0.02 s timestep)
CONTROL_DT = 0.1
#: success when the effector is closer to the goal than this, metres
SUCCESS_RADIUS = 0.01
#: the goal's move in the ``altered`` meta-test condition (metres)
ALTERATION_DISTANCE = 0.05
#: the dense reward is minus the distance to the goal in units of this, metres
REWARD_SCALE = 0.05
#: lengths of the drawn arm's links, metres (cosmetic)
ARM_LINKS = (0.35, 0.3, 0.2)
#: slack of the observation bounds around the workspace, metres (the joint limits are soft)
_OBS_SLACK = 0.01

_ARM_RGBA = np.array([0.55, 0.57, 0.62, 1.0], dtype=np.float32)
_JOINT_RGBA = np.array([0.3, 0.3, 0.35, 1.0], dtype=np.float32)
_ARM_RADIUS = 0.014
_IDENTITY = np.eye(3).ravel()


def arm_points(effector: np.ndarray) -> list[np.ndarray]:
    """Joint positions of the cosmetic 3-link arm that ends at ``effector``, by inverse kinematics.

    The arm turns about the vertical axis of the base to face the effector, then solves a planar 3-link problem in
    that vertical plane: the last link points forward and down when the wrist is then reachable (elbow up), else along
    the line from the base to the effector. Out-of-reach wrists are clamped (a cosmetic approximation).

    :param effector: effector position relative to the base, metres.
    :return: ``[shoulder, elbow, wrist, effector]`` positions in the world frame.
    """
    l1, l2, l3 = ARM_LINKS
    dx, dy, dz = (float(v) for v in effector)
    yaw = math.atan2(dy, dx) if abs(dx) + abs(dy) > 1e-9 else 0.0
    r = math.hypot(dx, dy)
    wrist_r, wrist_h = r, dz
    for pitch in (-math.pi / 3, -math.pi / 6, -math.pi / 2, 0.0, math.atan2(dz, r)):
        wrist_r, wrist_h = r - l3 * math.cos(pitch), dz - l3 * math.sin(pitch)
        if abs(l1 - l2) + 1e-6 < math.hypot(wrist_r, wrist_h) < l1 + l2 - 1e-6:
            break
    reach = max(math.hypot(wrist_r, wrist_h), 1e-9)
    cos_inner = min(1.0, max(-1.0, (l1 * l1 + reach * reach - l2 * l2) / (2.0 * l1 * reach)))
    shoulder_angle = math.atan2(wrist_h, wrist_r) + math.acos(cos_inner)
    elbow_r, elbow_h = l1 * math.cos(shoulder_angle), l1 * math.sin(shoulder_angle)
    cos_yaw, sin_yaw = math.cos(yaw), math.sin(yaw)

    def world(plane_r: float, plane_h: float) -> np.ndarray:
        return BASE + np.array([plane_r * cos_yaw, plane_r * sin_yaw, plane_h])

    return [BASE.copy(), world(elbow_r, elbow_h), world(wrist_r, wrist_h), BASE + np.array([dx, dy, dz])]


class Reach3DEnv(TaskEnv):
    """Reach a hidden goal in 3D with a point effector (MuJoCo); see the module docstring for every figure.

    The dense ``reward`` is ``-|G - P| / 0.05``: minus the effector's distance to the goal in units of 5 cm.
    ``info`` holds ``sparse_reward`` (1.0 within 0.01 m of the goal, else 0.0), ``is_success`` (the same, as a bool)
    and ``task_descriptor`` (the normalised goal, a new array every call). Episodes are truncated by the ``TimeLimit``
    wrapper of ``gymnasium.make`` (60 steps); ``step`` never terminates unless ``terminate_on_success``.

    :param render_mode: ``None`` or ``"rgb_array"``.
    :param width: width of the rendered frames, pixels (at most 1280).
    :param height: height of the rendered frames, pixels (at most 960).
    :param terminate_on_success: end the episode (``terminated=True``) on the first successful step.
    :param alteration_distance: how far the ``altered`` meta-test condition moves the goal (:meth:`altered_task`),
        metres; the protocol's is ``ALTERATION_DISTANCE`` (5 cm), another size is for measuring how the condition's
        difficulty grows with the move (``benchmarks/probes/probe_alteration.py``).
    """

    families = ("Reach3D",)
    metadata = {"render_modes": ["rgb_array"], "render_fps": round(1.0 / CONTROL_DT)}

    def __init__(
        self,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
        terminate_on_success: bool = False,
        alteration_distance: float = ALTERATION_DISTANCE,
    ) -> None:
        super().__init__()
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        try:
            self.alteration_distance = float(alteration_distance)
        except (TypeError, ValueError):
            self.alteration_distance = math.nan
        if not (math.isfinite(self.alteration_distance) and self.alteration_distance > 0.0):
            raise ValueError(f"alteration_distance must be a positive number of metres, got {alteration_distance!r}")
        self.render_mode = render_mode
        self.width = int(width)
        self.height = int(height)
        self.terminate_on_success = bool(terminate_on_success)

        self._model = mujoco.MjModel.from_xml_path(str(XML_PATH))
        self._data = mujoco.MjData(self._model)
        if self.width > self._model.vis.global_.offwidth or self.height > self._model.vis.global_.offheight:
            raise ValueError(
                f"frames of at most {self._model.vis.global_.offwidth}x{self._model.vis.global_.offheight} pixels, "
                f"got {self.width}x{self.height}"
            )
        model = self._model
        if (
            model.nq != 3
            or model.nu != 3
            or not np.all(model.actuator_ctrllimited)
            or not np.allclose(model.actuator_ctrlrange, [[-MAX_SPEED, MAX_SPEED]] * 3)
            or not math.isclose(model.opt.timestep * FRAME_SKIP, CONTROL_DT)
        ):
            raise RuntimeError(f"{XML_PATH} is out of sync with MAX_SPEED, FRAME_SKIP and CONTROL_DT of {__name__}")
        self._goal_mocap = int(self._model.body_mocapid[self._model.body("goal").id])
        # the slide joints x, y, z are qpos[0:3]: the effector position relative to the base
        self.workspace_low = self._model.jnt_range[:3, 0].copy()
        self.workspace_high = self._model.jnt_range[:3, 1].copy()
        margin = INIT_DISTANCE[1] - 1e-9
        if np.any(GOAL_LOW - margin < self.workspace_low) or np.any(GOAL_HIGH + margin > self.workspace_high):
            raise RuntimeError("Reach3D: the goal region plus the initial distance must lie inside the workspace")

        self._inv_scale = 1.0 / WORKSPACE_SCALE
        self._obs_low = ((self.workspace_low - _OBS_SLACK) * self._inv_scale).astype(np.float32)
        self._obs_high = ((self.workspace_high + _OBS_SLACK) * self._inv_scale).astype(np.float32)
        self.observation_space = spaces.Box(self._obs_low.copy(), self._obs_high.copy(), dtype=np.float32)
        self._obs_bounds = (tuple(self._obs_low.tolist()), tuple(self._obs_high.tolist()))
        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)

        self._goal_rel = (GOAL_LOW + GOAL_HIGH) / 2.0  # relative to the base; replaced at every reset
        self._goal_rel_list = self._goal_rel.tolist()
        self._descriptor = (self._goal_rel * self._inv_scale).astype(np.float32)
        self._renderer: mujoco.Renderer | None = None
        self._closed = False

    # ----------------------------------------------------------------- tasks
    def _draw_task(self, rng: np.random.Generator, index: int | None = None) -> Task:
        """Draw a goal uniformly in the goal region.

        :param rng: generator to draw with.
        :param index: position in a ``sample_tasks`` batch, ``None`` at a reset (unused).
        :return: a Reach3D task, goal in world coordinates (metres).
        """
        goal = BASE + rng.uniform(GOAL_LOW, GOAL_HIGH)
        return Task("Reach3D", tuple(float(g) for g in goal))

    def altered_task(self, task: Task, rng: np.random.Generator, tries: int = 100) -> Task:
        """``task`` with its goal moved by ``alteration_distance`` in a random direction, drawn from ``rng`` until it
        stays in the goal region (the ``altered`` meta-test condition: demonstrations of this task, the agent in
        ``task``).

        :raises ValueError: when ``tries`` draws all leave the goal region.
        """
        goal = np.asarray(self._check_task(task).goal, dtype=np.float64)
        for _ in range(tries):
            direction = rng.normal(size=3)
            moved = goal + self.alteration_distance * direction / np.linalg.norm(direction)
            if np.all(moved - BASE >= GOAL_LOW) and np.all(moved - BASE <= GOAL_HIGH):
                return Task("Reach3D", tuple(float(g) for g in moved))
        raise ValueError(f"Reach3D: no move of {task} stays in the goal region in {tries} draws")

    def task_descriptor(self, task: Task | None = None) -> np.ndarray:
        """The normalised goal ``(G - BASE) / WORKSPACE_SCALE`` of ``task``.

        :param task: a Reach3D task; the current task if ``None``.
        :return: a new float32 array of shape (3,).
        """
        task = self.get_task() if task is None else self._check_task(task)
        return ((np.asarray(task.goal, dtype=np.float64) - BASE) * self._inv_scale).astype(np.float32)

    def _check_task(self, task: Any) -> Task:
        """A Reach3D task whose goal lies in the goal region ``BASE + [GOAL_LOW, GOAL_HIGH]`` of the task
        distribution (``set_task`` keeps the previous task when this raises).

        :param task: the task.
        :raises ValueError: naming the coordinate, its bounds and its value.
        """
        task = super()._check_task(task)
        for axis, (name, low, high, value) in enumerate(zip("xyz", BASE + GOAL_LOW, BASE + GOAL_HIGH, task.goal)):
            slack = 1e-9
            if not low - slack <= value <= high + slack:
                raise ValueError(
                    f"Reach3D: Task.goal[{axis}] ({name} of the goal, m) must be in [{low:g}, {high:g}] (the family's "
                    f"task distribution), got {value!r}"
                )
        return task

    def set_task(self, task: Task | None) -> None:
        """Fix the task for every following reset and move the goal marker there at once.

        :param task: a Reach3D task, or ``None`` to draw a new task at each reset.
        """
        super().set_task(task)
        if task is not None:
            self._data.mocap_pos[self._goal_mocap] = task.goal

    # ------------------------------------------------------------ episodes
    def _reset_world(self, task: Task) -> tuple[np.ndarray, dict[str, Any]]:
        """Place the goal of ``task`` and the effector at ``0.05 < |P0 - G| < 0.1`` m (uniform in the shell).

        Goals of the goal region (the only ones ``set_task`` accepts) always leave the whole shell inside the
        workspace; the clip into the workspace only guards against rounding.

        :param task: the task of the episode.
        :return: the first observation and info.
        """
        goal = np.asarray(task.goal, dtype=np.float64)
        self._goal_rel = goal - BASE
        self._goal_rel_list = self._goal_rel.tolist()
        self._descriptor = (self._goal_rel * self._inv_scale).astype(np.float32)

        rng = self.np_random
        direction = rng.normal(size=3)
        direction /= max(float(np.linalg.norm(direction)), 1e-12)
        low, high = INIT_DISTANCE
        radius = float(np.cbrt(rng.uniform(low**3, high**3)))
        start = np.clip(self._goal_rel + radius * direction, self.workspace_low, self.workspace_high)

        self._closed = False
        mujoco.mj_resetData(self._model, self._data)
        self._data.qpos[:3] = start
        self._data.mocap_pos[self._goal_mocap] = goal
        mujoco.mj_forward(self._model, self._data)
        return self._observation(), self._info(math.dist(start.tolist(), self._goal_rel_list))

    def _observation(self) -> np.ndarray:
        scale = self._inv_scale
        x, y, z = self._data.qpos.tolist()  # qpos is (x, y, z): P - BASE
        x, y, z = x * scale, y * scale, z * scale
        (lx, ly, lz), (hx, hy, hz) = self._obs_bounds
        if lx <= x <= hx and ly <= y <= hy and lz <= z <= hz:  # always, in practice: the soft joint limits keep it inside
            return np.array((x, y, z), dtype=np.float32)
        return np.clip(np.array((x, y, z)), self._obs_low, self._obs_high).astype(np.float32)

    def _info(self, distance: float) -> dict[str, Any]:
        success = distance < SUCCESS_RADIUS
        return {"sparse_reward": 1.0 if success else 0.0, "is_success": success, "task_descriptor": self._descriptor.copy()}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Drive the effector at ``MAX_SPEED * action`` for one control step (``CONTROL_DT``).

        :param action: cartesian velocity in ``[-1, 1]^3`` (beyond, MuJoCo clamps the control to the actuators' ctrlrange,
            ``MAX_SPEED``).
        :return: observation, dense reward ``-|G - P| / 0.05``, terminated, truncated (always False), info.
        """
        self._check_can_step()
        data = self._data
        # a NaN control would be accepted by MuJoCo (with a warning written to MUJOCO_LOG.TXT) and act as 0
        ax, ay, az = self._checked_action(action)
        data.ctrl[:] = (ax * MAX_SPEED, ay * MAX_SPEED, az * MAX_SPEED)
        mujoco.mj_step(self._model, data, nstep=FRAME_SKIP)
        distance = math.dist(data.qpos.tolist(), self._goal_rel_list)
        info = self._info(distance)
        terminated = self.terminate_on_success and info["is_success"]
        return self._observation(), -distance / REWARD_SCALE, terminated, False, info

    # ------------------------------------------------------------- render
    def render(self) -> np.ndarray | None:  # type: ignore[override]
        """A frame of the effector, the goal, the base and the arm drawn by inverse kinematics.

        :return: an ``(height, width, 3)`` uint8 array in ``"rgb_array"`` mode, ``None`` (with a warning) without a
            render mode.
        :raises peril_envs.task_env.ResetNeeded: before the first ``reset()`` or after ``close()``.
        """
        if not self._can_render():
            return None
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self._model, self.height, self.width, max_geom=self._model.ngeom + 32)
        mujoco.mj_kinematics(self._model, self._data)
        self._renderer.update_scene(self._data, camera="side")
        self._draw_arm(self._renderer.scene)
        return self._renderer.render()

    def _draw_arm(self, scene: mujoco.MjvScene) -> None:
        points = arm_points(np.asarray(self._data.qpos[:3]))
        for start, end in itertools.pairwise(points):
            if scene.ngeom >= scene.maxgeom:
                return
            geom = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), _IDENTITY, _ARM_RGBA)
            mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, _ARM_RADIUS, start, end)
            scene.ngeom += 1
        for point in points[1:3]:
            if scene.ngeom >= scene.maxgeom:
                return
            size = np.full(3, 1.4 * _ARM_RADIUS)
            mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE, size, point, _IDENTITY, _JOINT_RGBA)
            scene.ngeom += 1

    def close(self) -> None:
        """Release the renderer (if any); ``render()`` then needs a ``reset()`` again."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self._closed = True
        super().close()

    def _has_world(self) -> bool:
        return self._task is not None and not self._closed
