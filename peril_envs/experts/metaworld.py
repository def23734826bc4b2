"""The expert of the Meta-World adapter: Meta-World's own scripted policy of the current task's environment class,
given the hidden goal (privileged, as the paper's expert is), with seeded Gaussian action noise so that the ``k``
demonstrations of a task differ (Meta-World's reset is deterministic per task)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from peril_envs.metaworld import GOAL_SLOT, MetaWorldEnv

__all__ = ["DEMONSTRATION_NOISE", "MetaWorldExpert"]

#: std of the expert's action noise (actions are in [-1, 1]); push still succeeded 9 of 9 times with it
DEMONSTRATION_NOISE = 0.1


class MetaWorldExpert:
    """Meta-World's scripted policy (``metaworld.policies.ENV_POLICY_MAP``) of the current task's class, in a Meta-World
    env of the package (ML1's or ML10's).

    The noise is drawn from the env's ``np_random``, so a seeded ``reset`` makes a demonstration reproducible.

    :param env: an env of ``ML1-<name>-v3`` or ``ML10-v3`` (wrapped or not).
    :param noise: std of the Gaussian action noise (0: Meta-World's policy as it is).
    """

    def __init__(self, env: gym.Env, noise: float = DEMONSTRATION_NOISE) -> None:
        from metaworld.policies import ENV_POLICY_MAP

        world = env.unwrapped
        if not isinstance(world, MetaWorldEnv):
            raise TypeError(f"MetaWorldExpert acts in a Meta-World env of peril_envs.metaworld, got {type(world).__name__}")
        if not (np.isfinite(noise) and noise >= 0):
            raise ValueError(f"noise must be a finite number >= 0, got {noise!r}")
        self.env, self.noise = world, float(noise)
        self._policy_classes = ENV_POLICY_MAP
        self._policies: dict[str, Any] = {}

    @property
    def policy(self) -> Any:
        """Meta-World's scripted policy of the current task's class."""
        name = self.env.env_name
        if name not in self._policies:
            self._policies[name] = self._policy_classes[name]()
        return self._policies[name]

    def predict(
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """The action for one observation (SB3's ``predict``): the policy's on the observation with the goal written
        back into it, plus the noise, clipped to [-1, 1]."""
        obs = np.array(observation, dtype=np.float64)
        obs[GOAL_SLOT] = self.env.goal_position
        action = np.asarray(self.policy.get_action(obs), dtype=np.float64)
        if self.noise > 0:
            action = action + self.env.np_random.normal(0.0, self.noise, action.shape)
        return np.clip(action, -1.0, 1.0).astype(np.float32), state
