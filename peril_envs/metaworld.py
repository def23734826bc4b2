"""Meta-World's ML1 task families as task environments of the package: ``ML1-reach-v3``, ``ML1-push-v3``,
``ML1-pick-place-v3``.

Meta-World (Yu et al., CoRL 2019; Farama's ``metaworld`` package, the extra ``pip install "sb3-peril[metaworld]"``)
gives each ML1 environment 50 training and 50 test tasks that differ in the object's start and the goal, drawn by
its own sampler. This adapter implements the package's task interface on top of one ML1 environment:

- a task is a :class:`MetaWorldTask`, plain data (the environment's name and its ``rand_vec``) that round-trips
  through ``task_to_dict`` / ``task_from_dict``;
- ``sample_tasks(n, rng)`` returns ML1's training tasks and then its test tasks, for an ML1 seed drawn from ``rng``:
  with ``n_train_tasks=50`` PERIL's default split is ML1's own 50/50 (``hyperparams/metaworld/peril.yml``). Tasks
  come from Meta-World's sampler only: a hand-made ``rand_vec`` can make Meta-World's reset loop forever;
- the goal stays hidden as in ML1 (the observation's goal slot, ``obs[36:39]``, is zero); the step's success is the
  sparse reward (``info["sparse_reward"]``) and ``info["is_success"]``;
- the horizon is Meta-World's 500 steps (the registered ``max_episode_steps``); ``gym.make(id,
  max_episode_steps=150)`` gives a shorter one, never silently;
- the task descriptor (PERIL-A's ``b``) is the goal, scaled to [-1, 1] by the environment's goal space.

Observations are float32; Meta-World's unbounded entries (the objects' positions and quaternions) get the bound
+-:data:`OBJECT_BOUND`, far outside the table, so that the space is finite as gymnasium's checker wants.
"""

from __future__ import annotations

import functools
import math
import pickle
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

#: the ML1 environments registered as ``ML1-<name>``
ML1_ENVS = ("reach-v3", "push-v3", "pick-place-v3")
#: Meta-World's episode limit (its env raises ``ValueError`` on a step past it)
HORIZON = 500
#: the bound given to Meta-World's unbounded observation entries (metres, or quaternion components)
OBJECT_BOUND = 10.0
#: what to install when metaworld is missing
INSTALL_HINT = 'pip install "sb3-peril[metaworld]"'
#: the observation's goal slot, zero in ML1 (the goal is what a task hides)
GOAL_SLOT = slice(36, 39)


def ml1_env_id(env_name: str) -> str:
    """The registered id of an ML1 environment: ``"ML1-reach-v3"`` for ``"reach-v3"``."""
    return f"ML1-{env_name}"


#: the registered ids of the ML1 environments of :data:`ML1_ENVS`
ML1_IDS = tuple(ml1_env_id(name) for name in ML1_ENVS)


def import_metaworld() -> Any:
    """The ``metaworld`` module; an ``ImportError`` that says how to install it when it is missing."""
    try:
        import metaworld
    except ImportError as error:
        raise ImportError(
            f"the Meta-World environments need the metaworld package, which is not installed ({error}): {INSTALL_HINT}"
        ) from error
    return metaworld


@dataclass(frozen=True)
class MetaWorldTask:
    """One ML1 task: the environment's name and the random vector Meta-World's sampler drew for it (the object's
    start and the goal, 6 numbers for reach, push and pick-place).

    :param env_name: the ML1 environment, e.g. ``"reach-v3"``.
    :param rand_vec: Meta-World's ``rand_vec`` of the task.
    """

    env_name: str
    rand_vec: tuple[float, ...]

    def __post_init__(self) -> None:
        if not isinstance(self.env_name, str) or not self.env_name:
            raise ValueError(
                f"MetaWorldTask.env_name must be an ML1 environment name such as 'reach-v3', got {self.env_name!r}"
            )
        vector = tuple(float(v) for v in self.rand_vec)
        if not vector or not all(math.isfinite(v) for v in vector):
            raise ValueError(f"MetaWorldTask.rand_vec must hold finite numbers, got {self.rand_vec!r}")
        object.__setattr__(self, "rand_vec", vector)

    @property
    def goal(self) -> tuple[float, ...]:
        """The goal position (the last 3 numbers of ``rand_vec``)."""
        return self.rand_vec[-3:]


@functools.lru_cache(maxsize=16)
def ml1_tasks(env_name: str, seed: int) -> tuple[tuple[MetaWorldTask, ...], tuple[MetaWorldTask, ...]]:
    """ML1's training and test tasks of ``env_name`` for ``seed``, from Meta-World's own sampler."""
    benchmark = import_metaworld().ML1(env_name, seed=int(seed))

    def plain(tasks: list[Any]) -> tuple[MetaWorldTask, ...]:
        return tuple(MetaWorldTask(env_name, tuple(pickle.loads(t.data)["rand_vec"])) for t in tasks)

    return plain(benchmark.train_tasks), plain(benchmark.test_tasks)


class ML1Env(gym.Env[np.ndarray, np.ndarray]):
    """One ML1 environment with the package's task interface (module docstring).

    :param env_name: the ML1 environment, one of Meta-World's ``ML1.ENV_NAMES`` (registered: :data:`ML1_ENVS`).
    :raises ImportError: without metaworld, saying how to install it.
    :raises ValueError: for a name that is not an ML1 environment.
    """

    metadata = {"render_modes": [], "render_fps": 80}

    def __init__(self, env_name: str = "reach-v3") -> None:
        metaworld = import_metaworld()
        names = list(metaworld.ML1.ENV_NAMES)
        if env_name not in names:
            raise ValueError(
                f"env_name must be an ML1 environment of Meta-World, such as {', '.join(ML1_ENVS)}; got {env_name!r}"
            )
        self.env_name = env_name
        self._env_cls = metaworld.env_dict.ALL_V3_ENVIRONMENTS[env_name]
        self._world = self._env_cls()
        self._task_type = metaworld.types.Task
        self.action_space = spaces.Box(-1.0, 1.0, self._world.action_space.shape, np.float32)
        raw = self._world.observation_space
        low = np.where(np.isfinite(raw.low), raw.low, -OBJECT_BOUND).astype(np.float32)
        high = np.where(np.isfinite(raw.high), raw.high, OBJECT_BOUND).astype(np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        goal_space = self._world.goal_space
        self._goal_low, self._goal_high = np.asarray(goal_space.low), np.asarray(goal_space.high)
        reset_space = self._world._random_reset_space
        self._vector_low, self._vector_high = np.asarray(reset_space.low), np.asarray(reset_space.high)
        self._fixed_task: MetaWorldTask | None = None
        self._task: MetaWorldTask | None = None

    # ----------------------------------------------------------------- tasks
    def sample_tasks(self, n: int, rng: np.random.Generator | None = None) -> list[MetaWorldTask]:
        """ML1's training tasks, then its test tasks (100 in all), the first ``n``, for an ML1 seed drawn from ``rng``
        (the env's own ``np_random`` if ``None``).

        :raises ValueError: for ``n`` above 100.
        """
        if int(n) != n or n < 0:
            raise ValueError(f"n must be a non-negative integer, got {n!r}")
        generator = self.np_random if rng is None else rng
        train, test = ml1_tasks(self.env_name, int(generator.integers(2**31 - 1)))
        tasks = [*train, *test]
        if n > len(tasks):
            raise ValueError(f"n={n}: ML1 has {len(train)} training and {len(test)} test tasks of {self.env_name}")
        return tasks[: int(n)]

    def _check_task(self, task: Any) -> MetaWorldTask:
        if not isinstance(task, MetaWorldTask):
            raise TypeError(f"task must be a peril_envs.metaworld.MetaWorldTask, got {type(task).__name__}")
        if task.env_name != self.env_name:
            raise ValueError(f"this env is ML1's {self.env_name!r}, got a task of {task.env_name!r}")
        vector = np.asarray(task.rand_vec)
        if vector.shape != self._vector_low.shape or np.any(vector < self._vector_low) or np.any(vector > self._vector_high):
            raise ValueError(
                f"task.rand_vec {task.rand_vec} is not one of {self.env_name}'s ({self._vector_low.size} numbers within "
                f"{self._vector_low.tolist()} .. {self._vector_high.tolist()}); draw tasks with sample_tasks"
            )
        return task

    def set_task(self, task: MetaWorldTask | None) -> None:
        """Fix the task of every following reset (``None``: each reset draws one of ML1's training tasks).

        :raises TypeError: for another kind of task. :raises ValueError: for a task of another ML1 environment.
        """
        self._fixed_task = None if task is None else self._check_task(task)

    def get_task(self) -> MetaWorldTask | None:
        """The current task (``None`` before the first reset)."""
        return self._task

    @property
    def task(self) -> MetaWorldTask | None:
        return self._task

    def task_descriptor(self, task: MetaWorldTask | None = None) -> np.ndarray:
        """The goal of ``task`` (the current one if ``None``) scaled to [-1, 1] by the goal space, float32."""
        task = self._task if task is None else self._check_task(task)
        if task is None:
            raise RuntimeError("task_descriptor() needs a task: pass one, or reset the env first")
        middle, half = (self._goal_high + self._goal_low) / 2, (self._goal_high - self._goal_low) / 2
        return ((np.asarray(task.goal) - middle) / np.where(half > 0, half, 1.0)).astype(np.float32)

    @property
    def goal_position(self) -> np.ndarray:
        """The current task's goal in the world (privileged: for the scripted expert)."""
        return np.asarray(self._world._target_pos, dtype=np.float64)

    # ------------------------------------------------------------- episodes
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if options and "task" in options:
            self.set_task(options["task"])
        task = self._fixed_task
        if task is None:
            train, _ = ml1_tasks(self.env_name, 0)
            task = train[int(self.np_random.integers(len(train)))]
        if task != self._task:
            data = {"rand_vec": np.asarray(task.rand_vec), "env_cls": self._env_cls, "partially_observable": True}
            self._world.set_task(self._task_type(env_name=self.env_name, data=pickle.dumps(data)))
            self._task = task
        obs, info = self._world.reset()
        return obs.astype(np.float32), dict(info)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self._world.step(np.asarray(action, dtype=np.float32))
        success = float(info["success"])
        info["is_success"], info["sparse_reward"] = success > 0, success  # Meta-World makes a new dict every step
        return obs.astype(np.float32), float(reward), bool(terminated), bool(truncated), info

    def close(self) -> None:
        self._world.close()
        super().close()
