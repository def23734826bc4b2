"""TaskCollector: the z schedule of Algorithm 2 from transitions encoded once, and the step-major trajectory record."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from point_tasks import tiny_peril

from sb3_peril import PERIL
from sb3_peril.peril.collection import GroupSteps, TaskCollector, row_statistics


@pytest.fixture(scope="module", params=["product", "pooled"])
def model(request: pytest.FixtureRequest) -> PERIL:
    trained = tiny_peril(encoder_type=request.param)
    trained.learn()
    return trained


def _collector(model: PERIL) -> TaskCollector:
    assert model.env is not None and model.task_buffers is not None
    settings = model._collection_settings()
    return TaskCollector(model.env, model.task_buffers, model.policy, model.train_tasks, settings, np.random.default_rng(0))


def test_next_latents_from_cached_factors_are_the_capped_contexts_posterior_samples(model: PERIL) -> None:
    """A prior-phase trajectory gets z ~ q(z | demos); a posterior-phase one z ~ q(z | cap_context(demos, own
    trajectories)), with every transition encoded once: the same draws as encoding the capped contexts afresh."""
    policy, collector = model.policy, _collector(model)
    width, cap = policy.transition_dim, policy.max_context_size
    reward_col = policy.obs_dim + policy.action_dim
    rng = np.random.default_rng(1)
    demo_rows = [th.as_tensor(rng.uniform(-1, 1, (n, width)), dtype=th.float32) for n in (cap + 7, 12, 30)]
    own = []
    for n_trajectories in (2, 5, 0):
        trajectories = [rng.uniform(-1, 1, (cap // 2, width)) for _ in range(n_trajectories)]
        for t in trajectories:
            t[:, reward_col] = (rng.random(len(t)) < 0.05).astype(np.float64)
        own.append([th.as_tensor(t, dtype=th.float32) for t in trajectories])
    starts, steps_prior = [50, 50, 50], 40  # every trajectory starts in the posterior phase ...
    starts[0] = 10  # ... but the first, which draws from its demonstrations alone (all of them, uncapped)
    cached: list[list[th.Tensor]] = [[] for _ in own]
    th.manual_seed(3)
    z = collector._next_latents(row_statistics(policy, demo_rows, own=False), own, cached, starts, steps_prior)
    assert [len(c) for c in cached] == [0, 5, 0]  # encoded once, only where a posterior used them
    contexts = [demo_rows[0]] + [
        th.cat(policy.cap_context(d, th.cat(o) if o else d[:0])) for d, o in zip(demo_rows[1:], own[1:])
    ]
    late_successes = int((th.cat(own[1])[cap - 12 :, reward_col] > 0).sum())  # rewarded rows after the context filled
    assert len(contexts[2]) == 30 and len(contexts[1]) == cap + late_successes and late_successes > 0
    n = max(len(c) for c in contexts)
    padded, mask = th.zeros((3, n, width)), th.zeros((3, n), dtype=th.bool)
    own_rows = th.zeros((3, n), dtype=th.bool)  # the rows after each context's (capped) demonstrations are its own
    for i, c in enumerate(contexts):
        padded[i, : len(c)], mask[i, : len(c)] = c, True
        own_rows[i, min(len(demo_rows[i]), cap) : len(c)] = i > 0
    th.manual_seed(3)
    with th.no_grad():
        expected = policy.encoder.sample(*policy.encoder(padded, mask, own_rows))
    th.testing.assert_close(z, expected, rtol=1e-5, atol=1e-6)


def test_group_steps_slices_one_sub_envs_trajectory() -> None:
    steps = GroupSteps(horizon=4, n_active=2, obs_dim=3, action_dim=1)
    for step in range(4):
        obs = np.full((2, 3), step, dtype=np.float32) + np.array([[0.0], [0.5]], dtype=np.float32)
        scalars = tuple(np.array([step, -step], dtype=np.float32) + k for k in range(4))
        steps.record(step, obs, obs[:, :1] * 2, scalars, obs + 1)  # type: ignore[arg-type]
    obs, actions, rewards, sparse, next_obs, dones, log_probs = steps.trajectory(1, 1, 3)
    np.testing.assert_array_equal(obs[:, 0], [1.5, 2.5])
    np.testing.assert_array_equal(actions[:, 0], [3.0, 5.0])
    np.testing.assert_array_equal(next_obs[:, 0], [2.5, 3.5])
    np.testing.assert_array_equal(np.stack([rewards, sparse, dones, log_probs]), [[-1, -2], [0, -1], [1, 0], [2, 1]])
    obs[0, 0] = 99.0  # the slices are copies: the record is not changed through them
    assert steps.trajectory(1, 1, 3)[0][0, 0] == 1.5
