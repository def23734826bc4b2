"""The Meta-World adapter (peril_envs.metaworld) against the real metaworld (the extra ``sb3-peril[metaworld]``; CI
runs these in a second environment with it), and its error without the extra (always run)."""

from __future__ import annotations

import json
import sys
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import peril_envs
from peril_envs.metaworld import GOAL_SLOT, INSTALL_HINT, MetaWorldTask, ml1_tasks
from sb3_peril.task_interface import task_from_dict, task_to_dict

try:
    import metaworld
except ImportError:
    metaworld = None
needs_metaworld = pytest.mark.skipif(
    metaworld is None, reason=f"metaworld is not installed (the Meta-World adapter's tests need {INSTALL_HINT})"
)


def test_without_the_extra_the_error_says_what_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "metaworld", None)  # an import of it raises ImportError
    with pytest.raises(ImportError, match=r'pip install "sb3-peril\[metaworld\]"'):
        gym.make("ML1-reach-v3")


def test_tasks_round_trip_as_plain_data() -> None:
    task = MetaWorldTask("push-v3", (0.01, 0.6, 0.02, -0.05, 0.8, 0.015))
    assert task_from_dict(json.loads(json.dumps(task_to_dict(task)))) == task
    with pytest.raises(ValueError, match="rand_vec must hold finite numbers"):
        MetaWorldTask("push-v3", (0.0, float("nan")))


@needs_metaworld
@pytest.mark.parametrize("env_id", peril_envs.ML1_IDS)
def test_the_split_is_ml1s_own_and_round_trips(env_id: str) -> None:
    env = gym.make(env_id)
    assert env.spec is not None and env.spec.max_episode_steps == 500
    rng_seed = int(np.random.default_rng(3).integers(2**31 - 1))
    tasks = env.unwrapped.sample_tasks(100, rng=np.random.default_rng(3))  # type: ignore[attr-defined]
    name = env.unwrapped.env_name  # type: ignore[attr-defined]
    benchmark = metaworld.ML1(name, seed=rng_seed)
    import pickle

    expected = [tuple(pickle.loads(t.data)["rand_vec"]) for t in (*benchmark.train_tasks, *benchmark.test_tasks)]
    assert [t.rand_vec for t in tasks] == expected
    train, test = tasks[:50], tasks[50:]
    assert not set(train) & set(test) and len(set(tasks)) == 100
    assert [task_from_dict(json.loads(json.dumps(task_to_dict(t)))) for t in tasks] == tasks
    with pytest.raises(ValueError, match="ML1 has 50 training and 50 test tasks"):
        env.unwrapped.sample_tasks(101)  # type: ignore[attr-defined]


@needs_metaworld
def test_bad_names_and_tasks_of_another_env_are_refused() -> None:
    with pytest.raises(ValueError, match="'reach-v9'"):
        peril_envs.metaworld.ML1Env("reach-v9")
    env = gym.make("ML1-reach-v3")
    push = ml1_tasks("push-v3", 0)[0][0]
    with pytest.raises(ValueError, match="'reach-v3', got a task of 'push-v3'"):
        env.unwrapped.set_task(push)  # type: ignore[attr-defined]
    reach = ml1_tasks("reach-v3", 0)[0][0]
    with pytest.raises(ValueError, match="draw tasks with sample_tasks"):
        env.unwrapped.set_task(MetaWorldTask("reach-v3", (5.0,) * len(reach.rand_vec)))  # type: ignore[attr-defined]
    with pytest.raises(TypeError, match="MetaWorldTask"):
        env.unwrapped.set_task(peril_envs.Task("Reach2D", (400.0, 300.0)))  # type: ignore[attr-defined]


@needs_metaworld
@pytest.mark.parametrize("env_id", peril_envs.ML1_IDS)
def test_demonstrations_succeed_differ_and_never_show_the_goal(env_id: str) -> None:
    from sb3_peril import generate_demonstrations

    env = gym.make(env_id, max_episode_steps=150)  # the experts succeed within about 70 steps
    train, test = ml1_tasks(env.unwrapped.env_name, 0)  # type: ignore[attr-defined]
    tasks = [train[0], train[17], test[5]]
    demos = generate_demonstrations(env, tasks, 2, seed=1)
    successes = [d.sparse_rewards[j].max() > 0 for d in demos for j in range(2)]
    assert np.mean(successes) >= 5 / 6  # the expert solved 15 of 15 of each in a check of ours
    for d, task in zip(demos, tasks):
        assert d.task == task
        assert not np.array_equal(d.observations[0], d.observations[1])  # the seeded noise makes them differ
        assert np.all(d.observations[..., GOAL_SLOT] == 0) and np.all(d.next_observations[..., GOAL_SLOT] == 0)
    again = generate_demonstrations(env, tasks[:1], 2, seed=1, cache_dir=None)
    np.testing.assert_array_equal(again[0].actions, demos[0].actions)  # reproducible from the seed
    descriptor = env.unwrapped.task_descriptor(tasks[0])  # type: ignore[attr-defined]
    assert descriptor.shape == (3,) and np.all(np.abs(descriptor) <= 1)


def _tiny_peril(env: gym.Env, n_train_tasks: int, steps: int) -> Any:
    """A PERIL of a few updates and episodes of ``steps`` (the env's horizon), 2 test tasks."""
    from sb3_peril import PERIL

    return PERIL(
        env,
        n_train_tasks=n_train_tasks,
        n_test_tasks=2,
        meta_batch_size=2,
        tasks_per_epoch=2,
        n_epochs=1,
        initial_steps=steps,
        steps_prior=steps,
        steps_posterior=0,
        gradient_steps=2,
        batch_size=16,
        context_batch_size=16,
        bc_batch_size=16,
        pretraining_steps=2,
        buffer_size=2_000,
        seed=0,
    )


@needs_metaworld
def test_a_tiny_learn_and_adapt_on_ml1_reach() -> None:
    env = gym.make("ML1-reach-v3", max_episode_steps=40)
    with pytest.warns(UserWarning, match="the env's own split has 50 training tasks"):  # ML1's split is 50 / 50
        model = _tiny_peril(env, n_train_tasks=4, steps=40)
    model.learn()
    assert model.num_timesteps == 4 * 40 + 2 * 40
    result = model.adapt(model.test_tasks[0], n_rollouts=2, seed=0)
    assert len(result.successes) == 2 and result.latents.shape == (2, model.latent_dim)
    assert list(result.lengths) == [40, 40] and result.task == model.test_tasks[0]


@needs_metaworld
def test_ml10_s_split_is_its_own_with_the_classes_interleaved() -> None:
    env = gym.make("ML10-v3")
    assert env.spec is not None and env.spec.max_episode_steps == 500
    world = env.unwrapped
    rng_seed = int(np.random.default_rng(0).integers(2**31 - 1))  # PERIL's default task_seed's: built once
    tasks = world.sample_tasks(60, rng=np.random.default_rng(0))  # type: ignore[attr-defined]
    train, test = tasks[:50], tasks[50:]
    train_classes, test_classes = world.train_classes, world.test_classes  # type: ignore[attr-defined]
    assert len(train_classes) == 10 and len(test_classes) == 5 and not set(train_classes) & set(test_classes)
    assert [t.env_name for t in train[:10]] == list(train_classes)  # every class once before any twice
    assert [t.env_name for t in test] == list(test_classes) * 2
    benchmark = metaworld.ML10(seed=rng_seed)
    import pickle

    def drawn(tasks: list, name: str) -> list[tuple[float, ...]]:
        return [tuple(pickle.loads(t.data)["rand_vec"]) for t in tasks if t.env_name == name]

    for name in train_classes:  # the first 5 of ML10's training tasks of each class, in its order
        assert [t.rand_vec for t in train if t.env_name == name] == drawn(benchmark.train_tasks, name)[:5]
    for name in test_classes:
        assert [t.rand_vec for t in test if t.env_name == name] == drawn(benchmark.test_tasks, name)[:2]
    assert [task_from_dict(json.loads(json.dumps(task_to_dict(t)))) for t in tasks] == tasks
    with pytest.raises(ValueError, match=r"50 training tasks \(train_tasks_per_class=5\) and 250 test tasks"):
        world.sample_tasks(301)  # type: ignore[attr-defined]
    for bad in (0, 51, 2.5):
        with pytest.raises(ValueError, match="train_tasks_per_class must be an integer from 1 to 50"):
            peril_envs.metaworld.ML10Env(train_tasks_per_class=bad)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="got a task of 'hammer-v3'"):
        world.set_task(MetaWorldTask("hammer-v3", (0.0, 0.5, 0.0)))  # type: ignore[attr-defined]


@needs_metaworld
def test_ml10_demonstrations_of_unseen_classes_succeed_and_never_show_the_goal() -> None:
    from sb3_peril import generate_demonstrations

    env = gym.make("ML10-v3", max_episode_steps=150)  # the experts succeed within about 110 steps
    train, test = peril_envs.metaworld.ml10_tasks(0)
    tasks = [test["drawer-open-v3"][0], train["push-v3"][3], test["shelf-place-v3"][7]]  # the env switches class
    demos = generate_demonstrations(env, tasks, 2, seed=1, cache_dir=None)
    successes = [d.sparse_rewards[j].max() > 0 for d in demos for j in range(2)]
    assert np.mean(successes) >= 5 / 6  # the experts solved 6 of 6 of every class of ML10 in a check of ours
    for d, task in zip(demos, tasks):
        assert d.task == task and not np.array_equal(d.actions[0], d.actions[1])
        assert np.all(d.observations[..., GOAL_SLOT] == 0) and np.all(d.next_observations[..., GOAL_SLOT] == 0)
    world = env.unwrapped
    descriptors = np.stack([world.task_descriptor(t) for t in tasks])  # type: ignore[attr-defined]
    assert descriptors.shape == (3, 6 + 15) and np.all(np.abs(descriptors) <= 1)
    codes = descriptors[:, 6:]
    assert np.all(codes.sum(axis=1) == 1) and len({int(i) for i in codes.argmax(axis=1)}) == 3


@needs_metaworld
def test_a_tiny_learn_and_adapt_on_ml10_meets_a_test_class() -> None:
    env = gym.make("ML10-v3", train_tasks_per_class=1, max_episode_steps=30)
    with warnings.catch_warnings():
        warnings.filterwarnings("error", message=".*own split.*")
        model = _tiny_peril(env, n_train_tasks=10, steps=30)  # the split of 1 task of each of 10 classes
    train_classes = env.unwrapped.train_classes  # type: ignore[attr-defined]
    assert sorted(t.env_name for t in model.train_tasks) == sorted(train_classes)
    assert {t.env_name for t in model.test_tasks} <= set(env.unwrapped.test_classes)  # type: ignore[attr-defined]
    model.learn()
    result = model.adapt(model.test_tasks[0], n_rollouts=2, seed=0)
    assert len(result.successes) == 2 and list(result.lengths) == [30, 30] and result.task == model.test_tasks[0]
