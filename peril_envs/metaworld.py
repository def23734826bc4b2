"""Meta-World's ML1 task families and its ML10 benchmark as task environments of the package: ``ML1-reach-v3``,
``ML1-push-v3``, ``ML1-pick-place-v3`` and ``ML10-v3``.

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

``ML10-v3`` (:class:`ML10Env`) is the same over ML10's 15 environment classes: its training tasks are those of 10
classes and its test tasks those of 5 others, never seen in training. ``sample_tasks`` interleaves the classes (task
``i`` of every class before task ``i + 1`` of any), so that the first tasks of each split cover its classes evenly:
``train_tasks_per_class`` (5 registered: 50 training tasks) of each training class, then the test tasks. The task
descriptor is the task's ``rand_vec`` scaled, followed by a one-hot code of the class.

Observations are float32; Meta-World's unbounded entries (the objects' positions and quaternions) get the bound
+-:data:`OBJECT_BOUND`, far outside the table, so that the space is finite as gymnasium's checker wants.
"""

from __future__ import annotations

import functools
import math
import pickle
from collections.abc import Sequence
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
#: what to install when metaworld is missing: the extra from the package index, or from a source checkout
INSTALL_HINT = 'pip install "sb3-peril[metaworld]", or from a source checkout pip install -e ".[metaworld]"'
#: the registered id of ML10 (:class:`ML10Env`)
ML10_ID = "ML10-v3"
#: the training tasks of each class that the registered ``ML10-v3`` gives (50 in all, as ML1's split has)
ML10_TRAIN_TASKS_PER_CLASS = 5
#: the most numbers a task's ``rand_vec`` has in ML10's classes (3 or 6)
RAND_VEC_SIZE = 6
#: the training tasks of an ML1 environment (and as many test tasks)
ML1_TRAIN_TASKS = 50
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


def interleave(groups: Sequence[Sequence[MetaWorldTask]]) -> list[MetaWorldTask]:
    """The tasks of ``groups`` (one per class, of one length) class by class: task ``i`` of every group before task
    ``i + 1`` of any."""
    return [task for row in zip(*groups, strict=True) for task in row]


@functools.lru_cache(maxsize=4)
def ml10_tasks(seed: int) -> tuple[dict[str, tuple[MetaWorldTask, ...]], dict[str, tuple[MetaWorldTask, ...]]]:
    """ML10's training and test tasks for ``seed``, from Meta-World's own sampler, by class (in ML10's order of its
    training and of its test classes)."""
    benchmark = import_metaworld().ML10(seed=int(seed))

    def by_class(classes: Any, tasks: list[Any]) -> dict[str, tuple[MetaWorldTask, ...]]:
        return {
            name: tuple(MetaWorldTask(name, tuple(pickle.loads(t.data)["rand_vec"])) for t in tasks if t.env_name == name)
            for name in classes
        }

    return by_class(benchmark.train_classes, benchmark.train_tasks), by_class(benchmark.test_classes, benchmark.test_tasks)


class MetaWorldEnv(gym.Env[np.ndarray, np.ndarray]):
    """Meta-World environments of one or several classes behind the package's task interface (module docstring);
    :class:`ML1Env` (one class) and :class:`ML10Env` (ML10's 15) are the ones registered.

    Each class's Meta-World env is built when a task of it is first set (ML10's 15 hold about 450 MB together); their
    action and observation spaces are the same (Meta-World's 4 actions and 39 observations).

    :param env_names: the classes whose tasks the env takes; the first is built at once.
    """

    metadata = {"render_modes": [], "render_fps": 80}

    def __init__(self, env_names: Sequence[str]) -> None:
        metaworld = import_metaworld()
        self._env_classes = {name: metaworld.env_dict.ALL_V3_ENVIRONMENTS[name] for name in env_names}
        self._task_type = metaworld.types.Task
        self._worlds: dict[str, Any] = {}
        first = self._built(env_names[0])
        self.action_space = spaces.Box(-1.0, 1.0, first.action_space.shape, np.float32)
        raw = first.observation_space
        low = np.where(np.isfinite(raw.low), raw.low, -OBJECT_BOUND).astype(np.float32)
        high = np.where(np.isfinite(raw.high), raw.high, OBJECT_BOUND).astype(np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._world = first
        self._fixed_task: MetaWorldTask | None = None
        self._task: MetaWorldTask | None = None

    def _built(self, env_name: str) -> Any:
        if env_name not in self._worlds:
            self._worlds[env_name] = self._env_classes[env_name]()
        return self._worlds[env_name]

    @property
    def env_names(self) -> tuple[str, ...]:
        """The classes whose tasks the env takes."""
        return tuple(self._env_classes)

    @property
    def env_name(self) -> str:
        """The class of the current task (of the first class before the first reset)."""
        return self.env_names[0] if self._task is None else self._task.env_name

    # ----------------------------------------------------------------- tasks
    def training_tasks(self) -> list[MetaWorldTask]:
        """The tasks a reset draws from when no task is set (the training tasks of Meta-World's seed 0)."""
        raise NotImplementedError

    def _check_task(self, task: Any) -> MetaWorldTask:
        if not isinstance(task, MetaWorldTask):
            raise TypeError(f"task must be a peril_envs.metaworld.MetaWorldTask, got {type(task).__name__}")
        if task.env_name not in self._env_classes:
            names = ", ".join(repr(name) for name in self._env_classes)
            raise ValueError(f"this env takes tasks of Meta-World's {names}, got a task of {task.env_name!r}")
        reset_space = self._built(task.env_name)._random_reset_space
        vector, vector_low, vector_high = np.asarray(task.rand_vec), np.asarray(reset_space.low), np.asarray(reset_space.high)
        if vector.shape != vector_low.shape or np.any(vector < vector_low) or np.any(vector > vector_high):
            raise ValueError(
                f"task.rand_vec {task.rand_vec} is not one of {task.env_name}'s ({vector_low.size} numbers within "
                f"{vector_low.tolist()} .. {vector_high.tolist()}); draw tasks with sample_tasks"
            )
        return task

    def set_task(self, task: MetaWorldTask | None) -> None:
        """Fix the task of every following reset (``None``: each reset draws one of the training tasks).

        :raises TypeError: for another kind of task. :raises ValueError: for a task of another environment class.
        """
        self._fixed_task = None if task is None else self._check_task(task)

    def get_task(self) -> MetaWorldTask | None:
        """The current task (``None`` before the first reset)."""
        return self._task

    @property
    def task(self) -> MetaWorldTask | None:
        return self._task

    def task_descriptor(self, task: MetaWorldTask | None = None) -> np.ndarray:
        """The descriptor of ``task`` (the current one if ``None``), float32: :meth:`describe`'s."""
        task = self._task if task is None else self._check_task(task)
        if task is None:
            raise RuntimeError("task_descriptor() needs a task: pass one, or reset the env first")
        return self.describe(task)

    def describe(self, task: MetaWorldTask) -> np.ndarray:
        """A checked task's descriptor: its goal scaled to [-1, 1] by its class's goal space."""
        goal_space = self._built(task.env_name).goal_space
        low, high = np.asarray(goal_space.low), np.asarray(goal_space.high)
        middle, half = (high + low) / 2, (high - low) / 2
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
            tasks = self.training_tasks()
            task = tasks[int(self.np_random.integers(len(tasks)))]
        if task != self._task:
            self._world = self._built(task.env_name)
            env_cls = self._env_classes[task.env_name]
            data = {"rand_vec": np.asarray(task.rand_vec), "env_cls": env_cls, "partially_observable": True}
            self._world.set_task(self._task_type(env_name=task.env_name, data=pickle.dumps(data)))
            self._task = task
        obs, info = self._world.reset()
        return obs.astype(np.float32), dict(info)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self._world.step(np.asarray(action, dtype=np.float32))
        success = float(info["success"])
        info["is_success"], info["sparse_reward"] = success > 0, success  # Meta-World makes a new dict every step
        return obs.astype(np.float32), float(reward), bool(terminated), bool(truncated), info

    def close(self) -> None:
        for world in self._worlds.values():
            world.close()
        super().close()


class ML1Env(MetaWorldEnv):
    """One ML1 environment with the package's task interface (module docstring).

    :param env_name: the ML1 environment, one of Meta-World's ``ML1.ENV_NAMES`` (registered: :data:`ML1_ENVS`).
    :raises ImportError: without metaworld, saying how to install it.
    :raises ValueError: for a name that is not an ML1 environment.
    """

    def __init__(self, env_name: str = "reach-v3") -> None:
        names = list(import_metaworld().ML1.ENV_NAMES)
        if env_name not in names:
            raise ValueError(
                f"env_name must be an ML1 environment of Meta-World, such as {', '.join(ML1_ENVS)}; got {env_name!r}"
            )
        super().__init__([env_name])

    def sample_tasks(self, n: int, rng: np.random.Generator | None = None) -> list[MetaWorldTask]:
        """ML1's training tasks, then its test tasks (100 in all), the first ``n``, for an ML1 seed drawn from ``rng``
        (the env's own ``np_random`` if ``None``).

        :raises ValueError: for ``n`` above 100.
        """
        _check_count(n)
        generator = self.np_random if rng is None else rng
        train, test = ml1_tasks(self.env_name, int(generator.integers(2**31 - 1)))
        tasks = [*train, *test]
        if n > len(tasks):
            raise ValueError(f"n={n}: ML1 has {len(train)} training and {len(test)} test tasks of {self.env_name}")
        return tasks[: int(n)]

    def training_tasks(self) -> list[MetaWorldTask]:
        return list(ml1_tasks(self.env_name, 0)[0])

    @property
    def n_split_train_tasks(self) -> int:
        """How many training tasks ``sample_tasks`` gives before the test tasks (ML1's 50)."""
        return ML1_TRAIN_TASKS


class ML10Env(MetaWorldEnv):
    """Meta-World's ML10 with the package's task interface (module docstring): the tasks of its 10 training classes
    for meta-training, those of its 5 test classes for meta-test.

    :param train_tasks_per_class: the training tasks of each training class that ``sample_tasks`` gives before the
        test tasks (1 to ML10's 50): with ``n_train_tasks = 10 * train_tasks_per_class`` PERIL's split is ML10's own
        (its test tasks follow, 2 of each test class in the first 10).
    :raises ValueError: for a ``train_tasks_per_class`` outside 1..50.
    """

    def __init__(self, train_tasks_per_class: int = ML10_TRAIN_TASKS_PER_CLASS) -> None:
        whole = not isinstance(train_tasks_per_class, bool) and int(train_tasks_per_class) == train_tasks_per_class
        if not (whole and 1 <= train_tasks_per_class <= 50):
            raise ValueError(f"train_tasks_per_class must be an integer from 1 to 50, got {train_tasks_per_class!r}")
        self.train_tasks_per_class = int(train_tasks_per_class)
        classes = import_metaworld().env_dict.ML10_V3
        self.train_classes, self.test_classes = tuple(classes["train"]), tuple(classes["test"])
        super().__init__([*self.train_classes, *self.test_classes])

    def _split(self, seed: int) -> tuple[list[MetaWorldTask], list[MetaWorldTask]]:
        train, test = ml10_tasks(seed)
        return (
            interleave([tasks[: self.train_tasks_per_class] for tasks in train.values()]),
            interleave(list(test.values())),
        )

    def sample_tasks(self, n: int, rng: np.random.Generator | None = None) -> list[MetaWorldTask]:
        """``train_tasks_per_class`` training tasks of each training class, then ML10's test tasks (250), the classes
        interleaved in each, the first ``n``, for an ML10 seed drawn from ``rng`` (the env's own ``np_random`` if
        ``None``).

        :raises ValueError: for ``n`` above their number.
        """
        _check_count(n)
        generator = self.np_random if rng is None else rng
        train, test = self._split(int(generator.integers(2**31 - 1)))
        if n > len(train) + len(test):
            raise ValueError(
                f"n={n}: this ML10 env has {len(train)} training tasks (train_tasks_per_class="
                f"{self.train_tasks_per_class}) and {len(test)} test tasks"
            )
        return [*train, *test][: int(n)]

    def training_tasks(self) -> list[MetaWorldTask]:
        return self._split(0)[0]

    @property
    def n_split_train_tasks(self) -> int:
        """How many training tasks ``sample_tasks`` gives before the test tasks (10 x ``train_tasks_per_class``)."""
        return len(self.train_classes) * self.train_tasks_per_class

    def describe(self, task: MetaWorldTask) -> np.ndarray:
        """A checked task's descriptor: its ``rand_vec`` scaled to [-1, 1] by its class's sampler bounds and padded with
        zeros to :data:`RAND_VEC_SIZE`, then a one-hot code of its class among ML10's 15 (training classes first).
        (Not the goal alone, as ML1's: in the classes of 3 numbers, a drawer's or a door's, ``rand_vec`` is the
        object's start and the goal follows from it.)"""
        reset_space = self._built(task.env_name)._random_reset_space
        low, high = np.asarray(reset_space.low), np.asarray(reset_space.high)
        middle, half = (high + low) / 2, (high - low) / 2
        scaled = np.zeros(RAND_VEC_SIZE, np.float32)
        scaled[: low.size] = (np.asarray(task.rand_vec) - middle) / np.where(half > 0, half, 1.0)
        code = np.zeros(len(self.env_names), np.float32)
        code[self.env_names.index(task.env_name)] = 1.0
        return np.concatenate([scaled, code])


def _check_count(n: Any) -> None:
    if isinstance(n, bool) or int(n) != n or n < 0:
        raise ValueError(f"n must be a non-negative integer, got {n!r}")
