"""Scripted experts: demonstrators that use privileged task information, with SB3's ``predict`` signature.

>>> env = gymnasium.make("Peg2D-v0")
>>> expert = expert_for(env)
>>> obs, _ = env.reset(seed=0)
>>> action, _ = expert.predict(obs)
"""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from peril_envs.experts.planar import insertion_action, reach2d_action
from peril_envs.experts.reach3d import reach3d_action
from peril_envs.tasks import Task

__all__ = ["ScriptedExpert", "expert_action", "expert_for"]


def _reach2d(task: Task, obs: np.ndarray, handle_angle: float) -> np.ndarray:
    return reach2d_action(task, obs)


def _reach3d(task: Task, obs: np.ndarray, handle_angle: float) -> np.ndarray:
    return reach3d_action(task, obs)


_ACTIONS: dict[str, Callable[[Task, np.ndarray, float], np.ndarray]] = {
    "Reach2D": _reach2d,
    "Peg2D": insertion_action,
    "Stick2D": insertion_action,
    "Key2D": insertion_action,
    "Reach3D": _reach3d,
}


def expert_action(task: Task, obs: np.ndarray, handle_angle: float = 0.0) -> np.ndarray:
    """The scripted expert's action for one observation of ``task``.

    :param task: the task (privileged information).
    :param obs: one observation.
    :param handle_angle: the Key2D handle's angle (privileged), ignored by the other families.
    """
    try:
        policy = _ACTIONS[task.family]
    except KeyError:
        raise ValueError(f"no scripted expert for the family {task.family!r}; experts exist for {sorted(_ACTIONS)}") from None
    return policy(task, np.asarray(obs), handle_angle)


class ScriptedExpert:
    """The scripted expert of an environment (or of every sub-env of a VecEnv), reading each env's current task.

    :param env: a ``gymnasium.Env`` of the package (wrapped or not), or an SB3 ``VecEnv`` of them.
    """

    def __init__(self, env: gym.Env | VecEnv) -> None:
        self.env = env

    def _privileged(self) -> tuple[list[Task], list[float]]:
        """The current task and handle angle of each env."""
        if isinstance(self.env, VecEnv):
            tasks = self.env.get_attr("task")
            handles = self.env.get_attr("handle_angle") if any(t is not None and t.family == "Key2D" for t in tasks) else []
        else:
            tasks = [self.env.unwrapped.task]  # type: ignore[attr-defined]
            handles = [getattr(self.env.unwrapped, "handle_angle", 0.0)] if tasks[0] is not None else []
        if any(task is None for task in tasks):
            raise RuntimeError("the expert acts on the current task: reset the env (or set its task) first")
        return tasks, handles or [0.0] * len(tasks)

    def predict(
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """Actions for ``observation`` (one observation, or a batch for a VecEnv), as SB3's ``predict``."""
        obs = np.asarray(observation)
        tasks, handles = self._privileged()
        if isinstance(self.env, VecEnv):
            actions = np.stack([expert_action(t, o, h) for t, o, h in zip(tasks, obs, handles, strict=True)])
            return actions, state
        return expert_action(tasks[0], obs, handles[0]), state

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        return self.predict(observation)[0]


def expert_for(env: gym.Env | VecEnv) -> ScriptedExpert:
    """The scripted expert of ``env``; see :class:`ScriptedExpert`."""
    return ScriptedExpert(env)
