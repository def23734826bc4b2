"""Demonstrations: generation from an expert (reproducible, cached), the container, save/load; Noisy-BC."""

from __future__ import annotations

import dataclasses
import pathlib

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from point_tasks import ENV_ID, point_expert

from sb3_peril import Demonstrations, NoisyBC, generate_demonstrations
from sb3_peril.demonstrations import load_demonstrations_npz, save_demonstrations_npz


@pytest.fixture(scope="module")
def env() -> gym.Env:
    return gym.make(ENV_ID)


def tasks_of(env: gym.Env, n: int) -> list:
    return env.unwrapped.sample_tasks(n, rng=np.random.default_rng(0))  # type: ignore[attr-defined]


def test_generation_is_reproducible_and_successful(env: gym.Env) -> None:
    tasks = tasks_of(env, 3)
    a = generate_demonstrations(env, tasks, 2, expert=point_expert, seed=5)
    b = generate_demonstrations(env, tasks, 2, expert=point_expert, seed=5)
    assert len(a) == 3 and all(isinstance(d, Demonstrations) for d in a)
    for da, db, task in zip(a, b, tasks):
        assert da.task == task and da.n_demos == 2 and da.horizon == 20
        np.testing.assert_array_equal(da.observations, db.observations)
        assert da.sparse_rewards.max() == 1.0  # the expert reaches the goal
        np.testing.assert_array_equal(da.observations[:, 1:], da.next_observations[:, :-1])
    c = generate_demonstrations(env, tasks, 2, expert=point_expert, seed=6)
    assert not np.array_equal(a[0].observations, c[0].observations)


def test_save_load_round_trip(env: gym.Env, tmp_path: pathlib.Path) -> None:
    tasks = tasks_of(env, 2)
    demos = generate_demonstrations(env, tasks, 3, expert=point_expert)
    path = str(tmp_path / "demos.npz")
    save_demonstrations_npz(path, demos)
    loaded = load_demonstrations_npz(path, tasks)
    for d, e in zip(demos, loaded):
        assert e.task == d.task
        for name in ("observations", "actions", "sparse_rewards", "next_observations", "rewards", "lengths"):
            np.testing.assert_array_equal(getattr(d, name), getattr(e, name))
    with pytest.raises(ValueError, match="2 tasks"):
        load_demonstrations_npz(path, tasks[:1])
    assert {e.env_id for e in loaded} == {ENV_ID}  # the env id travels with the arrays


def test_npz_files_without_env_ids_still_load(env: gym.Env, tmp_path: pathlib.Path) -> None:
    """Files written before demonstrations carried their env id load with ``env_id`` None (or the one given)."""
    tasks = tasks_of(env, 2)
    demos = [dataclasses.replace(d, env_id=None) for d in generate_demonstrations(env, tasks, 2, expert=point_expert)]
    path = str(tmp_path / "old.npz")
    save_demonstrations_npz(path, demos)
    with np.load(path) as data:
        assert not any(key.endswith("env_id") for key in data)
    assert {d.env_id for d in load_demonstrations_npz(path, tasks)} == {None}
    assert {d.env_id for d in load_demonstrations_npz(path, tasks, ENV_ID)} == {ENV_ID}
    with pytest.raises(ValueError, match="env_id must be an environment id"):
        dataclasses.replace(demos[0], env_id=3)


def test_container_views() -> None:
    d = Demonstrations(
        observations=np.ones((2, 4, 2)),
        actions=np.zeros((2, 4, 3)),
        sparse_rewards=np.array([[0, 0, 1, 1], [0, 0, 0, 0]]),
        next_observations=np.ones((2, 4, 2)),
        lengths=[4, 2],
    )
    assert d.context().shape == (6, 2 + 3 + 1 + 2)
    np.testing.assert_array_equal(d.returns, [2.0, 0.0])
    assert d.select([1]).n_demos == 1
    with pytest.raises(ValueError, match="width"):
        d.check(obs_dim=2, action_dim=2)


def test_noisy_bc_clones_the_expert(env: gym.Env) -> None:
    bc = NoisyBC(ENV_ID, expert=point_expert, n_steps=300)
    tasks = tasks_of(env, 2)
    metrics = bc.evaluate_tasks(tasks, n_rollouts=2, deterministic=True)
    assert metrics["n_tasks"] == 2 and len(metrics["success_rate_per_rollout"]) == 2
    assert metrics["success_after_3"] >= 0.5  # cloning a straight-line expert on its own task works


def test_noisy_bc_fits_every_trial_at_once_each_as_it_would_alone(env: gym.Env) -> None:
    bc = NoisyBC(ENV_ID, expert=point_expert, n_steps=300)
    tasks = tasks_of(env, 3)
    demos = generate_demonstrations(env, tasks, 2, expert=point_expert, seed=1)
    spreads = [np.full(2, 0.5), np.full(2, 0.1), np.full(2, 1.0)]
    together = bc.fit_many(demos, spreads, [4, 5, 6])
    probe = th.as_tensor(np.random.default_rng(0).uniform(-1, 1, (16, 2)), dtype=th.float32)
    for net, d, spread, seed in zip(together, demos, spreads, [4, 5, 6]):
        alone = bc.fit(d, spread, seed=seed)
        with th.no_grad():
            th.testing.assert_close(net(probe), alone(probe), rtol=1e-5, atol=1e-6)
    with th.no_grad():  # the fits differ: each has its own demonstrations, noise and seed
        assert not th.allclose(together[0](probe), together[1](probe), atol=1e-3)
    # evaluate_tasks' trials are adapt's: the same fit, rollouts and successes for each trial seed
    summary = bc.evaluate_tasks(tasks[:2], demos[:2], n_rollouts=2, seed=3, n_trials=2)
    for i, task in enumerate(tasks[:2]):
        for trial in range(2):
            alone = bc.adapt(task, demos[i], n_rollouts=2, deterministic=False, seed=3 + 100 * i + trial)
            np.testing.assert_allclose(summary["results"][2 * i + trial].returns, alone.returns, rtol=1e-4)
    with pytest.raises(ValueError, match="demos, spreads and seeds must have one entry per fit, got 3, 2, 3"):
        bc.fit_many(demos, spreads[:2], [4, 5, 6])


def test_disk_cache_is_used_and_checked_against_what_it_was_made_from(
    tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import peril_envs
    from sb3_peril import demonstrations as module

    env = gym.make("Reach2D-v0")
    tasks = peril_envs.task_split("Reach2D-v0", 3, 1)[0]
    rollouts = []
    real_rollout = module.rollout_expert
    monkeypatch.setattr(module, "rollout_expert", lambda *args: rollouts.append(1) or real_rollout(*args))
    monkeypatch.setattr(module, "_MEMORY_CACHE", {})

    def generate() -> list[Demonstrations]:
        module._MEMORY_CACHE.clear()  # a new process: only the file is left
        return generate_demonstrations(env, tasks, 2, seed=3, cache_dir=str(tmp_path))

    first = generate()
    (path,) = tmp_path.glob("demos_Reach2D-v0_*.npz")
    assert len(rollouts) == 6
    second = generate()
    assert len(rollouts) == 6 + 2  # loaded: only its first and last demonstrations rolled again, as a check
    for a, b in zip(first, second):
        assert b.task == a.task
        np.testing.assert_array_equal(a.actions, b.actions)

    def rewrite(change) -> None:  # type: ignore[no-untyped-def]
        with np.load(path) as data:
            arrays = dict(data)
        change(arrays)
        np.savez(path, **arrays)

    rewrite(lambda arrays: arrays["2/actions"].__setitem__((1, 5, 0), 0.123))  # the last demonstration tampered with
    with pytest.warns(UserWarning, match="demonstration 1 of task 2 differs"):
        third = generate()
    assert len(rollouts) == 8 + 2 + 6
    np.testing.assert_array_equal(third[2].actions, first[2].actions)
    rewrite(lambda arrays: arrays.__setitem__("description", np.array("other settings")))
    with pytest.warns(UserWarning, match="made from other settings"):
        generate()
    assert len(rollouts) == 16 + 6
    generate()  # rewritten whole by the regeneration: trusted again after its check
    assert len(rollouts) == 22 + 2


@pytest.mark.parametrize("dataset", ["peril/Point/expert-k3-train-v0", pathlib.Path("datasets/mine")])
def test_a_dataset_id_as_demonstrations_says_how_to_load_it(dataset: str | pathlib.Path) -> None:
    from point_tasks import tiny_peril

    with pytest.raises(TypeError) as error:
        tiny_peril(demonstrations=dataset)
    message = str(error.value)
    assert f"got the string {str(dataset)!r}" in message
    assert (
        f"load_demonstrations({str(dataset)!r}, env_id=<env id>)" in message
        and "train_tasks=[d.task for d in demos]" in message
    )
    model = tiny_peril(n_test_tasks=2)
    with pytest.raises(TypeError, match="load it first"):
        model.evaluate_tasks(model.test_tasks, demos=str(dataset), n_rollouts=1)


@pytest.mark.parametrize("noise_from", ["start", "success"])
def test_noisy_demonstrations_record_the_experts_own_action(noise_from: str) -> None:
    """DART: the env steps with the expert's action plus noise, and the demonstration records the expert's action at
    each visited state; with ``noise_from="success"`` the path is the expert's up to its first rewarded step."""
    import peril_envs
    from peril_envs.experts import expert_action

    env = gym.make("Reach2D-v0")
    tasks = peril_envs.task_split("Reach2D-v0", 2, 1)[0]
    clean = generate_demonstrations(env, tasks, 2, seed=4)
    noisy = generate_demonstrations(env, tasks, 2, seed=4, action_noise=0.3, noise_from=noise_from)
    again = generate_demonstrations(env, tasks, 2, seed=4, action_noise=0.3, noise_from=noise_from)
    for c, n, a, task in zip(clean, noisy, again, tasks):
        np.testing.assert_array_equal(n.observations, a.observations)  # reproducible, and not the noiseless entry
        np.testing.assert_array_equal(n.observations[:, 1:], n.next_observations[:, :-1])
        for j in range(2):
            first = int(np.argmax(c.sparse_rewards[j] > 0))
            assert c.sparse_rewards[j, first] == 1.0
            differs = np.any(n.observations[j] != c.observations[j], axis=1)
            assert differs.any()
            assert int(np.argmax(differs)) == (1 if noise_from == "start" else first + 2)
            # Reach2D's expert reads the observation alone: each label is its action at the state visited
            labels = np.stack([expert_action(task, obs) for obs in n.observations[j]])
            np.testing.assert_allclose(n.actions[j], np.clip(labels, -1, 1), atol=1e-6)
            # and the env did not step with it: the labels' path is the clean one
            assert not np.allclose(n.actions[j], c.actions[j])


def test_noise_on_some_action_dimensions_leaves_the_others_alone() -> None:
    """One std per action dimension: Key2D's demonstrations perturbed in the turn only, from the first rewarded step,
    keep the expert's path up to it and turn the handle off alpha after it."""
    import peril_envs

    env = gym.make("Key2D-v0")
    tasks = peril_envs.task_split("Key2D-v0", 3, 1)[0]
    clean = generate_demonstrations(env, tasks, 1, seed=2)
    turned = generate_demonstrations(env, tasks, 1, seed=2, action_noise=[0.0, 0.0, 0.5], noise_from="success")
    for c, t in zip(clean, turned):
        first = int(np.argmax(c.sparse_rewards[0] > 0))
        np.testing.assert_array_equal(t.observations[0, : first + 2], c.observations[0, : first + 2])
        assert t.sparse_rewards[0, first + 1 :].mean() < c.sparse_rewards[0, first + 1 :].mean()  # knocked off alpha


def test_noise_arguments_are_checked(env: gym.Env) -> None:
    tasks = tasks_of(env, 1)
    for bad in (-0.1, float("inf"), [0.1] * (env.action_space.shape[0] + 1), "much"):
        with pytest.raises(ValueError, match="action_noise must be a finite std >= 0"):
            generate_demonstrations(env, tasks, 1, expert=point_expert, action_noise=bad)
    with pytest.raises(ValueError, match="noise_from must be one of 'start', 'success'"):
        generate_demonstrations(env, tasks, 1, expert=point_expert, action_noise=0.1, noise_from="end")


def test_a_family_registers_its_own_expert(env: gym.Env, monkeypatch: pytest.MonkeyPatch) -> None:
    """The expert registry is open: without an expert registered for its id, the point family's demonstrations need
    ``expert=``; once registered (here by its module path), ``generate_demonstrations`` finds it."""
    from peril_envs import experts

    monkeypatch.setattr(experts, "_REGISTRY", dict(experts._REGISTRY))
    tasks = tasks_of(env, 2)
    with pytest.raises(ValueError, match=r"no expert is registered for the env 'PointTasks'.*register_expert"):
        generate_demonstrations(env, tasks, 1, seed=9)
    experts.register_expert("PointTasks", "point_tasks:point_expert")
    assert "PointTasks" in experts.registered_experts()
    found = generate_demonstrations(env, tasks, 1, seed=9)
    given = generate_demonstrations(env, tasks, 1, expert=point_expert, seed=9)
    np.testing.assert_array_equal(found[0].actions, given[0].actions)
    with pytest.raises(ValueError, match="'module:attribute' path"):
        experts.register_expert("PointTasks", "point_expert")
