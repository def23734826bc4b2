"""Meta-test conditions: the altered tasks' moves per family (seeded, valid, of the stated size), the truncated
demonstrations' cuts, the success the env reports (Key2D's held turn), and the protocol running under each condition."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from point_tasks import tiny_peril

import peril_envs
from peril_envs.key2d import ALPHA_RANGE, HOLD_STEPS
from sb3_peril import Demonstrations, NoisyBC, generate_demonstrations
from sb3_peril.meta_test_conditions import (
    altered_task,
    check_condition,
    trial_demonstrations,
    truncated_before_reward,
)

#: family -> (how far the goal moves, along the wall only)
MOVES = {"Reach2D-v0": (60.0, False), "Peg2D-v0": (60.0, True), "Stick2D-v0": (40.0, True), "Reach3D-v0": (0.05, False)}


@pytest.mark.parametrize("env_id", [*MOVES, "Key2D-v0", "Multi2D-v0"])
def test_altered_tasks_are_seeded_valid_moves_of_the_stated_size(env_id: str) -> None:
    env = gym.make(env_id)
    tasks = peril_envs.task_split(env_id, 0, 20)[1]
    moved = [altered_task(env, task, seed) for seed, task in enumerate(tasks)]
    assert moved == [altered_task(env, task, seed) for seed, task in enumerate(tasks)]  # seeded per trial
    assert altered_task(env, tasks[0], 1) != altered_task(env, tasks[0], 2) or altered_task(env, tasks[0], 3) != moved[0]
    for task, new in zip(tasks, moved):
        assert new.family == task.family and new != task
        env.unwrapped.set_task(new)  # a valid task of the family: the env accepts it and resets on it
        env.reset(seed=0)
        family_id = f"{task.family}-v0"
        if family_id == "Key2D-v0":
            assert new.goal == task.goal and abs(new.alpha - task.alpha) >= 0.3
            assert ALPHA_RANGE[0] <= abs(new.alpha) <= ALPHA_RANGE[1]
            continue
        distance, along_wall = MOVES[family_id]
        shift = np.subtract(new.goal, task.goal)
        assert np.linalg.norm(shift) == pytest.approx(distance)
        if along_wall:
            assert shift[0] == 0.0
        assert new.alpha == task.alpha


def test_reach3d_moves_its_goal_by_the_env_s_alteration_distance() -> None:
    tasks = peril_envs.task_split("Reach3D-v0", 0, 5)[1]
    for distance in (0.022, 0.035):
        env = gym.make("Reach3D-v0", alteration_distance=distance)
        for seed, task in enumerate(tasks):
            assert np.linalg.norm(np.subtract(altered_task(env, task, seed).goal, task.goal)) == pytest.approx(distance)
    # the same trial seed moves the goal the same way, only farther
    near, far = (altered_task(gym.make("Reach3D-v0", alteration_distance=d), tasks[0], 7) for d in (0.02, 0.04))
    np.testing.assert_allclose(np.subtract(far.goal, tasks[0].goal), 2.0 * np.subtract(near.goal, tasks[0].goal))
    for bad in (0.0, -0.01, float("nan"), "far"):
        with pytest.raises(ValueError, match="alteration_distance must be a positive number of metres"):
            gym.make("Reach3D-v0", alteration_distance=bad)


def test_truncated_demonstrations_stop_before_the_first_reward() -> None:
    sparse = np.zeros((3, 6))
    sparse[0, 4:] = 1.0  # first rewarded at step 4
    sparse[2, 0:] = 1.0  # rewarded from the first step
    demos = Demonstrations(
        observations=np.arange(36, dtype=np.float32).reshape(3, 6, 2) / 36,
        actions=np.zeros((3, 6, 1)),
        sparse_rewards=sparse,
        next_observations=np.ones((3, 6, 2)),
        lengths=[6, 5, 6],
        task="t",
    )
    cut = truncated_before_reward(demos)
    assert cut.lengths.tolist() == [4, 5, 1] and cut.task == "t"
    assert all(r[:n].sum() == 0 for r, n in zip(cut.sparse_rewards[:2], cut.lengths[:2]))  # no reward row kept
    np.testing.assert_array_equal(cut.observations, demos.observations)
    expert_demos = generate_demonstrations(gym.make("Reach2D-v0"), peril_envs.task_split("Reach2D-v0", 2, 0)[0], 2)
    for d in expert_demos:
        cut = truncated_before_reward(d)
        assert (cut.lengths < d.lengths).all() and (d.sparse_rewards[np.arange(2), cut.lengths] == 1).all()


def test_an_unknown_condition_is_refused_naming_the_accepted_ones() -> None:
    with pytest.raises(ValueError, match="condition must be one of 'exact', 'altered', 'truncated', 'oracle', got 'moved'"):
        check_condition("moved")


@pytest.mark.parametrize("env_id", ["Key2D-v0", "Multi2D-v0", "Reach2D-v0"])
def test_the_env_reports_success_once_the_family_s_test_held_for_its_hold_steps(
    env_id: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    env = gym.make(env_id)
    task = next(
        t for t in env.unwrapped.sample_tasks(40, np.random.default_rng(0)) if env_id != "Multi2D-v0" or t.family == "Key2D"
    )
    env.unwrapped.set_task(task)
    env.reset(seed=0)
    family = env.unwrapped.family
    hold = HOLD_STEPS if family.name == "Key2D" else 1
    assert family.success_hold_steps == hold
    at_goal = [True, True, False, *[True] * HOLD_STEPS, False, True]  # a sweep through alpha, then a held turn
    answers = iter(at_goal)
    monkeypatch.setattr(family, "is_success", lambda distance, angle, task: next(answers))
    infos = [env.step(env.action_space.sample() * 0.0)[4] for _ in at_goal]
    assert [info["sparse_reward"] for info in infos] == [float(a) for a in at_goal]  # the reward fires at every step
    runs = np.zeros(len(at_goal), dtype=int)
    for t, a in enumerate(at_goal):
        runs[t] = (runs[t - 1] + 1 if t else 1) if a else 0
    assert [info["is_success"] for info in infos] == [bool(r >= hold) for r in runs]
    if hold > 1:
        assert [info["is_success"] for info in infos].index(True) == 2 + HOLD_STEPS  # the sweep alone solves nothing
    monkeypatch.undo()
    env.reset(seed=0)  # a new episode counts afresh
    assert not env.step(env.action_space.sample() * 0.0)[4]["is_success"]


def test_key2d_s_expert_holds_its_turn() -> None:
    env = gym.make("Key2D-v0")
    demos = generate_demonstrations(env, peril_envs.task_split("Key2D-v0", 5, 0)[0], 2)
    rewarded = [d.sparse_rewards[i, : d.lengths[i]] for d in demos for i in range(len(d.lengths))]
    longest = [max((len(run) for run in "".join("1" if r > 0 else " " for r in rows).split()), default=0) for rows in rewarded]
    assert min(longest) >= HOLD_STEPS, longest


class WithoutAlteration(gym.Wrapper):
    """An env whose task family has no ``altered_task``."""

    def get_wrapper_attr(self, name: str) -> Any:
        if name == "altered_task":
            raise AttributeError(name)
        return super().get_wrapper_attr(name)


def test_protocol_under_each_condition() -> None:
    env_id = "Reach2D-v0"
    model = tiny_peril(env_id, expert=None, n_train_tasks=6, n_test_tasks=2, max_episode_steps=20)
    model.learn()
    task = model.test_tasks[0]
    demos = generate_demonstrations(model.make_single_env(), [task], model.n_demos, seed=3)[0]
    with pytest.raises(ValueError, match="pass demos=None"):
        model.adapt(task, demos, n_rollouts=1, condition="altered")
    result = model.adapt(task, None, n_rollouts=2, condition="altered", seed=4)
    assert result.demonstrated_task != task and result.task == task
    assert result.demonstrated_task == altered_task(model.make_single_env(), task, 4)
    assert model.adapt(task, demos, n_rollouts=1, condition="truncated").demonstrated_task == task
    shown, _ = trial_demonstrations(model.make_single_env(), task, demos, "truncated", lambda t: pytest.fail("generated"), 0)
    assert shown is not None and shown.lengths is not None
    for cut, full, rewards in zip(shown.lengths, demos.lengths, demos.sparse_rewards):
        assert rewards[:cut].sum() == 0 and ((cut < full and rewards[cut] == 1) or (cut == full and rewards.sum() == 0))
    for condition in ("exact", "altered", "truncated"):
        summary = model.evaluate_tasks(n_rollouts=2, n_trials=2, condition=condition)
        assert summary["condition"] == condition and summary["n_trials"] == 4
    bc = NoisyBC(env_id, n_steps=20)
    summary = bc.evaluate_tasks(model.test_tasks, None, n_rollouts=1, condition="altered")
    assert summary["condition"] == "altered"
    assert all(r.demonstrated_task != r.task for r in summary["results"])
    toy = tiny_peril()
    with pytest.raises(TypeError, match="altered_task"):
        toy.adapt(toy.test_tasks[0], None, n_rollouts=1, condition="altered", env=WithoutAlteration(toy.make_single_env()))
