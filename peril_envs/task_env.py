"""The task interface shared by every environment of the package (``set_task``, ``sample_tasks``, ...).

Modelled on Meta-World's ``set_task`` and garage's ``sample_tasks``:

- ``sample_tasks(n, rng=None)`` draws tasks from the family's distribution (the env's own ``np_random`` if no rng);
- ``set_task(task)`` fixes the task for all following resets (SB3's auto-reset keeps it); ``set_task(None)`` returns
  to the default, where each ``reset()`` draws a fresh task from ``np_random`` (so a seeded reset is reproducible);
- ``reset(options={"task": task})`` sets the task and resets in one call;
- ``get_task()`` / ``task`` tell the current task.

``step()`` and ``render()`` before the first ``reset()`` raise :class:`ResetNeeded` (``step()`` also after a
``set_task``), as gymnasium's ``OrderEnforcing`` wrapper does; ``render()`` without a render mode warns and returns
``None``.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from typing import Any

import gymnasium as gym
import numpy as np

from peril_envs.tasks import Task


class ResetNeeded(gym.error.ResetNeeded, RuntimeError):
    """``step()`` or ``render()`` called before ``reset()``: gymnasium's error, and a ``RuntimeError`` too."""


class TaskEnv(gym.Env[np.ndarray, np.ndarray]):
    """Base class of the package's environments: owns the task bookkeeping, subclasses own the world.

    Subclasses set :attr:`families`, and implement :meth:`_draw_task`, :meth:`task_descriptor` and
    :meth:`_reset_world` (build the world of the current task, return the first observation and info).
    """

    #: the task families this env accepts
    families: tuple[str, ...] = ()

    def __init__(self) -> None:
        self._fixed_task: Task | None = None
        self._task: Task | None = None
        self._needs_reset = True

    # ----------------------------------------------------------------- tasks
    @abstractmethod
    def _draw_task(self, rng: np.random.Generator, index: int | None = None) -> Task:
        """Draw one task of the family; ``index`` is its position in a ``sample_tasks`` batch (``None`` at a reset)."""

    @abstractmethod
    def task_descriptor(self, task: Task | None = None) -> np.ndarray:
        """Normalised goal of ``task`` (the current task if ``None``), a new float32 array."""

    def sample_tasks(self, n: int, rng: np.random.Generator | None = None) -> list[Task]:
        """Draw ``n`` tasks from the family's distribution.

        :param n: number of tasks.
        :param rng: generator to draw with; the env's own ``np_random`` if ``None``.
        """
        if int(n) != n or n < 0:
            raise ValueError(f"n must be a non-negative integer, got {n!r}")
        generator = self.np_random if rng is None else rng
        return [self._draw_task(generator, i) for i in range(int(n))]

    def _check_task(self, task: Any) -> Task:
        if not isinstance(task, Task):
            raise TypeError(f"task must be a peril_envs.Task, got {type(task).__name__}")
        if task.family not in self.families:
            raise ValueError(
                f"{type(self).__name__} accepts tasks of the family {' / '.join(self.families)}, "
                f"got a task of the family {task.family}"
            )
        return task

    def set_task(self, task: Task | None) -> None:
        """Fix the task for every following reset (takes effect at the next ``reset``).

        :param task: a task of one of :attr:`families`, or ``None`` to draw a new task at each reset.
        """
        self._fixed_task = None if task is None else self._check_task(task)
        self._needs_reset = True

    def get_task(self) -> Task:
        """The task of the current episode (or the task set for the next one)."""
        task = self._fixed_task if self._needs_reset and self._fixed_task is not None else self._task
        if task is None:
            raise RuntimeError(f"{type(self).__name__} has no task yet: call set_task(task) or reset() first")
        return task

    @property
    def task(self) -> Task | None:
        """The current task, ``None`` before any ``set_task`` or ``reset``."""
        try:
            return self.get_task()
        except RuntimeError:
            return None

    # ------------------------------------------------------------ episodes
    @abstractmethod
    def _reset_world(self, task: Task) -> tuple[np.ndarray, dict[str, Any]]:
        """Build the world of ``task`` with a random initial pose (from ``np_random``)."""

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset; ``options={"task": task}`` sets the task first (sticky, as ``set_task``)."""
        super().reset(seed=seed)
        if options and "task" in options:
            self.set_task(options["task"])
        task = self._fixed_task if self._fixed_task is not None else self._draw_task(self.np_random)
        self._task = task
        obs, info = self._reset_world(task)
        self._needs_reset = False
        return obs, info

    def _check_can_step(self) -> None:
        if self._needs_reset:
            raise ResetNeeded(f"{type(self).__name__}: call reset() before step() (and after set_task())")

    def _can_render(self) -> bool:
        """Whether ``render()`` should draw a frame: ``False`` (with a warning) without a render mode.

        :raises ResetNeeded: with a render mode, before the first ``reset()`` (or after ``close()``).
        """
        if self.render_mode is None:
            gym.logger.warn(
                f"{type(self).__name__}.render() called without a render_mode; make the env with render_mode='rgb_array'"
            )
            return False
        if not self._has_world():
            raise ResetNeeded(f"{type(self).__name__}: call reset() before render()")
        return True

    def _has_world(self) -> bool:
        """Whether a ``reset()`` has built the world (and ``close()`` has not released it since)."""
        return self._task is not None

    @staticmethod
    def _checked_action(action: Any) -> tuple[float, float, float]:
        """The 3 components of ``action``, or a ``ValueError`` naming it when it is not 3 finite numbers."""
        if type(action) is np.ndarray and action.shape == (3,) and action.dtype.kind == "f":
            ax, ay, az = action.tolist()  # the usual case, fast
        else:
            try:
                ax, ay, az = (float(v) for v in np.asarray(action).reshape(3))
            except (ValueError, TypeError) as error:
                raise ValueError(f"action must hold 3 numbers, got {action!r}") from error
        if not (math.isfinite(ax) and math.isfinite(ay) and math.isfinite(az)):
            raise ValueError(f"action must be finite, got {action!r}")
        return ax, ay, az
