"""A tiny, fast task env for PERIL's tests: a 2-D point must reach a hidden goal on a half circle.

``PointTasks-v0`` (registered on import, ``max_episode_steps=20``): observation ``[x, y]`` in [-1, 1]^2, action a
velocity in [-1, 1]^2 (0.1 per step), dense reward ``-|G - P|``, sparse reward 1 within 0.15 of the goal. Tasks are
``peril_envs.Task("Point", goal)`` with goals at radius 0.7 and angle in [0, pi]. :class:`PointExpert` heads
straight for the goal (privileged information). ``altered_task`` (the ``altered`` condition) turns the goal by
:data:`ALTERATION_ANGLE` along the half circle, counter-clockwise where it stays on it, else clockwise.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.registration import register, registry

from peril_envs.task_env import TaskEnv
from peril_envs.tasks import Task

ENV_ID = "PointTasks-v0"
MAX_STEPS = 20
SUCCESS_RADIUS = 0.15
#: the ``altered`` condition's turn of the goal along the half circle (radians): 0.6 apart, 4 success radii
ALTERATION_ANGLE = 0.9


class PointTaskEnv(TaskEnv):
    """A point robot on a plane whose goal is hidden (PEARL's sparse point robot, smaller)."""

    families = ("Point",)
    metadata = {"render_modes": [], "render_fps": 10}

    def __init__(self) -> None:
        super().__init__()
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._pos = np.zeros(2)

    def _draw_task(self, rng: np.random.Generator, index: int = 0) -> Task:
        angle = float(rng.uniform(0.0, math.pi))
        return Task("Point", (0.7 * math.cos(angle), 0.7 * math.sin(angle)))

    def altered_task(self, task: Task, rng: np.random.Generator) -> Task:
        """``task`` with its goal turned by :data:`ALTERATION_ANGLE` along the half circle (``rng`` unused: the move
        is deterministic, so that a test knows where the demonstrations point)."""
        angle = math.atan2(task.goal[1], task.goal[0])
        turned = angle + ALTERATION_ANGLE if angle + ALTERATION_ANGLE <= math.pi else angle - ALTERATION_ANGLE
        return Task("Point", (0.7 * math.cos(turned), 0.7 * math.sin(turned)))

    def task_descriptor(self, task: Task | None = None) -> np.ndarray:
        task = self.get_task() if task is None else task
        return np.asarray(task.goal, dtype=np.float32)

    def _info(self) -> dict[str, Any]:
        assert self._task is not None
        distance = float(np.linalg.norm(np.asarray(self._task.goal) - self._pos))
        success = distance < SUCCESS_RADIUS
        return {
            "sparse_reward": 1.0 if success else 0.0,
            "is_success": success,
            "task_descriptor": self.task_descriptor(self._task),
            "distance": distance,
        }

    def _reset_world(self, task: Task) -> tuple[np.ndarray, dict[str, Any]]:
        self._pos = self.np_random.uniform(-0.05, 0.05, size=2)
        self._task = task
        return self._pos.astype(np.float32), self._info()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self._check_can_step()
        self._pos = np.clip(self._pos + 0.1 * np.clip(np.asarray(action, dtype=np.float64), -1, 1), -1.0, 1.0)
        info = self._info()
        return self._pos.astype(np.float32), -info["distance"], False, False, info


class PointExpert:
    """Scripted expert with SB3's ``predict``: full speed towards the goal of the env's current task."""

    def __init__(self, env: gym.Env) -> None:
        self.env = env

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        goal = np.asarray(self.env.unwrapped.get_task().goal)  # type: ignore[attr-defined]
        delta = (goal - np.asarray(observation, dtype=np.float64)) / 0.1
        return np.clip(delta, -1.0, 1.0).astype(np.float32), state


def point_expert(env: gym.Env) -> PointExpert:
    """Expert factory for PERIL's ``expert=`` argument."""
    return PointExpert(env)


if ENV_ID not in registry:
    register(id=ENV_ID, entry_point=PointTaskEnv, max_episode_steps=MAX_STEPS)


#: a PERIL configuration that trains in well under a second on PointTasks-v0
TINY_CONFIG: dict[str, Any] = {
    "n_train_tasks": 6,
    "n_test_tasks": 3,
    "expert": point_expert,
    "n_epochs": 1,
    "tasks_per_epoch": 2,
    "meta_batch_size": 2,
    "steps_prior": 20,
    "steps_posterior": 20,
    "initial_steps": 20,
    "pretraining_steps": 2,
    "gradient_steps": 2,
    "batch_size": 16,
    "context_batch_size": 8,
    "bc_batch_size": 8,
    "seed": 0,
    "device": "cpu",
    "policy_kwargs": {"net_arch": [32, 32], "encoder_arch": [32, 32], "encoder_feature_dim": 16, "factor_arch": [16]},
}


def tiny_peril(env: Any = ENV_ID, **overrides: Any) -> Any:
    """A PERIL model on ``PointTasks-v0`` with :data:`TINY_CONFIG` (``overrides`` win)."""
    from sb3_peril import PERIL

    config = {**TINY_CONFIG, **overrides}
    return PERIL(env, **config)


def context_rows(n: int, rewarded: int = 0, seed: int = 0) -> Any:
    """``n`` random context transitions of ``PointTasks-v0``'s width (7: o, a, r, o'), the first ``rewarded`` of them
    with sparse reward 1 and the others 0, seeded."""
    import torch as th

    context = th.randn(n, 7, generator=th.Generator().manual_seed(seed))
    context[:, 4] = 0.0
    context[:rewarded, 4] = 1.0
    return context


def assert_same_predictions(model: Any, other: Any) -> None:
    """Both models act alike: the same deterministic actions and posterior states from the same observations and a
    posterior state started from ``model``'s first demonstrations."""
    obs = np.random.default_rng(0).uniform(-1, 1, size=(5, 2)).astype(np.float32)
    state = model.policy.initial_state(5, context=model.demonstrations[0])
    a1, s1 = model.predict(obs, state=state, episode_start=np.ones(5, dtype=bool), deterministic=True)
    a2, s2 = other.predict(obs, state=state, episode_start=np.ones(5, dtype=bool), deterministic=True)
    np.testing.assert_array_equal(a1, a2)
    np.testing.assert_array_equal(s1, s2)
