"""PERIL runs: every preset, step counting, callbacks, n_envs > 1, ent_coef auto, the progress bar."""

from __future__ import annotations

import numpy as np
import pytest
from point_tasks import ENV_ID, tiny_peril
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env

from sb3_peril import PERIL, PRESETS, VARIANTS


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


def test_the_fixed_presets_take_their_family_options_from_the_env() -> None:
    import gymnasium as gym
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_peril.peril.presets import FAMILY_OPTIONS

    sizes = {"n_train_tasks": 4, "n_test_tasks": 2, "meta_batch_size": 2, "tasks_per_epoch": 2}
    assert FAMILY_OPTIONS["Peg2D"]["encoder_type"] == "pooled" and "Key2D" not in FAMILY_OPTIONS
    for env in ("Peg2D-v0", gym.make("Peg2D-v0"), make_vec_env("Peg2D-v0", n_envs=2)):
        model = PERIL(env, n_envs=2 if not isinstance(env, (str, gym.Env)) else 1, **sizes)
        assert {name: getattr(model, name) for name in FAMILY_OPTIONS["Peg2D"]} == FAMILY_OPTIONS["Peg2D"]
    assert PERIL("Peg2D-v0", variant="peril_a", **sizes).encoder_type == "pooled"
    for variant, env_id in (
        ("metail", "Peg2D-v0"),
        ("pearl", "Peg2D-v0"),
        ("peril_paper", "Peg2D-v0"),
        ("peril", "Key2D-v0"),
    ):
        model = PERIL(env_id, variant=variant, **sizes)
        assert (model.encoder_type, model.condition_share) == (
            PRESETS[variant]["encoder_type"],
            PRESETS[variant]["condition_share"],
        )
    reach = PERIL("Reach2D-v0", **sizes)  # Reach2D's own: the particle belief, with the reward decoder it needs
    assert (reach.adaptation_belief, reach.w_reward, reach.encoder_type) == ("particles", 10.0, "product")
    assert PERIL("Reach2D-v0", variant="metail", **sizes).adaptation_belief == "posterior"
    explicit = PERIL("Peg2D-v0", encoder_type="product", condition_share=0.0, **sizes)
    assert (explicit.encoder_type, explicit.condition_share, explicit.w_infer) == ("product", 0.0, 4.0)


def test_explicit_weights_override_the_preset() -> None:
    model = tiny_peril(variant="peril", w_aux=1.5, w_bc=0.0)
    assert model.w_aux == 1.5 and model.w_bc == 0.0 and model.w_mi == PRESETS["peril"]["w_mi"]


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


def test_progress_bar() -> None:
    pytest.importorskip("tqdm")
    pytest.importorskip("rich")
    model = tiny_peril()
    model.learn(total_timesteps=40, progress_bar=True)
    assert model.num_timesteps == 40
