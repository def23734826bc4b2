"""``peril_envs.wrappers.TaskDescriptorObservation``: the observation with the task descriptor appended."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import peril_envs  # noqa: F401  (registers the ids)
from peril_envs.wrappers import TaskDescriptorObservation


@pytest.mark.parametrize("env_id", ["Peg2D-v0", "Reach3D-v0"])
def test_descriptor_is_appended_and_follows_the_task(env_id: str) -> None:
    env = gym.make(env_id)
    wrapped = TaskDescriptorObservation(gym.make(env_id))
    tasks = env.unwrapped.sample_tasks(2, rng=np.random.default_rng(3))  # type: ignore[attr-defined]
    n_obs = env.observation_space.shape[0]  # type: ignore[index]
    descriptors = []
    for task in tasks:
        obs, _ = env.reset(seed=1, options={"task": task})
        full, _ = wrapped.reset(seed=1, options={"task": task})
        descriptor = np.asarray(env.unwrapped.task_descriptor(task))  # type: ignore[attr-defined]
        assert full.shape == (n_obs + descriptor.size,) and full in wrapped.observation_space
        np.testing.assert_allclose(full[:n_obs], obs, rtol=0, atol=1e-6)
        np.testing.assert_allclose(full[n_obs:], descriptor, rtol=0, atol=1e-6)
        stepped, *_ = wrapped.step(wrapped.action_space.sample())
        np.testing.assert_allclose(stepped[n_obs:], descriptor, rtol=0, atol=1e-6)  # constant within the episode
        descriptors.append(full[n_obs:])
    assert not np.allclose(descriptors[0], descriptors[1])  # another task, another descriptor


def test_env_without_task_descriptor_is_rejected() -> None:
    with pytest.raises(TypeError, match="task_descriptor"):
        TaskDescriptorObservation(gym.make("Pendulum-v1"))
