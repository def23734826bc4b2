"""What sb3_peril knows of an environment: the task interface.

An env of a task family implements ``set_task(task)`` and ``sample_tasks(n, rng)`` (``peril_envs.TaskEnv`` does),
and reports in ``info`` the sparse reward ``info["sparse_reward"]`` (0/1) and success ``info["is_success"]``; an env
that reports only one of them gets the other from it. An env whose tasks come as a fixed split (Meta-World's) gives
its training tasks first and may say how many with an attribute ``n_split_train_tasks``: PERIL warns when its
``n_train_tasks`` differs. Its episode limit is its spec's ``max_episode_steps``. Tasks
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


#: task types that :func:`task_from_dict` rebuilds, by class name (:func:`register_task_type`)
_TASK_TYPES: dict[str, type] = {}
#: the key under which :func:`task_to_dict` names a dataclass task's type
TYPE_KEY = "task_type"


def register_task_type(cls: type) -> type:
    """Let :func:`task_from_dict` rebuild tasks of the dataclass ``cls`` (its constructor must accept the JSON form of
    its fields: lists where it holds tuples); returns ``cls``, so that it serves as a class decorator.

    :raises TypeError: for a class that is not a dataclass.
    """
    if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
        raise TypeError(f"a task type must be a dataclass, got {cls!r}")
    _TASK_TYPES[cls.__name__] = cls
    return cls


def _known_task_types() -> dict[str, type]:
    """The package's task types (``peril_envs.TASK_TYPES``) and those registered, by class name."""
    from peril_envs import TASK_TYPES

    return {**{cls.__name__: cls for cls in TASK_TYPES}, **_TASK_TYPES}


def task_to_dict(task: Any) -> dict[str, Any]:
    """A task as JSON-compatible fields: ``family``, ``goal``, ``alpha`` for a :class:`peril_envs.Task`; a dataclass's
    fields and its class name under ``"task_type"`` for another task (one of ``peril_envs.TASK_TYPES``, or a type of
    your own, :func:`register_task_type`).

    :param task: a ``peril_envs.Task`` (or any dataclass of JSON-compatible fields).
    :raises TypeError: for anything else.
    """
    from peril_envs import Task

    if isinstance(task, Task):
        return {"family": task.family, "goal": [float(g) for g in task.goal], "alpha": float(task.alpha)}
    if dataclasses.is_dataclass(task) and not isinstance(task, type):
        fields = {**dataclasses.asdict(task), TYPE_KEY: type(task).__name__}
        json.dumps(fields)  # raises TypeError if a field is not plain data
        return fields
    raise TypeError(f"task must be a peril_envs.Task or a dataclass of plain fields, got {type(task).__name__}")


def task_from_dict(fields: dict[str, Any]) -> Any:
    """Rebuild a task from :func:`task_to_dict`'s fields: a :class:`peril_envs.Task`, a task of a known type
    (``"task_type"``); other field sets come back as dicts.

    :param fields: the fields.
    """
    from peril_envs import Task

    if set(fields) == {"family", "goal", "alpha"}:
        return Task(str(fields["family"]), tuple(float(g) for g in fields["goal"]), float(fields["alpha"]))
    cls = _known_task_types().get(str(fields.get(TYPE_KEY)))
    if cls is not None:
        return cls(**{name: value for name, value in fields.items() if name != TYPE_KEY})
    return dict(fields)
