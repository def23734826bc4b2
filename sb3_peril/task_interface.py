"""What sb3_peril knows of an environment: the task interface.

An env of a task family implements ``set_task(task)`` and ``sample_tasks(n, rng)`` (``peril_envs.TaskEnv`` does),
and reports in ``info`` the sparse reward ``info["sparse_reward"]`` (0/1) and success ``info["is_success"]``; an env
that reports only one of them gets the other from it. Its episode limit is its spec's ``max_episode_steps``. Tasks
travel as plain data (``task_to_dict`` / ``task_from_dict``) in datasets, JSON reports and CSV files.

Every module of the package reads the task interface through these functions, so the rules live in one place.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from typing import Any

import gymnasium as gym

#: episode limit of an env whose spec has no ``max_episode_steps``
DEFAULT_EPISODE_LIMIT = 60


def set_task(env: gym.Env, task: Any) -> None:
    """Set the task of a (possibly wrapped) single env, through its wrappers (``TimeLimit`` has no ``set_task``)."""
    env.get_wrapper_attr("set_task")(task)


def sparse_reward(info: Mapping[str, Any]) -> float:
    """The step's sparse reward: ``info["sparse_reward"]``, else 1.0 when ``info["is_success"]``, else 0.0."""
    return float(info.get("sparse_reward", float(bool(info.get("is_success", False)))))


def is_success(info: Mapping[str, Any]) -> bool:
    """Whether the step succeeds: ``info["is_success"]``, else a positive ``info["sparse_reward"]``."""
    return bool(info.get("is_success", info.get("sparse_reward", 0.0) > 0))


def episode_limit(spec: Any, default: int = DEFAULT_EPISODE_LIMIT) -> int:
    """The episode limit of an env spec (``spec.max_episode_steps``; ``default`` without a spec or a limit)."""
    steps = getattr(spec, "max_episode_steps", None)
    return int(steps) if steps else int(default)


def task_to_dict(task: Any) -> dict[str, Any]:
    """A task as JSON-compatible fields (``family``, ``goal``, ``alpha`` for a :class:`peril_envs.Task`).

    :param task: a ``peril_envs.Task`` (or any dataclass of JSON-compatible fields).
    :raises TypeError: for anything else.
    """
    from peril_envs import Task

    if isinstance(task, Task):
        return {"family": task.family, "goal": [float(g) for g in task.goal], "alpha": float(task.alpha)}
    if dataclasses.is_dataclass(task) and not isinstance(task, type):
        fields = dataclasses.asdict(task)
        json.dumps(fields)  # raises TypeError if a field is not plain data
        return fields
    raise TypeError(f"task must be a peril_envs.Task or a dataclass of plain fields, got {type(task).__name__}")


def task_from_dict(fields: dict[str, Any]) -> Any:
    """Rebuild a :class:`peril_envs.Task` from :func:`task_to_dict`'s fields (other field sets come back as dicts).

    :param fields: the fields.
    """
    from peril_envs import Task

    if set(fields) == {"family", "goal", "alpha"}:
        return Task(str(fields["family"]), tuple(float(g) for g in fields["goal"]), float(fields["alpha"]))
    return dict(fields)
