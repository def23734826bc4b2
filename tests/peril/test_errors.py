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
    accepted = "peril, peril_a, peril_paper, metail, metail_paper, pearl, pearl_paper"
    with pytest.raises(ValueError, match=f"variant must be one of {accepted}"):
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


@pytest.mark.parametrize("value", ["fixed", "PERIL", 1])
def test_unknown_task_inference_lists_the_accepted_values(value: object) -> None:
    with pytest.raises(ValueError, match="task_inference must be one of 'paper', 'peril', got"):
        tiny_peril(task_inference=value)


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


# ------------------------------------------------------------------------------- settings out of range (issue 18)
@pytest.mark.parametrize(
    ("name", "value", "message"),
    [
        ("gamma", 1.5, r"gamma must be a number in \(0, 1\], got 1.5"),
        ("gamma", 0.0, r"gamma must be a number in \(0, 1\]"),
        ("tau", -0.1, r"tau must be a number in \(0, 1\]"),
        ("ent_coef", "autox", r"ent_coef must be a positive number, 'auto' or 'auto_<initial value>'.*got 'autox'"),
        ("ent_coef", "auto_-1", "ent_coef must be a positive number"),
        ("ent_coef", -0.1, "ent_coef must be a positive number"),
        ("max_episode_steps", 0, "max_episode_steps must be a positive integer or None.*got 0"),
        ("max_episode_steps", -5, "max_episode_steps must be a positive integer"),
        ("max_episode_steps", 2.5, "max_episode_steps must be a positive integer"),
        ("learning_rate", -1, r"learning_rate must be a positive number or a schedule .*got -1"),
        ("learning_rate", 0.0, "learning_rate must be a positive number"),
    ],
)
def test_settings_out_of_range_are_named(name: str, value: object, message: str) -> None:
    env = PointTaskEnv()
    env.set_task(env.sample_tasks(1, np.random.default_rng(3))[0])
    task = env.get_task()
    with pytest.raises(ValueError, match=message):
        tiny_peril(env, **{name: value})
    assert env.get_task() == task  # the env keeps its task


@pytest.mark.parametrize(("name", "value"), [("ent_coef", "auto"), ("ent_coef", "auto_0.2"), ("ent_coef", 0.05)])
def test_settings_sb3_accepts_still_work(name: str, value: object) -> None:
    model = tiny_peril(**{name: value}, max_episode_steps=10, learning_rate=lambda progress: 1e-3 * progress)
    assert model.max_episode_steps == 10


def test_max_demos_error_says_the_task_inference_holds_out_demonstrations() -> None:
    preset = r"\(2 \+ 3\) must not exceed max_demos \(4\): the 'peril' preset's task_inference='peril' holds out 3"
    with pytest.raises(ValueError, match=preset):
        tiny_peril(n_demos=2, max_demos=4)
    given = r"\(2 \+ 3\) must not exceed max_demos \(4\): task_inference='peril' as given holds out 3"
    with pytest.raises(ValueError, match=given):
        tiny_peril(n_demos=2, max_demos=4, variant="metail", task_inference="peril")
    assert tiny_peril(n_demos=2, max_demos=4, task_inference="paper").inference.n_heldout_demos == 0


# ------------------------------------------------------------------------------- task splits (issue 18)
def _split(n_train: int = 6, n_test: int = 3) -> tuple[list, list]:
    tasks = PointTaskEnv().sample_tasks(n_train + n_test, np.random.default_rng(0))
    return tasks[:n_train], tasks[n_train:]


def test_train_and_test_tasks_that_overlap_are_refused_naming_them() -> None:
    train, test = _split()
    env = PointTaskEnv()
    env.set_task(test[0])
    with pytest.raises(ValueError, match=r"share 2 tasks \(a test-set leak\): Task\(family='Point'") as error:
        tiny_peril(env, train_tasks=train, test_tasks=[train[4], test[0], train[1]])
    assert repr(train[4]) in str(error.value) and repr(train[1]) in str(error.value)
    assert env.get_task() == test[0]


def test_dicts_as_tasks_name_the_problem() -> None:
    train, test = _split()
    with pytest.raises(ValueError, match=r"train_tasks\[0\] must be a hashable value .*got dict"):
        tiny_peril(train_tasks=[{"goal": t.goal} for t in train], test_tasks=test)
    with pytest.raises(ValueError, match=r"test_tasks\[0\] must be a hashable value"):
        tiny_peril(train_tasks=train, test_tasks=[{"goal": (0.1, 0.2)}])


# ------------------------------------------------------------------------------- observe (issue 18)
@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        ({"observation": np.zeros(3)}, r"observe: observation must have \|o\|=2 values per env .*got shape \(3,\)"),
        ({"next_observation": np.zeros((1, 5))}, r"observe: next_observation must have \|o\|=2 values"),
        ({"action": np.zeros(3)}, r"observe: action must have \|a\|=2 values per env .*got shape \(3,\)"),
        ({"sparse_reward": 5.0}, r"observe: sparse_reward must be 0 or 1 \(info\['sparse_reward'\]\), got 5.0"),
        ({"sparse_reward": -1.7}, "observe: sparse_reward must be 0 or 1"),
        ({"action": np.zeros((2, 2))}, "one entry per env; got 1 observations, 2 actions"),
    ],
)
def test_observe_names_the_argument(arguments: dict, message: str) -> None:
    model = tiny_peril()
    state = model.policy.initial_state(1)
    before = state.copy()
    given = {"observation": np.zeros(2), "action": np.zeros(2), "sparse_reward": 1.0, "next_observation": np.zeros(2)}
    given.update(arguments)
    with pytest.raises(ValueError, match=message):
        model.observe(state, given["observation"], given["action"], given["sparse_reward"], given["next_observation"])
    np.testing.assert_array_equal(state, before)
    good = model.observe(state, np.zeros(2), np.zeros(2), 1.0, np.zeros(2))  # the good call still works
    assert good[0, 3 * model.latent_dim] == 1.0
