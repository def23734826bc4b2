"""Scripted expert of Reach3D: a proportional controller towards the (privileged) goal."""

from __future__ import annotations

import numpy as np

from peril_envs.reach3d import BASE, CONTROL_DT, MAX_SPEED, WORKSPACE_SCALE
from peril_envs.tasks import Task

__all__ = ["reach3d_action"]

#: fraction of the remaining distance to cover in one control step (below 1: the actuators lag a little)
GAIN = 0.9


def reach3d_action(task: Task, obs: np.ndarray) -> np.ndarray:
    """Action of the scripted expert for one Reach3D observation (stateless).

    Commands the velocity that would cover ``GAIN`` of the remaining offset to the goal in one control step, scaled
    down as a whole (direction kept) so that no component leaves ``[-1, 1]``.

    :param task: the Reach3D task (its goal is the privileged information the expert uses).
    :param obs: one observation of ``Reach3D-v0``, ``(P - BASE) / WORKSPACE_SCALE``.
    :return: float32 action of shape (3,) in ``[-1, 1]``.
    """
    if task.family != "Reach3D":
        raise ValueError(f"reach3d_action expects a task of the family Reach3D, got {task.family}")
    effector = np.asarray(obs, dtype=np.float64).reshape(3) * WORKSPACE_SCALE
    offset = np.asarray(task.goal, dtype=np.float64) - BASE - effector
    velocity = GAIN * offset / (MAX_SPEED * CONTROL_DT)
    peak = float(np.max(np.abs(velocity)))
    if peak > 1.0:
        velocity /= peak
    return velocity.astype(np.float32)
