"""The task: what distinguishes one member of a task family from another.

A :class:`Task` is a frozen, hashable and picklable value. Environments of the package accept one through
``set_task`` (sticky across resets) or ``reset(options={"task": task})``; ``sample_tasks`` draws them from a
family's distribution and :func:`task_split` returns the fixed train/test lists used for meta-training and
meta-testing.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

#: Families of the package; ``Multi2D-v0`` accepts tasks of the four 2D ones.
FAMILIES_2D = ("Reach2D", "Peg2D", "Stick2D", "Key2D")
FAMILIES = (*FAMILIES_2D, "Reach3D")


@dataclass(frozen=True)
class Task:
    """One task of a family.

    :param family: name of the task family, one of :data:`FAMILIES` (other names serve envs of your own).
    :param goal: goal position ``G`` in the family's world frame (pixels for the 2D families, metres for Reach3D).
        For Peg2D it is the hole bottom, for Stick2D the extrusion base, for Key2D the slot bottom (the hinge).
    :param alpha: handle angle to reach (radians), Key2D only; 0 elsewhere.
    """

    family: str
    goal: tuple[float, ...]
    alpha: float = field(default=0.0)

    def __post_init__(self) -> None:
        if not isinstance(self.family, str) or not self.family:
            raise ValueError(f"Task.family must be a non-empty string such as one of {FAMILIES}, got {self.family!r}")
        goal = tuple(float(g) for g in self.goal)
        expected = {"Reach3D": 3}.get(self.family, 2 if self.family in FAMILIES_2D else len(goal))
        if len(goal) != expected or len(goal) == 0 or not np.all(np.isfinite(goal)):
            raise ValueError(f"Task.goal of a {self.family} task must hold {expected} finite numbers, got {self.goal!r}")
        if self.family in FAMILIES and self.family != "Key2D" and self.alpha != 0.0:
            raise ValueError(f"Task.alpha is only meaningful for Key2D tasks, got alpha={self.alpha} for {self.family}")
        object.__setattr__(self, "goal", goal)
        object.__setattr__(self, "alpha", float(self.alpha))


def _canonical_id(env_id: str) -> str:
    return env_id.split(":", 1)[1] if ":" in env_id else env_id


@functools.lru_cache(maxsize=64)
def _split(env_id: str, n_train: int, n_test: int, seed: int) -> tuple[tuple[Task, ...], tuple[Task, ...]]:
    import peril_envs  # noqa: F401  (registers the ids)

    env = gym.make(_canonical_id(env_id))
    try:
        tasks = env.unwrapped.sample_tasks(n_train + n_test, rng=np.random.default_rng(seed))  # type: ignore[attr-defined]
    finally:
        env.close()
    return tuple(tasks[:n_train]), tuple(tasks[n_train:])


def task_split(env_id: str, n_train: int = 40, n_test: int = 10, seed: int = 0) -> tuple[list[Task], list[Task]]:
    """Fixed, reproducible train and test task lists of an environment id.

    The same arguments always give the same tasks (on any machine): the tasks are drawn from the family's
    distribution with ``numpy.random.default_rng(seed)``.

    :param env_id: a registered id such as ``"Peg2D-v0"`` (``"peril_envs:Peg2D-v0"`` works too).
    :param n_train: number of meta-training tasks.
    :param n_test: number of held-out meta-test tasks.
    :param seed: seed of the draw.
    :return: ``(train_tasks, test_tasks)``
    """
    if n_train < 0 or n_test < 0:
        raise ValueError(f"n_train and n_test must be >= 0, got n_train={n_train}, n_test={n_test}")
    train, test = _split(_canonical_id(env_id), int(n_train), int(n_test), int(seed))
    return list(train), list(test)
