"""Meta-test adaptation (Algorithm 3) and the evaluation protocol: trials from one start pose, the latent schedules,
the frozen-posterior ablation, and the K-shot summary."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from point_tasks import tiny_peril

from sb3_peril import PERIL, AdaptationResult
from sb3_peril.demonstrations import generate_demonstrations
from sb3_peril.peril.evaluation import summarize


@pytest.fixture(scope="module")
def model() -> PERIL:
    trained = tiny_peril()
    trained.learn()
    return trained


class ResetRecorder(gym.Wrapper):
    """Records the first observation of every episode."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.starts: list[np.ndarray] = []

    def reset(self, **kwargs: Any) -> Any:
        obs, info = self.env.reset(**kwargs)
        self.starts.append(np.array(obs))
        return obs, info


def test_adapt_and_evaluate_tasks(model: PERIL) -> None:
    result = model.adapt(model.test_tasks[0], n_rollouts=3, latent_schedule="mean")
    assert result.returns.shape == (3,) and result.successes.shape == (3,)
    assert result.latents.shape == (3, model.latent_dim)
    # each rollout joins the context, so the posterior mean the next one acts on moves (equal when frozen)
    assert not np.allclose(result.latents[1:], result.latents[:1])
    metrics = model.evaluate_tasks(n_rollouts=2)
    for key in ("k_min", "k_mean", "k_max", "zero_shot_rate", "success_after_3", "success_rate_per_rollout"):
        assert key in metrics
    assert metrics["n_tasks"] == 3
    with pytest.raises(ValueError, match="n_rollouts"):
        model.adapt(model.test_tasks[0], n_rollouts=0)


def test_every_rollout_of_a_trial_starts_from_the_trials_pose(model: PERIL) -> None:
    task = model.test_tasks[0]
    env = ResetRecorder(gym.make(model.env_id))
    env.unwrapped.set_task(task)  # type: ignore[attr-defined]
    demos = generate_demonstrations(env, [task], model.n_demos, expert=model.expert, seed=2)
    env.starts.clear()
    model.evaluate_tasks([task], demos, n_rollouts=3, env=env, seed=4, n_trials=2)
    starts = np.stack(env.starts)  # [trials x rollouts, |o|]
    assert len(starts) == 6
    np.testing.assert_array_equal(starts[:3], np.repeat(starts[:1], 3, axis=0))
    np.testing.assert_array_equal(starts[3:], np.repeat(starts[3:4], 3, axis=0))
    assert not np.array_equal(starts[0], starts[3])  # each trial has its own pose


@pytest.mark.parametrize("frozen", [False, True])
def test_trials_run_side_by_side_give_what_they_give_one_at_a_time(model: PERIL, frozen: bool) -> None:
    # 3 tasks x 2 trials in 2 chunks of 3 side by side: each trial keeps its own env, context, latent draws and
    # action noise (a trial given another's would change its returns and latents)
    kwargs: dict[str, Any] = {"n_rollouts": 3, "n_trials": 2, "seed": 5, "latent_schedule": "sample", "frozen": frozen}
    alone = model.evaluate_tasks(n_envs=1, **kwargs)["results"]
    side = model.evaluate_tasks(n_envs=4, **kwargs)["results"]
    assert len(side) == len(alone) == 6
    for a, b in zip(alone, side, strict=True):
        assert a.task == b.task
        np.testing.assert_array_equal(a.successes, b.successes)
        np.testing.assert_allclose(a.returns, b.returns, rtol=1e-4, atol=1e-4)
        np.testing.assert_allclose(a.latents, b.latents, rtol=1e-4, atol=1e-5)
    assert not np.allclose(side[0].returns, side[1].returns)  # the two trials of a task differ
    single = model.adapt(model.test_tasks[1], n_rollouts=3, seed=5 + 100 + 1, latent_schedule="sample", frozen=frozen)
    np.testing.assert_allclose(single.returns, side[3].returns, rtol=1e-4, atol=1e-4)
    assert len(model.make_eval_envs(3)) == 3 and model.make_eval_envs(3)[0] is model.make_single_env()


def test_n_envs_is_a_positive_integer_and_one_with_a_given_env(model: PERIL) -> None:
    for bad in (0, -1, 2.5, True):
        with pytest.raises(ValueError, match=f"n_envs must be a positive integer, got {bad!r}"):
            model.evaluate_tasks(n_rollouts=1, n_envs=bad)
    with pytest.raises(ValueError, match="n_envs must be 1 \\(or None\\) when env is given"):
        model.evaluate_tasks(n_rollouts=1, env=model.make_single_env(), n_envs=2)


def test_frozen_posterior_keeps_the_latent_and_adapting_moves_it(model: PERIL) -> None:
    task = model.test_tasks[0]
    frozen = model.adapt(task, n_rollouts=3, latent_schedule="mean", frozen=True, seed=1)
    np.testing.assert_array_equal(frozen.latents, np.repeat(frozen.latents[:1], 3, axis=0))
    adapting = model.adapt(task, n_rollouts=3, latent_schedule="mean", seed=1)
    np.testing.assert_array_equal(adapting.latents[0], frozen.latents[0])  # the same demonstration posterior first
    assert not np.allclose(adapting.latents[1], adapting.latents[0])  # then the rollout joined the context


def test_explore_schedule_acts_on_the_demonstrations_posterior_mean_first(model: PERIL) -> None:
    task = model.test_tasks[1]
    env = model.make_single_env()
    env.unwrapped.set_task(task)  # type: ignore[attr-defined]
    demos = generate_demonstrations(env, [task], model.n_demos, expert=model.expert, seed=2)[0]
    result = model.adapt(task, demos, n_rollouts=2, latent_schedule="explore", seed=3)
    with th.no_grad():
        mean, _ = model.policy.posterior(model.policy.as_context(demos))
    np.testing.assert_allclose(result.latents[0], mean.numpy(), rtol=0, atol=1e-6)
    sampled = model.adapt(task, demos, n_rollouts=1, latent_schedule="sample", seed=3)
    assert not np.allclose(sampled.latents[0], mean.numpy())


def _result(successes: list[bool]) -> AdaptationResult:
    n = len(successes)
    hits = [i for i, s in enumerate(successes) if s]
    return AdaptationResult(
        task=None,
        returns=np.zeros(n),
        successes=np.array(successes),
        latents=np.zeros((n, 2)),
        k_shot=float(hits[0]) if hits else float("inf"),
    )


def test_summary_counts_k_shots_and_caps_unsolved_trials() -> None:
    summary = summarize([_result([True, False, False, False]), _result([False, False, True, True]), _result([False] * 4)])
    assert summary["k_shots"] == [0.0, 2.0, float("inf")]
    assert summary["k_min"] == 0.0 and summary["k_mean"] == float("inf")
    assert summary["k_mean_capped"] == pytest.approx((0 + 2 + 4) / 3)
    assert summary["unsolved_rate"] == pytest.approx(1 / 3)
    assert summary["zero_shot_rate"] == pytest.approx(1 / 3) and summary["success_after_3"] == pytest.approx(2 / 3)
    np.testing.assert_allclose(summary["success_rate_per_rollout"], [1 / 3, 0.0, 1 / 3, 1 / 3])


def test_adaptation_actions_mean_acts_on_the_actors_mean_and_is_kept_through_save(model: PERIL, tmp_path: Path) -> None:
    task = model.test_tasks[0]
    sampled = model.adapt(task, n_rollouts=2, seed=3)
    on_mean = model.adapt(task, n_rollouts=2, seed=3, deterministic=True)
    assert not np.allclose(sampled.returns, on_mean.returns)
    assert model.evaluate_tasks(n_rollouts=1)["actions"] == "sample"  # the preset's
    model.save(tmp_path / "m.zip")
    loaded = PERIL.load(tmp_path / "m.zip", adaptation_actions="mean")
    assert loaded.adaptation_actions == "mean"
    np.testing.assert_allclose(loaded.adapt(task, n_rollouts=2, seed=3).returns, on_mean.returns, rtol=1e-5)
    assert loaded.evaluate_tasks(n_rollouts=1)["actions"] == "mean"
    assert loaded.evaluate_tasks(n_rollouts=1, deterministic=False)["actions"] == "sample"  # told, it samples
    loaded.save(tmp_path / "mean.zip")
    assert PERIL.load(tmp_path / "mean.zip").adaptation_actions == "mean"


def test_adaptation_actions_is_sample_or_mean() -> None:
    with pytest.raises(ValueError, match="adaptation_actions must be one of 'sample', 'mean', got 'greedy'"):
        tiny_peril(adaptation_actions="greedy")
