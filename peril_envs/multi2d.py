"""Multi2D: one environment whose tasks span the four 2D families; the family is part of the task."""

from __future__ import annotations

import numpy as np

from peril_envs.key2d import Key2D
from peril_envs.peg2d import Peg2D
from peril_envs.planar_env import PlanarTaskEnv
from peril_envs.planar_family import PlanarFamily
from peril_envs.reach2d import Reach2D
from peril_envs.stick2d import Stick2D
from peril_envs.tasks import FAMILIES_2D, Task


class Multi2DEnv(PlanarTaskEnv):
    """``Multi2D-v0``: tasks of Reach2D, Peg2D, Stick2D and Key2D; geometry and effector follow the task's family.

    ``sample_tasks(n)`` cycles through the families (``n = 40`` gives 10 of each); a reset without a set task
    draws the family uniformly.
    """

    def __init__(
        self, render_mode: str | None = None, render_size: tuple[int, int] = (640, 360), terminate_on_success: bool = False
    ) -> None:
        self._members: dict[str, PlanarFamily] = {f.name: f for f in (Reach2D(), Peg2D(), Stick2D(), Key2D())}
        super().__init__(self._members["Reach2D"], render_mode, render_size, terminate_on_success)
        self.families = FAMILIES_2D

    def family_of(self, task: Task) -> PlanarFamily:
        return self._members[task.family]

    def _draw_task(self, rng: np.random.Generator, index: int | None = None) -> Task:
        name = FAMILIES_2D[int(rng.integers(len(FAMILIES_2D)))] if index is None else FAMILIES_2D[index % len(FAMILIES_2D)]
        return self._members[name].sample_task(rng)
