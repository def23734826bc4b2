"""Multi2D: one environment whose tasks span the four 2D families; the family is part of the task."""

from __future__ import annotations

from collections.abc import Sequence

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

    ``sample_tasks(n)`` cycles through the drawn families (``n = 40`` gives 10 of each of four); a reset without a
    set task draws the family uniformly among them. ``set_task`` accepts a task of any 2D family, drawn or not, so
    that a model meta-trained without a family can be adapted to it (the paper's out-of-family study, Figure 6):
    ``gym.make("Multi2D-v0", families=("Reach2D", "Peg2D", "Key2D"))`` never draws a Stick2D task.

    :param families: the families whose tasks the env draws, in the order ``sample_tasks`` cycles through them
        (default all four).
    """

    def __init__(
        self,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (640, 360),
        terminate_on_success: bool = False,
        families: Sequence[str] | None = None,
    ) -> None:
        drawn = FAMILIES_2D if families is None else tuple(families)
        if isinstance(families, str) or not drawn or len(set(drawn)) != len(drawn) or not set(drawn) <= set(FAMILIES_2D):
            raise ValueError(
                f"families must be distinct names among {', '.join(FAMILIES_2D)} (at least one), got {families!r}"
            )
        self._members: dict[str, PlanarFamily] = {f.name: f for f in (Reach2D(), Peg2D(), Stick2D(), Key2D())}
        super().__init__(self._members[drawn[0]], render_mode, render_size, terminate_on_success)
        self.families = FAMILIES_2D
        self.drawn_families: tuple[str, ...] = drawn

    def family_of(self, task: Task) -> PlanarFamily:
        return self._members[task.family]

    def _draw_task(self, rng: np.random.Generator, index: int | None = None) -> Task:
        drawn = self.drawn_families
        name = drawn[int(rng.integers(len(drawn)))] if index is None else drawn[index % len(drawn)]
        return self._members[name].sample_task(rng)
