"""PERILPolicy: predict carries the task context in its state and never invents a reward; observe adds the true
one; the context cap keeps demonstrations and sparse-reward rows."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from point_tasks import ENV_ID, point_expert, tiny_peril
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_peril import PERIL
from sb3_peril.demonstrations import generate_demonstrations


@pytest.fixture(scope="module")
def model() -> PERIL:
    trained = tiny_peril()
    trained.learn()
    return trained


def test_predict_carries_the_context_and_works_with_evaluate_policy(model: PERIL) -> None:
    obs = np.zeros((3, 2), dtype=np.float32)
    actions, state = model.predict(obs, deterministic=True)
    assert actions.shape == (3, 2) and state.shape == (3, model.policy.state_dim)
    count_col = 3 * model.latent_dim
    _, state2 = model.predict(obs + 0.1, state=state, episode_start=np.zeros(3, dtype=bool), deterministic=True)
    # predict never writes a transition (with an invented reward) into the context: only observe does
    np.testing.assert_array_equal(state2[:, model.latent_dim : count_col + 1], state[:, model.latent_dim : count_col + 1])
    state3 = model.observe(state2, obs, actions, np.array([0.0, 1.0, 0.0]), obs + 0.1)
    assert (state3[:, count_col] == state2[:, count_col] + 1).all()  # one transition joined each context
    rows = np.concatenate([obs, model.policy.scale_action(actions), [[0.0], [1.0], [0.0]], obs + 0.1], axis=1)
    with th.no_grad():
        _mu_n, var_n = model.policy.encoder.factors(th.as_tensor(rows, dtype=th.float32))
    # the posterior moved by exactly the factor of each observed transition, with the reward it was given
    np.testing.assert_allclose(
        state3[:, model.latent_dim : 2 * model.latent_dim] - state2[:, model.latent_dim : 2 * model.latent_dim],
        (1.0 / var_n).numpy(),
        rtol=1e-4,
    )
    np.testing.assert_array_equal(state2[:, : model.latent_dim], state[:, : model.latent_dim])  # z fixed within episode
    single, _ = model.predict(obs[0], deterministic=True)
    assert single.shape == (2,)
    mean_reward, _ = evaluate_policy(model, make_vec_env(ENV_ID, n_envs=2, seed=1), n_eval_episodes=2, deterministic=True)
    assert np.isfinite(mean_reward)


def test_predict_observe_loop_of_the_readme_adapts_with_true_rewards(model: PERIL) -> None:
    env = model.make_single_env()
    task = model.test_tasks[0]
    env.unwrapped.set_task(task)
    demos = generate_demonstrations(env, [task], 2, expert=point_expert, seed=5)[0]
    state = model.policy.initial_state(1, context=demos)
    count_col = 3 * model.latent_dim
    start_count = state[0, count_col]
    obs, _ = env.reset(seed=0)
    episode_start, rewarded = True, 0.0
    for _ in range(20):
        action, state = model.predict(obs[None], state, episode_start=[episode_start])
        next_obs, _, terminated, truncated, info = env.step(action[0])
        state = model.observe(state, obs[None], action, info["sparse_reward"], next_obs[None])
        rewarded += info["sparse_reward"]
        obs, episode_start = next_obs, terminated or truncated
    assert state[0, count_col] == start_count + 20
    with pytest.raises(ValueError, match="finite"):
        model.observe(state, obs[None], action, float("nan"), obs[None])


def test_context_cap_keeps_demonstrations_and_rewarded_rows(model: PERIL) -> None:
    policy = model.policy
    width, cap = policy.transition_dim, policy.max_context_size
    rng = np.random.default_rng(0)
    demo_rows = th.as_tensor(rng.uniform(-1, 1, (40, width)), dtype=th.float32)
    own = rng.uniform(-1, 1, (3 * cap, width))
    reward_col = policy.obs_dim + policy.action_dim
    own[:, reward_col] = 0.0
    own[5, reward_col] = 1.0  # an early success, far outside the window of the most recent rows
    capped = th.cat(policy.cap_context(demo_rows, th.as_tensor(own, dtype=th.float32)))
    assert capped.shape == (cap, width)
    np.testing.assert_array_equal(capped[:40].numpy(), demo_rows.numpy())  # demonstrations first, all kept
    assert (capped[:, reward_col] == 1.0).sum() == 1  # the rewarded row survived the cap
    np.testing.assert_array_equal(capped[-1].numpy(), own[-1].astype(np.float32))  # then the most recent rows
