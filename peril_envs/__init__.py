"""The PERIL task families as Gymnasium environments.

Importing the package registers ``Reach2D-v0``, ``Peg2D-v0``, ``Stick2D-v0``, ``Key2D-v0`` (pymunk),
``Reach3D-v0`` (MuJoCo) and ``Multi2D-v0`` (the four 2D families in one env), each with ``max_episode_steps=60``.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from peril_envs.tasks import FAMILIES, FAMILIES_2D, Task, task_split

__all__ = ["ENV_IDS", "FAMILIES", "FAMILIES_2D", "MAX_EPISODE_STEPS", "Task", "task_split"]

MAX_EPISODE_STEPS = 60

_ENTRY_POINTS = {
    "Reach2D-v0": "peril_envs.reach2d:Reach2DEnv",
    "Peg2D-v0": "peril_envs.peg2d:Peg2DEnv",
    "Stick2D-v0": "peril_envs.stick2d:Stick2DEnv",
    "Key2D-v0": "peril_envs.key2d:Key2DEnv",
    "Reach3D-v0": "peril_envs.reach3d:Reach3DEnv",
    "Multi2D-v0": "peril_envs.multi2d:Multi2DEnv",
}
#: the registered environment ids
ENV_IDS = tuple(_ENTRY_POINTS)

for _env_id, _entry_point in _ENTRY_POINTS.items():
    if _env_id not in registry:
        register(id=_env_id, entry_point=_entry_point, max_episode_steps=MAX_EPISODE_STEPS)
