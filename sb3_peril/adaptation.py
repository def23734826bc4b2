"""Meta-test adaptation (paper Algorithm 3) and the K-shot metrics of Table 1.

For a test task: the context starts as its ``k`` demonstrations; for ``r = 1..R``: draw ``z ~ q_phi(z|c)``, roll
out the policy ``pi(a|o, z)`` for one episode, add the trajectory to the context (true sparse rewards). The K-shot
of the task is the (0-based) index of its first successful rollout, ``inf`` if none; ``K = 0`` is zero-shot.

A rollout succeeds when ``info["is_success"]`` (or ``info["sparse_reward"] > 0``) holds at any step.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
import torch as th

from sb3_peril.demonstrations import Demonstrations, generate_demonstrations

if TYPE_CHECKING:
    from sb3_peril.peril.peril import PERIL


@dataclass
class AdaptationResult:
    """Result of adapting to one task.

    :param task: the task.
    :param returns: dense return of each rollout ``[R]``.
    :param successes: whether each rollout succeeded ``[R]``.
    :param latents: the ``z`` of each rollout ``[R, |z|]``.
    :param k_shot: index of the first successful rollout (``inf`` if none).
    """

    task: Any
    returns: np.ndarray
    successes: np.ndarray
    latents: np.ndarray
    k_shot: float
    lengths: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


def k_shot_of(successes: Sequence[bool]) -> float:
    """Index of the first ``True`` in ``successes``, ``inf`` if none."""
    hits = np.flatnonzero(np.asarray(successes, dtype=bool))
    return float(hits[0]) if len(hits) else float("inf")


def _set_task(env: gym.Env, task: Any) -> None:
    env.get_wrapper_attr("set_task")(task)


def _demos_for(model: PERIL, env: gym.Env, tasks: Sequence[Any], seed: int) -> list[Demonstrations]:
    return generate_demonstrations(
        env, tasks, model.n_demos, expert=model.expert, seed=model.demo_seed + 7919 + seed, cache_dir=model.demo_cache_dir
    )


def adapt(
    model: PERIL,
    task: Any,
    demos: Demonstrations | None = None,
    n_rollouts: int = 3,
    deterministic: bool = True,
    sample_latent: bool = True,
    env: gym.Env | None = None,
    seed: int | None = 0,
) -> AdaptationResult:
    """Adapt ``model`` to ``task`` (Algorithm 3).

    :param model: a (trained) PERIL model.
    :param task: the task.
    :param demos: its demonstrations (``None``: generated with the model's expert unless the model uses no
        demonstration context, e.g. PEARL).
    :param n_rollouts: number ``R`` of rollouts.
    :param deterministic: deterministic actions.
    :param sample_latent: draw ``z`` from the posterior (Algorithm 3); ``False`` uses its mean.
    :param env: a single env (default: a copy of the model's env).
    :param seed: seeds the rollouts' resets (``seed + r``) and the latent draws; ``None`` for unseeded.
    """
    if int(n_rollouts) != n_rollouts or n_rollouts < 1:
        raise ValueError(f"n_rollouts must be a positive integer, got {n_rollouts!r}")
    env = model.make_single_env() if env is None else env
    policy = model.policy
    policy.set_training_mode(False)
    if demos is None and model.use_demo_context:
        demos = _demos_for(model, env, [task], 0 if seed is None else seed)[0]
    if demos is not None:
        if not isinstance(demos, Demonstrations):
            raise TypeError(f"demos must be a sb3_peril.Demonstrations, got {type(demos).__name__}")
        demos.check(policy.obs_dim, policy.action_dim, name="demos")
    demo_rows = th.zeros((0, policy.transition_dim), device=policy.device)
    if demos is not None and model.use_demo_context:
        demo_rows = policy.as_context(demos, name="demos")
    explore_rows = demo_rows[:0]
    generator = th.Generator(device=policy.device)
    if seed is not None:
        generator.manual_seed(int(seed))
    _set_task(env, task)
    returns, successes, latents, lengths = [], [], [], []
    max_steps = int(model.max_episode_steps or 60)
    for r in range(int(n_rollouts)):
        with th.no_grad():
            mu, var = policy.posterior(policy.cap_context(demo_rows, explore_rows))
            if sample_latent:
                noise = th.randn(mu.shape, generator=generator, device=policy.device)
                z = mu + var.sqrt() * noise
            else:
                z = mu
        obs, _ = env.reset(seed=None if seed is None else int(seed) + r)
        rows, total, success, steps = [], 0.0, False, 0
        for _ in range(max_steps):
            with th.no_grad():
                obs_t = th.as_tensor(np.asarray(obs, dtype=np.float32), device=policy.device).unsqueeze(0)
                action = policy.actor(policy.actor_input(obs_t, z.unsqueeze(0)), deterministic=deterministic)
            scaled = action.cpu().numpy()[0]
            next_obs, reward, terminated, truncated, info = env.step(policy.unscale_action(scaled))
            sparse = float(info.get("sparse_reward", float(bool(info.get("is_success", False)))))
            success = success or bool(info.get("is_success", sparse > 0))
            rows.append(
                np.concatenate([np.asarray(obs, dtype=np.float32), scaled, [sparse], np.asarray(next_obs, dtype=np.float32)])
            )
            total += float(reward)
            steps += 1
            obs = next_obs
            if terminated or truncated:
                break
        # context update c <- c U tau (Algorithm 3, line 5)
        explore_rows = th.cat([explore_rows, policy.as_context(np.stack(rows))])
        returns.append(total)
        successes.append(success)
        latents.append(z.cpu().numpy())
        lengths.append(steps)
    return AdaptationResult(
        task=task,
        returns=np.asarray(returns),
        successes=np.asarray(successes, dtype=bool),
        latents=np.stack(latents),
        k_shot=k_shot_of(successes),
        lengths=np.asarray(lengths, dtype=np.int64),
    )


def summarize(results: Sequence[AdaptationResult]) -> dict[str, Any]:
    """K-min / K-mean / K-max, zero-shot rate and success within 3 rollouts over adaptation results.

    ``success_after_3`` is the fraction of tasks solved within their first 3 rollouts (``K < 3``);
    ``success_rate_per_rollout[r]`` the fraction of tasks whose rollout ``r`` succeeded.
    """
    if not results:
        raise ValueError("summarize needs at least one adaptation result")
    k = np.array([r.k_shot for r in results], dtype=np.float64)
    successes = np.stack([r.successes for r in results])
    return {
        "k_shots": k.tolist(),
        "k_min": float(k.min()),
        "k_mean": float(k.mean()),
        "k_max": float(k.max()),
        "zero_shot_rate": float(np.mean(k == 0)),
        "success_after_3": float(np.mean(k < 3)),
        "success_rate_per_rollout": successes.mean(axis=0).tolist(),
        "mean_return_per_rollout": np.stack([r.returns for r in results]).mean(axis=0).tolist(),
        "n_tasks": len(results),
        "results": list(results),
    }


def evaluate_tasks(
    model: PERIL,
    tasks: Sequence[Any] | None = None,
    demos: Sequence[Demonstrations] | dict[Any, Demonstrations] | None = None,
    n_rollouts: int = 10,
    deterministic: bool = True,
    sample_latent: bool = True,
    env: gym.Env | None = None,
    seed: int = 0,
) -> dict[str, Any]:
    """Adapt to each task and aggregate (see :func:`summarize`).

    :param tasks: the tasks (default: the model's test tasks).
    :param demos: one ``Demonstrations`` per task (list in order, or dict by task); ``None`` generates them.
    """
    tasks = list(model.test_tasks if tasks is None else tasks)
    if not tasks:
        raise ValueError("tasks: no tasks to evaluate (the model has no test tasks)")
    env = model.make_single_env() if env is None else env
    if isinstance(demos, dict):
        demo_list: list[Demonstrations | None] = [demos[t] for t in tasks]
    elif demos is not None:
        if len(demos) != len(tasks):
            raise ValueError(f"demos: expected one Demonstrations per task ({len(tasks)}), got {len(demos)}")
        demo_list = list(demos)
    elif model.use_demo_context:
        demo_list = list(_demos_for(model, env, tasks, seed))
    else:
        demo_list = [None] * len(tasks)
    results = [
        adapt(model, task, d, n_rollouts, deterministic, sample_latent, env, seed + 100 * i)
        for i, (task, d) in enumerate(zip(tasks, demo_list))
    ]
    return summarize(results)
