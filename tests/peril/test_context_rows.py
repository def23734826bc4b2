"""The rule for a context's demonstration rows (sb3_peril.peril.context_rows): all of them where they fit, else
evenly spaced rows with the last kept, the same in training contexts (TaskBuffers) as at collection and meta-test
(PERILPolicy.cap_context); L_bc still clones every row."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from point_tasks import tiny_peril

from sb3_peril.peril.context_rows import thinned_mask, thinned_rows
from sb3_peril.peril.context_sampler import ContextSampler
from sb3_peril.peril.task_buffers import TaskBuffers


@pytest.mark.parametrize(("n_rows", "budget"), [(180, 192), (192, 192), (193, 192), (1500, 192), (7, 3), (1, 1)])
def test_thinned_rows_fit_spread_and_keep_the_last(n_rows: int, budget: int) -> None:
    kept = thinned_rows(n_rows, budget).numpy()
    if n_rows <= budget:
        np.testing.assert_array_equal(kept, np.arange(n_rows))
        return
    stride = int(np.ceil(n_rows / budget))
    assert len(kept) <= budget and kept[-1] == n_rows - 1
    assert np.all(np.diff(kept) == stride)  # evenly spaced
    assert len(kept) > budget // 2  # the smallest stride that fits: no more than half the room left unused
    assert kept[0] < stride  # from the start of the first demonstration on


def test_thinned_mask_is_thinned_rows_on_each_contexts_real_rows() -> None:
    rng = np.random.default_rng(0)
    mask = rng.random((50, 300)) < rng.uniform(0.1, 1.0, (50, 1))
    for budget in (20, 64, 400):
        thinned = thinned_mask(mask, budget)
        assert not np.any(thinned & ~mask)
        for row, kept in zip(mask, thinned):
            real = np.flatnonzero(row)
            np.testing.assert_array_equal(np.flatnonzero(kept), real[thinned_rows(len(real), budget).numpy()])


def test_training_contexts_thin_like_cap_context_and_clone_every_row() -> None:
    """Three 100-step demonstrations against 64 demonstration rows: the training context keeps the rows that
    cap_context keeps of the same demonstrations, and L_bc's rows are all 300."""
    model = tiny_peril(max_context_size=96, context_batch_size=32)
    policy = model.policy
    assert policy.max_demo_rows == 64
    buffers = TaskBuffers(1, policy.obs_dim, policy.action_dim, policy.latent_dim, max_episode_steps=100, max_demos=3)
    buffers.max_demo_rows = policy.max_demo_rows
    rng = np.random.default_rng(1)
    demos = [rng.uniform(-1, 1, (100, buffers.width)).astype(np.float32) for _ in range(3)]
    for rows in demos:
        buffers.add_demo(0, rows, 0.0)
    context, mask, _, clone_mask = ContextSampler(buffers).split_demo_rows(np.array([0]), 3, 0, np.random.default_rng(2))
    assert mask.sum() == len(thinned_rows(300, 64)) <= 64 and clone_mask.sum() == 300
    shown = th.as_tensor(context[0][mask[0]])
    every = th.as_tensor(context[0][clone_mask[0]])  # the same demonstrations in the order drawn, every row
    kept, _ = policy.cap_context(every, every[:0])
    th.testing.assert_close(shown, kept)


def test_the_package_families_keep_every_demonstration_row_at_the_cpu_budget() -> None:
    """Three 60-step demonstrations (180 rows) fit in the 192 that PERIL leaves them of a 256-row context with 64 own
    rows: thinning changes nothing there."""
    model = tiny_peril(max_context_size=256, context_batch_size=64)
    assert model.policy.max_demo_rows == 192
    mask = np.ones((4, 180), dtype=bool)
    assert thinned_mask(mask, model.policy.max_demo_rows) is mask
    np.testing.assert_array_equal(thinned_rows(180, model.policy.max_demo_rows).numpy(), np.arange(180))
