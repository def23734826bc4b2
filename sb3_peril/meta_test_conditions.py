"""Meta-test conditions: what the demonstrations of a test task show, and what counts as solving it.

The evaluation protocol (``PERIL.evaluate_tasks``, ``PERIL.adapt``, ``NoisyBC.evaluate_tasks``) takes
``condition``:

- ``"exact"`` (the default): demonstrations of the test task itself.
- ``"altered"``: the demonstrations are recorded on the task moved after the fact (the env's
  ``altered_task(task, rng)``, a valid task of the family drawn per trial from a seeded generator: Reach2D's goal
  60 px in a random direction, Peg2D's hole 60 px and Stick2D's extrusion 40 px along the wall, Key2D's angle alpha
  redrawn at least 0.3 rad away, Reach3D's goal 5 cm in a random direction), and the agent must solve the true
  task. The demonstrations then lead the agent to the wrong place, and only what it infers from its own rollouts
  can correct that.
- ``"truncated"``: each demonstration is cut before its first rewarded row: it shows the approach, not where it ends.
- ``"oracle"``: the reference of the two: demonstrations of the test task itself, as ``exact``.

Under every condition a rollout is solved at its first step whose ``info["is_success"]`` is true: what success means
is the env's to say (Key2D's is a turn held at alpha, since its handle can be swept past it).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from sb3_peril.demonstrations import Demonstrations

#: the accepted values of ``condition``
CONDITIONS = ("exact", "altered", "truncated", "oracle")


def check_condition(condition: Any, demos: Any = None) -> str:
    """``condition`` if it is one of :data:`CONDITIONS` and ``demos`` (what the caller was given) can serve it; else a
    ``ValueError`` naming the accepted values, or saying that ``"altered"`` records its demonstrations itself."""
    if not isinstance(condition, str) or condition not in CONDITIONS:
        raise ValueError(f"condition must be one of {', '.join(repr(c) for c in CONDITIONS)}, got {condition!r}")
    if condition == "altered" and demos is not None:
        raise ValueError(
            "condition='altered' records each trial's demonstrations on the moved task itself: pass demos=None "
            "(the given demonstrations show the true tasks)"
        )
    return condition


def truncated_before_reward(demos: Demonstrations) -> Demonstrations:
    """``demos`` with each demonstration cut before its first rewarded row (sparse reward > 0); a demonstration never
    rewarded is kept whole, and one rewarded from its first row keeps that row alone (a demonstration has at least
    one)."""
    assert demos.lengths is not None
    return dataclasses.replace(demos, lengths=truncated_lengths(demos.sparse_rewards, demos.lengths))


def truncated_lengths(sparse_rewards: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """The lengths ``[n]`` of ``n`` demonstrations (sparse rewards ``[n, H]``, ``lengths`` ``[n]``) cut before their
    first rewarded row: a demonstration never rewarded keeps its length, one rewarded from its first row keeps 1."""
    rewarded = (np.asarray(sparse_rewards) > 0) & (np.arange(sparse_rewards.shape[1])[None, :] < lengths[:, None])
    first = np.where(rewarded.any(axis=1), np.argmax(rewarded, axis=1), lengths)
    return np.maximum(first, 1)


def altered_task(env: gym.Env, task: Any, seed: int) -> Any:
    """The task the ``altered`` condition's demonstrations are recorded on for the trial seeded ``seed``: the env's
    ``altered_task(task, rng)`` with a generator of its own for the trial.

    :raises TypeError: for an env without ``altered_task``.
    """
    try:
        alter = env.get_wrapper_attr("altered_task")
    except AttributeError as error:
        raise TypeError(
            f"condition='altered' needs an env with altered_task(task, rng) (the peril_envs families have it); "
            f"{type(env.unwrapped).__name__} lacks it"
        ) from error
    return alter(task, np.random.default_rng(np.random.SeedSequence([int(seed), 0xA17E])))


def trial_demonstrations(
    env: gym.Env,
    task: Any,
    demos: Demonstrations | None,
    condition: str,
    generate: Callable[[Any], Demonstrations],
    seed: int,
) -> tuple[Demonstrations, Any]:
    """The demonstrations a trial under ``condition`` starts from, and the task they show.

    ``exact`` and ``oracle``: ``demos``. ``truncated``: ``demos`` cut before their first rewarded row. ``altered``:
    the demonstrations of :func:`altered_task` for the trial seeded ``seed`` (a given ``demos`` is refused, since it
    shows the true task). ``generate(task)`` makes the demonstrations of a task where none are given.

    :raises ValueError: for ``demos`` given under ``altered``, or an unknown condition.
    """
    if check_condition(condition, demos) == "altered":
        shown = altered_task(env, task, seed)
        return generate(shown), shown
    demos = generate(task) if demos is None else demos
    return (truncated_before_reward(demos) if condition == "truncated" else demos), task
