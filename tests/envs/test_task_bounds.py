"""A task outside its family's distribution is refused by ``set_task`` (and ``reset(options={"task": ...})``) with a
ValueError naming the field and the bounds, and the env keeps the task it had (issue 18)."""

from __future__ import annotations

import math
import re

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

import peril_envs
from peril_envs import Task
from peril_envs.key2d import ALPHA_RANGE

#: per family: an env id, a task outside the distribution, and the field and bounds its message names
OUTSIDE = [
    ("Reach2D-v0", Task("Reach2D", (1500.0, 300.0)), r"Task.goal\[0\] \(x of the goal, px\) must be in \[800, 1100\]"),
    ("Reach2D-v0", Task("Reach2D", (900.0, 50.0)), r"Task.goal\[1\] \(y of the goal, px\) must be in \[200, 520\]"),
    ("Peg2D-v0", Task("Peg2D", (1000.0, 300.0)), r"Task.goal\[0\] \(x of the hole bottom, px\) must be in \[1175, 1225\]"),
    ("Stick2D-v0", Task("Stick2D", (1150.0, 700.0)), r"Task.goal\[1\] \(y of the extrusion base, px\) must be in \[200, 520"),
    ("Key2D-v0", Task("Key2D", (2000.0, 300.0), alpha=0.5), r"Task.goal\[0\] \(x of the hinge, px\) must be in \[1035, 1085"),
    ("Key2D-v0", Task("Key2D", (1060.0, 300.0), alpha=100.0), r"\|Task.alpha\| \(the handle angle, rad\) must be in \[0.2, "),
    ("Multi2D-v0", Task("Peg2D", (1500.0, 300.0)), r"Peg2D: Task.goal\[0\] .* must be in \[1175, 1225\]"),
    ("Multi2D-v0", Task("Key2D", (1060.0, 300.0), alpha=-3.0), r"Key2D: \|Task.alpha\|"),
    ("Reach3D-v0", Task("Reach3D", (0.35, 0.0, 0.9)), r"Task.goal\[2\] \(z of the goal, m\) must be in \[0.15, 0.45\]"),
]


@pytest.mark.parametrize(("env_id", "task", "message"), OUTSIDE, ids=[f"{e}-{i}" for i, (e, _, _) in enumerate(OUTSIDE)])
def test_set_task_outside_the_distribution_is_refused_and_the_task_kept(env_id: str, task: Task, message: str) -> None:
    env = gym.make(env_id)
    own = env.unwrapped.sample_tasks(1, rng=np.random.default_rng(0))[0]  # type: ignore[attr-defined]
    env.unwrapped.set_task(own)  # type: ignore[attr-defined]
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.unwrapped.set_task(task)  # type: ignore[attr-defined]
    assert env.unwrapped.get_task() == own  # type: ignore[attr-defined]
    with pytest.raises(ValueError, match=message):
        env.reset(seed=1, options={"task": task})
    assert env.unwrapped.get_task() == own  # type: ignore[attr-defined]
    env.step(env.action_space.sample())  # the env still runs its own task
    env.close()


@pytest.mark.parametrize("env_id", peril_envs.ENV_IDS)
def test_every_drawn_task_and_the_region_edges_are_accepted(env_id: str) -> None:
    env = gym.make(env_id)
    for task in env.unwrapped.sample_tasks(50, rng=np.random.default_rng(1)):  # type: ignore[attr-defined]
        env.unwrapped.set_task(task)  # type: ignore[attr-defined]
    if env_id == "Key2D-v0":
        for alpha in (ALPHA_RANGE[0], -ALPHA_RANGE[1], math.pi / 4):
            env.unwrapped.set_task(Task("Key2D", (1035.0, 520.0), alpha=alpha))  # type: ignore[attr-defined]
    env.close()


def test_peril_refuses_train_or_test_tasks_outside_the_distribution() -> None:
    from sb3_peril import PERIL

    train, test = peril_envs.task_split("Reach2D-v0", 2, 1)
    outside = Task("Reach2D", (1500.0, 300.0))
    for name, tasks in (("train_tasks", [train[0], outside]), ("test_tasks", [outside])):
        arguments = {"train_tasks": train, "test_tasks": test, name: tasks}
        venv = DummyVecEnv([lambda: gym.make("Reach2D-v0")])
        venv.env_method("set_task", test[0])
        with pytest.raises(ValueError, match=re.escape(f"{name}: the env rejects the task")):
            PERIL(venv, meta_batch_size=1, tasks_per_epoch=1, device="cpu", **arguments)
        assert venv.env_method("get_task") == [test[0]]  # the env keeps its task
        venv.close()
