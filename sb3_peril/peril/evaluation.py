"""The evaluation protocol of meta-test adaptation and the K-shot metrics of Table 1.

:func:`evaluate_tasks` runs ``n_trials`` independent adaptation trials (:mod:`sb3_peril.peril.adaptation`, Algorithm
3) on every task, each seeded on its own, up to ``n_envs`` of them side by side, and :func:`summarize` aggregates
their K-shots: the (0-based) index of a trial's first successful rollout, ``inf`` if none.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from sb3_peril.demonstration_checks import check_demonstrations_for, demonstrations_by_task
from sb3_peril.demonstrations import Demonstrations
from sb3_peril.meta_test_conditions import check_condition
from sb3_peril.peril.adaptation import (
    AdaptableModel,
    AdaptationResult,
    adaptation_env_id,
    checked_schedule,
    demos_from_expert,
    model_belief,
    model_deterministic,
    model_particle_bank,
    new_trial,
    run_trials,
)

#: the most trials :func:`evaluate_tasks` runs side by side by default (its ``n_envs``): at one trial a step, the
#: policy's forward pass and its tensor conversions cost more than the env's step (benchmarks/bench_evaluation.py)
PARALLEL_TRIALS = 16


def summarize(results: Sequence[AdaptationResult]) -> dict[str, Any]:
    """K-shot metrics over adaptation trials (one :class:`~sb3_peril.peril.adaptation.AdaptationResult` per trial).

    ``k_mean`` is the mean K-shot, ``inf`` as soon as one trial never succeeds (as the paper's Table 1 counts it);
    ``k_mean_capped`` counts a trial that never succeeds as ``R`` (the number of rollouts), and ``unsolved_rate`` is
    the fraction of such trials. ``success_after_3`` is the fraction of trials solved within their first 3 rollouts
    (``K < 3``); ``success_rate_per_rollout[r]`` the fraction of trials whose rollout ``r`` succeeded.
    """
    if not results:
        raise ValueError("summarize needs at least one adaptation result")
    k = np.array([r.k_shot for r in results], dtype=np.float64)
    successes = np.stack([r.successes for r in results])
    n_rollouts = successes.shape[1]
    return {
        "k_shots": k.tolist(),
        "k_min": float(k.min()),
        "k_mean": float(k.mean()),
        "k_max": float(k.max()),
        "k_mean_capped": float(np.minimum(k, n_rollouts).mean()),
        "unsolved_rate": float(np.mean(np.isinf(k))),
        "zero_shot_rate": float(np.mean(k == 0)),
        "success_after_3": float(np.mean(k < 3)),
        "success_rate_per_rollout": successes.mean(axis=0).tolist(),
        "mean_return_per_rollout": np.stack([r.returns for r in results]).mean(axis=0).tolist(),
        "n_tasks": len({id(r.task) for r in results}) if results else 0,
        "n_trials": len(results),
        "results": list(results),
    }


def demonstrations_per_task(
    tasks: list[Any],
    demos: Any,
    env: gym.Env,
    env_id: str | None,
    allow_task_mismatch: bool = False,
) -> list[Demonstrations] | None:
    """One :class:`Demonstrations` per task from ``demos`` (a list in the order of ``tasks``, a dict by task, or
    ``None``), each checked against its task, ``env_id`` and the env's action space before anything runs.

    :param tasks: the tasks.
    :param demos: the demonstrations given for them.
    :param env: the env they are used on.
    :param env_id: its id (``None``: unknown).
    :param allow_task_mismatch: accept demonstrations of other tasks (a deliberate mismatch).
    :raises TypeError: for one ``Demonstrations`` or another container.
    :raises ValueError: for a missing task, a wrong count, or demonstrations of another task or env.
    """
    if demos is None:
        return None
    named = demonstrations_by_task(demos, tasks, "demos", "task")
    return [
        check_demonstrations_for(d, task, name, env_id, env.action_space, allow_task_mismatch)
        for (name, d), task in zip(named, tasks)
    ]


def _demo_list(
    model: AdaptableModel,
    env: gym.Env,
    tasks: list[Any],
    demos: Sequence[Demonstrations] | dict[Any, Demonstrations] | None,
    seed: int,
    allow_task_mismatch: bool = False,
) -> list[Demonstrations | None]:
    checked = demonstrations_per_task(tasks, demos, env, adaptation_env_id(model, env), allow_task_mismatch)
    if checked is not None:
        return list(checked)
    if model.use_demo_context:
        return list(demos_from_expert(model, env, tasks, seed))
    return [None] * len(tasks)


def evaluate_tasks(
    model: AdaptableModel,
    tasks: Sequence[Any] | None = None,
    demos: Sequence[Demonstrations] | dict[Any, Demonstrations] | None = None,
    n_rollouts: int = 10,
    deterministic: bool | None = None,
    latent_schedule: str | None = None,
    env: gym.Env | None = None,
    seed: int = 0,
    n_trials: int = 1,
    frozen: bool = False,
    allow_task_mismatch: bool = False,
    condition: str = "exact",
    std_scale: float = 1.0,
    belief: str | None = None,
    n_envs: int | None = None,
) -> dict[str, Any]:
    """``n_trials`` independent adaptation trials per task, aggregated (see :func:`summarize`); each is a trial of
    :func:`~sb3_peril.peril.adaptation.adapt`, whose arguments of the same names mean the same here.

    Every rollout of a trial starts from the same pose; each trial has its own (seed ``seed + 100 * task + trial``).
    Up to ``n_envs`` trials run side by side, each in its own env (:meth:`~sb3_peril.PERIL.make_eval_envs`): their
    rollouts step together, with one forward pass of the policy over them at each step.

    :param tasks: the tasks (default: the model's test tasks).
    :param demos: one ``Demonstrations`` per task (list in order, or dict by task); ``None`` generates them.
    :param deterministic: act on the actor's mean (``None``: the model's option ``adaptation_actions``; as ``adapt``).
    :param n_trials: trials per task.
    :param frozen: keep every trial's context at the demonstrations (as ``adapt``).
    :param allow_task_mismatch: use demonstrations that record other tasks than those they are given for (a
        deliberate mismatch); by default each must record its task, so a list in another order is refused.
    :param condition: ``"exact"``, ``"altered"`` (``demos`` must be ``None``) or ``"truncated"`` (as ``adapt``); the
        summary records it.
    :param std_scale: factor on the posterior's std in the latent draws (as ``adapt``).
    :param belief: ``"posterior"``, ``"particles"`` or ``None`` for the model's (as ``adapt``); the summary records
        the belief adapted with.
    :param n_envs: most trials run side by side (``None``: :data:`PARALLEL_TRIALS`, or 1 with ``env`` given, the one
        env they then share).
    :raises ValueError: before any rollout, for demonstrations of another task or env, or a particle belief the model
        cannot have (as ``adapt``).
    """
    tasks = list(model.test_tasks if tasks is None else tasks)
    if not tasks:
        raise ValueError("tasks: no tasks to evaluate (the model has no test tasks)")
    width = _side_by_side(n_trials, env, n_envs)
    schedule = checked_schedule(model, n_rollouts, std_scale, condition, latent_schedule)
    acting_on_mean = model_deterministic(model, deterministic)
    given_env, env = env, model.make_single_env() if env is None else env
    belief = model_belief(model, belief)
    bank = model_particle_bank(model) if belief == "particles" and not frozen else None
    trials = _seeded_trials(model, env, tasks, demos, seed, n_trials, allow_task_mismatch, condition)
    n_chunks = -(-len(trials) // width)  # the trials split evenly over the fewest chunks of at most n_envs
    envs = [given_env] if given_env is not None else model.make_eval_envs(-(-len(trials) // n_chunks))
    results: list[AdaptationResult] = []
    for chunk in np.array_split(np.arange(len(trials)), n_chunks):
        starts = zip(envs, [trials[j] for j in chunk])
        running = [new_trial(model, e, task, d, s, allow_task_mismatch, condition, bank) for e, (task, d, s) in starts]
        run_trials(model, running, int(n_rollouts), acting_on_mean, schedule, frozen, float(std_scale))
        results.extend(trial.result() for trial in running)
    return _recorded(summarize(results), len(tasks), condition, belief, frozen, acting_on_mean)


def _recorded(
    summary: dict[str, Any], n_tasks: int, condition: str, belief: str, frozen: bool, acting_on_mean: bool
) -> dict[str, Any]:
    """``summary`` (of :func:`summarize`) with what :func:`evaluate_tasks` ran: its number of tasks, the meta-test
    condition, the belief adapted with (the posterior's when ``frozen``, whose trials take its path whatever the
    belief) and whether the actions were the actor's mean (``"mean"``) or drawn (``"sample"``)."""
    summary["n_tasks"] = n_tasks
    summary["condition"] = condition
    summary["belief"] = "posterior" if frozen else belief
    summary["actions"] = "mean" if acting_on_mean else "sample"
    return summary


def _side_by_side(n_trials: int, env: gym.Env | None, n_envs: int | None) -> int:
    """The most trials :func:`evaluate_tasks` runs side by side: ``n_envs``, :data:`PARALLEL_TRIALS` for ``None``,
    1 in the one ``env`` given.

    :raises ValueError: for ``n_trials`` or ``n_envs`` not a positive integer, or ``n_envs`` > 1 with ``env``.
    """
    if int(n_trials) != n_trials or n_trials < 1:
        raise ValueError(f"n_trials must be a positive integer, got {n_trials!r}")
    if env is not None and n_envs not in (None, 1):
        raise ValueError(f"n_envs must be 1 (or None) when env is given (the trials can only share that env), got {n_envs!r}")
    width = 1 if env is not None else PARALLEL_TRIALS if n_envs is None else n_envs
    if isinstance(width, bool) or not isinstance(width, (int, np.integer)) or width < 1:
        raise ValueError(f"n_envs must be a positive integer, got {n_envs!r}")
    return int(width)


def _seeded_trials(
    model: AdaptableModel,
    env: gym.Env,
    tasks: list[Any],
    demos: Sequence[Demonstrations] | dict[Any, Demonstrations] | None,
    seed: int,
    n_trials: int,
    allow_task_mismatch: bool,
    condition: str,
) -> list[tuple[Any, Demonstrations | None, int]]:
    """The trials of :func:`evaluate_tasks` in order, ``n_trials`` per task: each its task, its demonstrations
    (checked, or generated; ``None`` under ``"altered"``, which draws them at the trial) and its seed
    (``seed + 100 * task + trial``)."""
    if check_condition(condition, demos) == "altered":
        demo_list: list[Demonstrations | None] = [None] * len(tasks)
    else:
        demo_list = _demo_list(model, env, tasks, demos, seed, allow_task_mismatch)
    return [(task, d, seed + 100 * i + t) for i, (task, d) in enumerate(zip(tasks, demo_list)) for t in range(int(n_trials))]
