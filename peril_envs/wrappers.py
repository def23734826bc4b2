"""Wrappers of the package's environments."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np


class TaskDescriptorObservation(gym.ObservationWrapper[np.ndarray, np.ndarray, np.ndarray]):
    """Appends the task descriptor (the normalised goal) to the observation: the full state a privileged expert
    sees, e.g. to train the paper's SAC expert instead of using the scripted one.

    :param env: an environment of the package (wrapped or not).
    """

    def __init__(self, env: gym.Env[np.ndarray, np.ndarray]) -> None:
        super().__init__(env)
        if not hasattr(env.unwrapped, "task_descriptor"):
            raise TypeError(f"env must be an environment with a task_descriptor() method, got {env.unwrapped!r}")
        space = env.observation_space
        if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
            raise TypeError(f"env.observation_space must be a 1-D Box, got {space}")
        descriptor_size = self._descriptor_size(env)
        low = np.concatenate([space.low, -np.ones(descriptor_size, dtype=np.float32)])
        high = np.concatenate([space.high, np.ones(descriptor_size, dtype=np.float32)])
        self._low, self._high = low, high
        self.observation_space = gym.spaces.Box(low, high, dtype=np.float32)

    @staticmethod
    def _descriptor_size(env: gym.Env[Any, Any]) -> int:
        task = env.unwrapped.sample_tasks(1, rng=np.random.default_rng(0))[0]  # type: ignore[attr-defined]
        return int(np.asarray(env.unwrapped.task_descriptor(task)).size)  # type: ignore[attr-defined]

    def observation(self, observation: np.ndarray) -> np.ndarray:
        descriptor = self.env.unwrapped.task_descriptor()  # type: ignore[attr-defined]
        full = np.concatenate([observation, descriptor]).astype(np.float32)
        return np.clip(full, self._low, self._high)
