"""The PERIL task families as Gymnasium environments.

Importing the package registers ``Reach2D-v0``, ``Peg2D-v0``, ``Stick2D-v0``, ``Key2D-v0`` (pymunk),
``Reach3D-v0`` (MuJoCo) and ``Multi2D-v0`` (the four 2D families in one env), each with ``max_episode_steps=60``;
and Meta-World's ``ML1-reach-v3``, ``ML1-push-v3``, ``ML1-pick-place-v3`` and ``ML10-v3`` (:mod:`peril_envs.metaworld`,
the extra ``sb3-peril[metaworld]``), with Meta-World's 500 steps.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from peril_envs.metaworld import HORIZON as ML1_HORIZON
from peril_envs.metaworld import ML1_ENVS, ML1_IDS, ML10_ID, MetaWorldTask
from peril_envs.tasks import FAMILIES, FAMILIES_2D, Task, task_split

__all__ = [
    "ENV_IDS",
    "FAMILIES",
    "FAMILIES_2D",
    "MAX_EPISODE_STEPS",
    "METAWORLD_IDS",
    "ML1_IDS",
    "TASK_TYPES",
    "Task",
    "task_split",
]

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

#: the task types of the package other than :class:`Task`, which ``task_from_dict`` rebuilds from plain data
TASK_TYPES = (MetaWorldTask,)

# Meta-World's ML1 environments and ML10 (they need the extra ``sb3-peril[metaworld]``; ids in ``METAWORLD_IDS``)
for _name, _env_id in zip(ML1_ENVS, ML1_IDS):
    if _env_id not in registry:
        register(
            id=_env_id,
            entry_point="peril_envs.metaworld:ML1Env",
            kwargs={"env_name": _name},
            max_episode_steps=ML1_HORIZON,
        )
if ML10_ID not in registry:
    register(id=ML10_ID, entry_point="peril_envs.metaworld:ML10Env", max_episode_steps=ML1_HORIZON)
#: the registered ids of the Meta-World adapter (ML1's environments, then ML10)
METAWORLD_IDS = (*ML1_IDS, ML10_ID)
