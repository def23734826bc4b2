"""``render()`` before ``reset()`` behaves the same in every environment of the package (the 2D ones and Reach3D).

With a render mode it raises :class:`peril_envs.task_env.ResetNeeded` (gymnasium's ``ResetNeeded``, also a
``RuntimeError``) naming the cause, on the bare env as through ``gymnasium.make``; a ``set_task`` alone does not
count as a reset, and ``close()`` needs a new ``reset()``. Without a render mode ``render()`` warns and returns
``None``, before and after ``reset()``.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import peril_envs
from peril_envs.task_env import ResetNeeded, TaskEnv

MESSAGE = r"call reset\(\) before render\(\)"


def _bare(env_id: str, render_mode: str | None) -> TaskEnv:
    env = gym.make(env_id, render_mode=render_mode).unwrapped
    assert isinstance(env, TaskEnv)
    return env


def test_reset_needed_is_gymnasiums_error_and_a_runtime_error() -> None:
    assert issubclass(ResetNeeded, gym.error.ResetNeeded) and issubclass(ResetNeeded, RuntimeError)


@pytest.mark.parametrize("env_id", peril_envs.ENV_IDS)
def test_render_before_reset_raises(env_id: str) -> None:
    env = _bare(env_id, "rgb_array")
    with pytest.raises(ResetNeeded, match=MESSAGE):
        env.render()
    env.set_task(env.sample_tasks(1, rng=np.random.default_rng(0))[0])
    with pytest.raises(ResetNeeded, match=MESSAGE):  # a task is set, but no world is built yet
        env.render()
    env.close()
    made = gym.make(env_id, render_mode="rgb_array")
    with pytest.raises(gym.error.ResetNeeded):
        made.render()
    made.close()


@pytest.mark.parametrize("env_id", peril_envs.ENV_IDS)
def test_render_after_close_needs_a_reset(env_id: str) -> None:
    env = _bare(env_id, "rgb_array")
    env.reset(seed=0)
    env.close()
    with pytest.raises(ResetNeeded, match=MESSAGE):
        env.render()


@pytest.mark.parametrize("env_id", [i for i in peril_envs.ENV_IDS if i != "Reach3D-v0"])
def test_render_after_reset_draws_a_frame(env_id: str) -> None:
    env = _bare(env_id, "rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert isinstance(frame, np.ndarray) and frame.dtype == np.uint8 and frame.ndim == 3
    env.close()
    env.reset(seed=0)  # a reset after close builds the world again
    assert isinstance(env.render(), np.ndarray)
    env.close()


@pytest.mark.parametrize("env_id", peril_envs.ENV_IDS)
def test_render_without_a_mode_warns_and_returns_none(env_id: str) -> None:
    env = _bare(env_id, None)
    for reset in (False, True):
        if reset:
            env.reset(seed=0)
        with pytest.warns(UserWarning, match="render_mode"):
            assert env.render() is None
    env.close()
