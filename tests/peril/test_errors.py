"""Bad input gets a clear ValueError/TypeError naming the argument; NaN losses stop training."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from point_tasks import ENV_ID, PointTaskEnv, tiny_peril

from sb3_peril import PERIL, Demonstrations


def demos(k: int = 3, horizon: int = 20, obs_dim: int = 2, action_dim: int = 2) -> Demonstrations:
    return Demonstrations(
        observations=np.zeros((k, horizon, obs_dim)),
        actions=np.zeros((k, horizon, action_dim)),
        sparse_rewards=np.zeros((k, horizon)),
        next_observations=np.zeros((k, horizon, obs_dim)),
    )


def test_env_without_task_interface() -> None:
    with pytest.raises(TypeError, match="set_task"):
        PERIL("Pendulum-v1")


def test_non_box_spaces() -> None:
    with pytest.raises(TypeError, match="Box action space"):
        PERIL("CartPole-v1")


def test_unknown_env_id_and_type() -> None:
    with pytest.raises(ValueError, match="env"):
        PERIL("NoSuchEnv-v0")
    with pytest.raises(TypeError, match="env"):
        PERIL(42)  # type: ignore[arg-type]


def test_unknown_variant_and_policy() -> None:
    with pytest.raises(ValueError, match="variant must be one of peril, peril_a, peril_paper, metail, pearl"):
        tiny_peril(variant="maml")
    with pytest.raises(ValueError, match="policy"):
        tiny_peril(policy="CnnPolicy")


def test_meta_batch_larger_than_train_tasks() -> None:
    with pytest.raises(ValueError, match="meta_batch_size"):
        tiny_peril(meta_batch_size=7)
    with pytest.raises(ValueError, match="tasks_per_epoch"):
        tiny_peril(tasks_per_epoch=7)


@pytest.mark.parametrize("name", ["batch_size", "n_demos", "latent_dim", "meta_batch_size"])
def test_non_positive_integers(name: str) -> None:
    with pytest.raises(ValueError, match=name):
        tiny_peril(**{name: 0})


def test_negative_weight() -> None:
    with pytest.raises(ValueError, match="w_bc"):
        tiny_peril(w_bc=-1.0)


def test_demonstration_container_shapes() -> None:
    with pytest.raises(ValueError, match="observations"):
        Demonstrations(np.zeros((3, 20)), np.zeros((3, 20, 2)), np.zeros((3, 20)), np.zeros((3, 20, 2)))
    with pytest.raises(ValueError, match="actions"):
        Demonstrations(np.zeros((3, 20, 2)), np.zeros((3, 19, 2)), np.zeros((3, 20)), np.zeros((3, 20, 2)))
    with pytest.raises(ValueError, match="sparse_rewards"):
        Demonstrations(np.zeros((3, 20, 2)), np.zeros((3, 20, 2)), np.zeros((3, 21)), np.zeros((3, 20, 2)))
    with pytest.raises(ValueError, match="next_observations"):
        Demonstrations(np.zeros((3, 20, 2)), np.zeros((3, 20, 2)), np.zeros((3, 20)), np.zeros((3, 20, 3)))
    with pytest.raises(ValueError, match="lengths"):
        Demonstrations(np.zeros((3, 20, 2)), np.zeros((3, 20, 2)), np.zeros((3, 20)), np.zeros((3, 20, 2)), lengths=[0, 1, 2])
    with pytest.raises(ValueError, match="NaN"):
        Demonstrations(np.full((1, 2, 2), np.nan), np.zeros((1, 2, 2)), np.zeros((1, 2)), np.zeros((1, 2, 2)))


def test_demonstrations_of_wrong_width_or_count() -> None:
    with pytest.raises(ValueError, match="one Demonstrations per training task"):
        tiny_peril(demonstrations=[demos()] * 5)
    with pytest.raises(ValueError, match=r"demonstrations\[0\].*width"):
        tiny_peril(demonstrations=[demos(obs_dim=3)] * 6)
    with pytest.raises(ValueError, match="n_demos=3"):
        tiny_peril(demonstrations=[demos(k=2)] * 6)
    with pytest.raises(TypeError, match="demonstrations"):
        tiny_peril(demonstrations="demos.npz")


def test_context_of_wrong_width() -> None:
    model = tiny_peril()
    with pytest.raises(ValueError, match=r"context must be packed transitions .* \[n, 7\]"):
        model.policy.initial_state(1, context=np.zeros((4, 5)))
    with pytest.raises(ValueError, match="state must be an array"):
        model.predict(np.zeros((1, 2), dtype=np.float32), state=np.zeros((1, 3)))


def test_nan_observation_in_predict_names_the_observation() -> None:
    model = tiny_peril()
    state = model.policy.initial_state(1)
    with pytest.raises(ValueError, match="observation must be finite"):
        model.predict(np.array([[np.nan, 0.0]], dtype=np.float32), state=state)


@pytest.mark.parametrize(
    ("name", "value"),
    [("bc_loss", "l1"), ("training_context", "own"), ("latent_schedule", "greedy")],
)
def test_unknown_task_inference_option_lists_the_accepted_values(name: str, value: str) -> None:
    with pytest.raises(ValueError, match=f"{name} must be one of"):
        tiny_peril(**{name: value})


@pytest.mark.parametrize(
    ("name", "value"),
    [("critic_encoder_weight", -1.0), ("actor_q_scale", float("inf")), ("pretraining_learning_rate", 0.0)],
)
def test_bad_task_inference_numbers_are_named(name: str, value: float) -> None:
    with pytest.raises(ValueError, match=name):
        tiny_peril(**{name: value})


def test_wrong_task_family() -> None:
    from peril_envs.tasks import Task

    with pytest.raises(ValueError, match="train_tasks"):
        tiny_peril(train_tasks=[Task("Peg2D", (1000.0, 300.0))] * 1, meta_batch_size=1, tasks_per_epoch=1)


def test_nan_loss_stops_training_naming_it() -> None:
    model = tiny_peril(reward_scale=float("nan"), pretraining_steps=0)
    with pytest.raises(FloatingPointError, match="critic loss"):
        model.learn()


def test_env_instance_and_sb3_argument_order() -> None:
    model = PERIL("MlpPolicy", gym.make(ENV_ID), **dict(__import__("point_tasks").TINY_CONFIG.items()))
    assert isinstance(model.policy, __import__("sb3_peril").PERILPolicy)
    model = PERIL(env=PointTaskEnv(), policy="MlpPolicy", **__import__("point_tasks").TINY_CONFIG)
    assert len(model.train_tasks) == 6


def test_unknown_option_is_a_type_error_listing_the_options() -> None:
    with pytest.raises(TypeError, match=r"unexpected arguments \['w_bcc'\].*w_bc"):
        tiny_peril(w_bcc=1.0)
