"""Training under the meta-test conditions: a task collected under a condition keeps its own demonstrations in the
contexts the actor and the critics act on."""

from __future__ import annotations

from typing import Any

import numpy as np
from test_buffers import with_distinct_demos

from sb3_peril.peril.context_sampler import ContextSampler


def _shown(buffers: Any, task: int, value: float) -> None:
    """Show ``task`` two demonstrations of a training condition (``altered``, code 1) whose rows all hold ``value``."""
    buffers.set_shown(task, [np.full((10, buffers.width), value, dtype=np.float32)] * 2, 1)


def test_a_task_under_a_condition_keeps_its_own_demonstrations_in_its_context() -> None:
    buffers = with_distinct_demos()
    _shown(buffers, 1, -5.0)
    rng = np.random.default_rng(0)
    for _ in range(10):
        ctx = ContextSampler(buffers).sample_mixed_context(np.array([0, 1, 2]), 2, 2, rng, n_heldout=1)
        assert ctx.demo_mask[1].any() and all(10 < v <= 13 for v in ctx.context[1][ctx.demo_mask[1]][:, 0].tolist())
