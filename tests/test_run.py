"""PERIL runs: every preset, step counting, callbacks, n_envs > 1, ent_coef auto, predict with state."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from point_tasks import ENV_ID, point_expert, single_thread, tiny_peril  # noqa: F401  (autouse fixture)
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_peril import PRESETS, VARIANTS
from sb3_peril.demonstrations import generate_demonstrations


@pytest.mark.parametrize("variant", VARIANTS)
def test_each_preset_runs_one_tiny_epoch(variant: str) -> None:
    model = tiny_peril(variant=variant)
    model.learn(log_interval=10)  # no dump: the logged values stay readable
    # initial collection 6 tasks x 20, then 1 epoch of 2 tasks x 40
    assert model.num_timesteps == 6 * 20 + 2 * 40
    assert model.n_epochs_done == 1
    for key in ("train/critic_loss", "train/actor_loss", "train/kl_loss", "train/ent_coef"):
        assert key in model.logger.name_to_value
    preset = PRESETS[variant]
    assert model.w_bc == preset["w_bc"] and model.w_aux == preset["w_aux"]
    assert (model.demonstrations is None) == (not preset["use_demo_context"])


def test_explicit_weights_override_the_preset() -> None:
    model = tiny_peril(variant="peril", w_aux=1.5, w_bc=0.0)
    assert model.w_aux == 1.5 and model.w_bc == 0.0 and model.w_mi == 0.2


def test_learn_total_timesteps_counts_env_steps_and_callbacks() -> None:
    class Counter(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.calls = 0
            self.started = self.ended = False

        def _on_training_start(self) -> None:
            self.started = True

        def _on_step(self) -> bool:
            self.calls += 1
            return True

        def _on_training_end(self) -> None:
            self.ended = True

    model = tiny_peril()
    counter = Counter()
    model.learn(total_timesteps=150, callback=counter)
    assert model.num_timesteps == 150 and counter.calls == 150 and counter.started and counter.ended
    model.learn(total_timesteps=50, reset_num_timesteps=False)
    assert model.num_timesteps == 200


def test_callback_can_stop_training() -> None:
    class Stop(BaseCallback):
        def _on_step(self) -> bool:
            return self.num_timesteps < 30

    model = tiny_peril()
    model.learn(callback=Stop())
    assert model.num_timesteps == 30


def test_no_update_after_a_callback_stops_training() -> None:
    class StopInFirstEpoch(BaseCallback):
        def _on_step(self) -> bool:
            return self.num_timesteps < 6 * 20 + 10  # the initial collection is 6 tasks x 20 steps

    model = tiny_peril()
    model.learn(callback=StopInFirstEpoch())
    assert model.num_timesteps == 130 and model._n_updates == 0
    model.learn(total_timesteps=200)  # while the budget, not a callback, ends the last epoch after its update
    assert model._n_updates > 0


def test_several_envs_collect_their_own_tasks() -> None:
    venv = make_vec_env(ENV_ID, n_envs=2, seed=0)
    model = tiny_peril(venv, tasks_per_epoch=3)  # 3 tasks on 2 envs: one idle sub-env in the second group
    model.learn()
    assert model.num_timesteps == 6 * 20 + 3 * 40
    buffers = model.task_buffers
    assert buffers is not None
    # every task's replay holds only its own descriptor's data, and all initial collections happened
    assert (buffers.replay_size >= 20).all()
    for i, task in enumerate(model.train_tasks):
        np.testing.assert_allclose(buffers.descriptors[i], task.goal, atol=1e-6)


def test_env_id_with_several_envs() -> None:
    model = tiny_peril(n_envs=2)
    assert model.env is not None and model.env.num_envs == 2
    model.learn(total_timesteps=60)
    assert model.num_timesteps == 60


def test_ent_coef_auto() -> None:
    model = tiny_peril(ent_coef="auto")
    model.learn(log_interval=10)
    assert model.log_ent_coef is not None and "train/ent_coef" in model.logger.name_to_value
    assert np.isfinite(model.logger.name_to_value["train/ent_coef_loss"])


def test_predict_carries_the_context_and_works_with_evaluate_policy() -> None:
    model = tiny_peril()
    model.learn()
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


def test_adapt_and_evaluate_tasks() -> None:
    model = tiny_peril()
    model.learn()
    result = model.adapt(model.test_tasks[0], n_rollouts=3)
    assert result.returns.shape == (3,) and result.successes.shape == (3,)
    assert result.latents.shape == (3, model.latent_dim)
    assert result.k_shot == float("inf") or 0 <= result.k_shot < 3
    metrics = model.evaluate_tasks(n_rollouts=2)
    for key in ("k_min", "k_mean", "k_max", "zero_shot_rate", "success_after_3", "success_rate_per_rollout"):
        assert key in metrics
    assert metrics["n_tasks"] == 3
    with pytest.raises(ValueError, match="n_rollouts"):
        model.adapt(model.test_tasks[0], n_rollouts=0)


def test_progress_bar() -> None:
    pytest.importorskip("tqdm")
    pytest.importorskip("rich")
    model = tiny_peril()
    model.learn(total_timesteps=40, progress_bar=True)
    assert model.num_timesteps == 40


def test_predict_observe_loop_of_the_readme_adapts_with_true_rewards() -> None:
    model = tiny_peril()
    model.learn()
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
