"""PERILPolicy: predict carries the task context in its state and never invents a reward; observe adds the true
one; the context cap keeps demonstrations, the first own rows and every sparse-reward row, as observe does."""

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


def test_context_cap_keeps_demonstrations_the_first_own_rows_and_every_rewarded_one(model: PERIL) -> None:
    policy = model.policy
    width, cap = policy.transition_dim, policy.max_context_size
    rng = np.random.default_rng(0)
    demo_rows = th.as_tensor(rng.uniform(-1, 1, (40, width)), dtype=th.float32)
    own = rng.uniform(-1, 1, (3 * cap, width))
    reward_col = policy.obs_dim + policy.action_dim
    own[:, reward_col] = 0.0
    own[5, reward_col] = 1.0  # a success while the context has room
    own[-10, reward_col] = 1.0  # and one long after it is full
    demo, kept = policy.cap_context(demo_rows, th.as_tensor(own, dtype=th.float32))
    np.testing.assert_array_equal(demo.numpy(), demo_rows.numpy())  # demonstrations first, all kept
    room = cap - 40
    assert len(kept) == room + 1  # the context filled up in order, then took the late success only
    np.testing.assert_array_equal(kept[:room].numpy(), own[:room].astype(np.float32))
    np.testing.assert_array_equal(kept[-1].numpy(), own[-10].astype(np.float32))


def test_a_predict_observe_loop_infers_what_adapt_infers_after_every_rollout() -> None:
    model = tiny_peril(max_context_size=48)  # 40 demonstration rows: the cap binds in the first rollout
    model.learn()
    policy, zd, n_rollouts = model.policy, model.latent_dim, 4
    task = model.test_tasks[0]
    env = model.make_single_env()
    env.unwrapped.set_task(task)
    demos = generate_demonstrations(env, [task], 2, expert=point_expert, seed=5)[0]
    result = model.adapt(task, demos, n_rollouts=n_rollouts, latent_schedule="mean", deterministic=True, seed=3, env=env)
    state = policy.initial_state(1, context=demos)
    observed = 0
    for rollout in range(n_rollouts):
        obs, _ = env.reset(seed=3)  # every rollout of adapt's trial starts here
        done, step = False, 0
        while not done:
            action, state = model.predict(obs[None], state, episode_start=[step == 0], deterministic=True)
            if step == 0:  # the z of the rollout: the posterior mean of the context so far, as adapt's
                np.testing.assert_allclose(state[0, :zd], result.latents[rollout], atol=1e-5)
            next_obs, _, terminated, truncated, info = env.step(action[0])
            state = model.observe(state, obs[None], action, info["sparse_reward"], next_obs[None])
            obs, done, step, observed = next_obs, terminated or truncated, step + 1, observed + 1
    held = policy.encoder.count_of(th.as_tensor(state[:, zd:-1]))[0, 0].item()
    assert 48 <= held < 40 + observed  # the cap dropped some of the rows
