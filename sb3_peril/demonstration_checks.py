"""What every consumer of demonstrations checks before it uses them: that they are of the task and the env they are
used for, and that their actions lie in the env's action space.

A :class:`~sb3_peril.demonstrations.Demonstrations` records its ``task`` and ``env_id``. Demonstrations are matched
to tasks by position (a list) or by key (a dict), so a list in another order, demonstrations of another split or of
another family would otherwise be used silently: :func:`check_demonstrations_for` refuses them, naming both tasks.
Demonstrations whose task is ``None`` (built from arrays) pass the task check; their env id is checked when known.
A deliberate mismatch (demonstrations of another task on purpose) is asked for with ``allow_task_mismatch=True``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from sb3_peril.demonstrations import Demonstrations

#: how far (in units of the action range) a demonstrated action may lie outside the action space (float rounding)
ACTION_TOLERANCE = 1e-5


def canonical_env_id(env_id: str | None) -> str | None:
    """``env_id`` without its module prefix (``peril_envs:Peg2D-v0`` -> ``Peg2D-v0``); ``None`` stays ``None``.

    :param env_id: an environment id.
    """
    return None if env_id is None else str(env_id).split(":")[-1]


def env_id_of(env: Any) -> str | None:
    """The id of an env's spec (``None`` without a spec).

    :param env: a gymnasium env.
    """
    return getattr(getattr(env, "spec", None), "id", None)


def demonstrations_by_task(demos: Any, tasks: Sequence[Any], name: str, what: str) -> list[tuple[str, Any]]:
    """The demonstrations given for ``tasks``, in their order, each with how messages name it (``name[i]`` or
    ``name[task]``): from a list in the order of the tasks or a dict by task.

    :param demos: what the caller was given.
    :param tasks: the tasks.
    :param name: how the caller's argument is named in messages (e.g. ``demos``).
    :param what: what a task is, for messages (e.g. ``training task``).
    :raises TypeError: for a single ``Demonstrations``, a dataset id or path (naming how to load it), or another
        container.
    :raises ValueError: for a task missing from a dict, or a list of another length.
    """
    if isinstance(demos, (str, os.PathLike)):
        raise TypeError(
            f"{name} must hold Demonstrations objects, got the string {str(demos)!r}; for a Minari dataset, load it "
            f"first: demos = sb3_peril.minari_demos.load_demonstrations({str(demos)!r}, env_id=<env id>) and pass "
            f"{name}=demos with train_tasks=[d.task for d in demos] (for PERIL) or {name}=demos (for the tasks the "
            "dataset holds); the zoo's classes (sb3_peril.zoo.ZOO_ALGOS, YAML key demonstrations: <dataset id>) load "
            "the id themselves"
        )
    if isinstance(demos, Demonstrations):
        raise TypeError(
            f"{name} must hold one Demonstrations per {what} ({len(tasks)} {what}s), as a list in the order of the "
            f"{what}s or a dict by task, got a single Demonstrations: pass [{name}] with one task"
        )
    if isinstance(demos, dict):
        missing = [t for t in tasks if t not in demos]
        if missing:
            raise ValueError(f"{name}: no Demonstrations for {len(missing)} of the {what}s, e.g. {missing[0]!r}")
        return [(f"{name}[{t!r}]", demos[t]) for t in tasks]
    if isinstance(demos, (list, tuple)):
        if len(demos) != len(tasks):
            raise ValueError(f"{name}: expected one Demonstrations per {what} ({len(tasks)}), got {len(demos)}")
        return [(f"{name}[{i}]", d) for i, d in enumerate(demos)]
    raise TypeError(
        f"{name} must be a list of Demonstrations (one per {what}, in order) or a dict task -> Demonstrations, got "
        f"{type(demos).__name__}"
    )


def check_demonstrations_for(
    demos: Any,
    task: Any,
    name: str,
    env_id: str | None = None,
    action_space: Any = None,
    allow_task_mismatch: bool | None = False,
) -> Demonstrations:
    """``demos``, checked to be a :class:`Demonstrations` of ``task`` recorded on ``env_id``, with actions in
    ``action_space``.

    :param demos: the demonstrations.
    :param task: the task they are used for.
    :param name: how the caller's argument is named in messages (e.g. ``demos[2]``).
    :param env_id: the id of the env they are used on (``None``: unknown, not checked).
    :param action_space: a Box action space (``None``: not checked).
    :param allow_task_mismatch: accept demonstrations of another task (a deliberate mismatch); ``None``: refuse them
        without pointing to that argument (for a caller that has none).
    :raises TypeError: if ``demos`` is not a ``Demonstrations``.
    :raises ValueError: naming ``name`` for another task, another env or actions outside the action space.
    """
    if not isinstance(demos, Demonstrations):
        raise TypeError(f"{name} must be a sb3_peril.Demonstrations, got {type(demos).__name__}")
    recorded, used = canonical_env_id(demos.env_id), canonical_env_id(env_id)
    if recorded is not None and used is not None and recorded != used:
        raise ValueError(f"{name}: demonstrations recorded on {demos.env_id!r}, used on the environment {env_id!r}")
    if demos.task is not None and not allow_task_mismatch and demos.task != task:
        hint = "" if allow_task_mismatch is None else " (allow_task_mismatch=True uses them anyway, on purpose)"
        raise ValueError(
            f"{name}: demonstrations of the task {demos.task!r} given for the task {task!r}; demonstrations are "
            f"matched to tasks by position in a list or by key in a dict{hint}"
        )
    if action_space is not None:
        check_actions(demos, np.asarray(action_space.low), np.asarray(action_space.high), name)
    return demos


def check_actions(demos: Demonstrations, low: np.ndarray, high: np.ndarray, name: str) -> None:
    """Check that every demonstrated action (padding excluded) lies in ``[low, high]``, in the env's units.

    :param demos: the demonstrations.
    :param low: the action space's lower bounds.
    :param high: the action space's upper bounds.
    :param name: how the caller's argument is named in messages.
    :raises ValueError: naming ``name``, the bounds and the first action outside them.
    """
    assert demos.lengths is not None
    low, high = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
    if low.shape != (demos.action_dim,):
        return  # a width mismatch is Demonstrations.check's to report
    slack = ACTION_TOLERANCE * np.maximum(high - low, 1.0)
    valid = np.arange(demos.horizon)[None, :] < demos.lengths[:, None]
    outside = valid & np.any((demos.actions < low - slack) | (demos.actions > high + slack), axis=-1)
    if outside.any():
        j, t = (int(i) for i in np.argwhere(outside)[0])
        raise ValueError(
            f"{name}: demonstration actions must lie in the action space, from {low.tolist()} to {high.tolist()} "
            f"(in the env's units); demonstration {j} has {demos.actions[j, t].tolist()} at step {t} "
            f"({int(outside.sum())} actions outside)"
        )
