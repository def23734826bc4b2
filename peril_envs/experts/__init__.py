"""Scripted experts: demonstrators that use privileged task information, with SB3's ``predict`` signature.

>>> env = gymnasium.make("Peg2D-v0")
>>> expert = expert_for(env)
>>> obs, _ = env.reset(seed=0)
>>> action, _ = expert.predict(obs)

The registry is open: a task family registers the factory of its expert under its env id's name
(``register_expert("Peg2D", ScriptedExpert)``; a ``"module:attribute"`` string is imported on first use, so that a
family whose expert needs an optional package registers it without importing it), and :func:`expert_for` finds it
from the env's spec. The package's own families are registered here, the Meta-World adapter's too.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from peril_envs import ENV_IDS, METAWORLD_IDS
from peril_envs.experts.planar import insertion_action, reach2d_action
from peril_envs.experts.reach3d import reach3d_action
from peril_envs.tasks import Task

__all__ = ["ScriptedExpert", "expert_action", "expert_for", "register_expert", "registered_experts"]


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


#: a factory of experts: ``env -> expert`` (an object with SB3's ``predict``), or its ``"module:attribute"`` path
ExpertFactory = Callable[[Any], Any] | str

_REGISTRY: dict[str, ExpertFactory] = {}


def register_expert(name: str, factory: ExpertFactory) -> None:
    """Register the expert of the task family whose env ids are named ``name`` (``"Peg2D"`` for ``"Peg2D-v0"``).

    :param name: the env id's name (gymnasium's ``spec.name``).
    :param factory: a callable ``env -> expert``, or its ``"module:attribute"`` path, imported on first use.
    :raises ValueError: for an empty name or a path without ``:``.
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"name must be the name of an env id (such as 'Peg2D' for 'Peg2D-v0'), got {name!r}")
    if isinstance(factory, str) and ":" not in factory:
        raise ValueError(f"factory must be a callable or a 'module:attribute' path, got {factory!r}")
    _REGISTRY[name] = factory


def registered_experts() -> list[str]:
    """The env id names with a registered expert."""
    return sorted(_REGISTRY)


def _spec_name(env: gym.Env | VecEnv) -> str | None:
    spec = env.get_attr("spec", indices=0)[0] if isinstance(env, VecEnv) else getattr(env, "spec", None)
    if spec is None and not isinstance(env, VecEnv):
        spec = getattr(env.unwrapped, "spec", None)
    return getattr(spec, "name", None)


def _families(env: gym.Env | VecEnv) -> tuple[str, ...]:
    """The task families an env of the package accepts (``()`` for another env)."""
    try:
        families = env.get_attr("families", indices=0)[0] if isinstance(env, VecEnv) else env.unwrapped.families  # type: ignore[attr-defined]
    except AttributeError:
        return ()
    return tuple(families) if isinstance(families, tuple) else ()


def expert_for(env: gym.Env | VecEnv) -> Any:
    """The expert of ``env``: the registered factory of its env id's name, called on ``env``; for an env of the
    package's families without a registered id (no spec, or an id of your own), :class:`ScriptedExpert`.

    :raises ValueError: for another env whose family registered no expert.
    """
    name = _spec_name(env)
    factory = None if name is None else _REGISTRY.get(name)
    families = _families(env)
    if factory is None and families and all(family in _ACTIONS for family in families):
        return ScriptedExpert(env)
    if factory is None:
        raise ValueError(
            f"no expert is registered for the env {name!r}; experts are registered for {', '.join(registered_experts())} "
            "(peril_envs.experts.register_expert), or pass expert=... yourself"
        )
    if isinstance(factory, str):
        module, attribute = factory.split(":", 1)
        factory = getattr(importlib.import_module(module), attribute)
    return factory(env)


for _env_id in (*ENV_IDS, *METAWORLD_IDS):
    register_expert(
        _env_id.rsplit("-v", 1)[0],
        "peril_envs.experts.metaworld:MetaWorldExpert" if _env_id in METAWORLD_IDS else ScriptedExpert,
    )
