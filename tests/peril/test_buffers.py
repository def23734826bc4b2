"""TaskBuffers: sampling shapes, per-task isolation, rings, encoder clearing and demonstration augmentation."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_peril.peril.context_sampler import ContextSampler
from sb3_peril.peril.task_buffers import TaskBuffers


def filled(n_tasks: int = 3, replay_capacity: int = 50) -> TaskBuffers:
    buffers = TaskBuffers(
        n_tasks,
        obs_dim=2,
        action_dim=2,
        latent_dim=3,
        replay_capacity=replay_capacity,
        encoder_capacity=40,
        max_episode_steps=10,
        max_demos=3,
        descriptor_dim=2,
    )
    for task in range(n_tasks):
        value = float(task)
        for _ in range(2):
            t = 10
            buffers.add_trajectory(
                task,
                obs=np.full((t, 2), value),
                actions=np.full((t, 2), value),
                rewards=np.full(t, value),
                sparse_rewards=np.full(t, value),
                next_obs=np.full((t, 2), value),
                dones=np.zeros(t),
                latent=np.full(3, value),
                log_probs=np.full(t, value),
            )
        buffers.add_demo(task, np.full((10, buffers.width), value), ret=value)
    return buffers


def test_sample_shapes() -> None:
    buffers = filled()
    rng = np.random.default_rng(0)
    tasks = np.array([0, 2])
    rb = ContextSampler(buffers).sample_replay(tasks, 7, rng)
    assert rb.observations.shape == (2, 7, 2) and rb.actions.shape == (2, 7, 2)
    assert rb.next_observations.shape == (2, 7, 2)
    assert rb.rewards.shape == rb.sparse_rewards.shape == rb.dones.shape == (2, 7)
    ctx = ContextSampler(buffers).sample_context(tasks, n_demos=2, n_explore=5, rng=rng)
    assert ctx.context.shape == (2, 2 * 10 + 5, buffers.width)
    assert ctx.mask.shape == ctx.demo_mask.shape == (2, 25)
    # one demo per task exists: 10 demo rows + 5 exploration rows are real
    assert ctx.mask.sum(1).tolist() == [15, 15] and ctx.demo_mask.sum(1).tolist() == [10, 10]
    traj = ContextSampler(buffers).sample_trajectories(tasks, rng)
    assert traj.context.shape == (2, 10, buffers.width) and traj.latents.shape == (2, 3)
    assert traj.log_probs.shape == (2, 10) and bool(traj.valid.all()) and traj.mask.sum().item() == 20
    assert ContextSampler(buffers).sample_descriptors(tasks).shape == (2, 2)


def test_per_task_isolation() -> None:
    buffers = filled()
    rng = np.random.default_rng(1)
    tasks = np.array([2, 0, 1])
    rb = ContextSampler(buffers).sample_replay(tasks, 64, rng)
    for row, task in enumerate(tasks):
        assert bool((rb.observations[row] == task).all()) and bool((rb.rewards[row] == task).all())
    ctx = ContextSampler(buffers).sample_context(tasks, 1, 16, rng)
    traj = ContextSampler(buffers).sample_trajectories(tasks, rng)
    for row, task in enumerate(tasks):
        assert bool((ctx.context[row][ctx.mask[row]] == task).all())
        assert bool((traj.context[row][traj.mask[row]] == task).all()) and bool((traj.latents[row] == task).all())


def test_replay_ring_and_empty_errors() -> None:
    buffers = filled(replay_capacity=15)
    assert buffers.replay_size.tolist() == [15, 15, 15]
    assert buffers.replay_pos.tolist() == [5, 5, 5]
    empty = TaskBuffers(2, 2, 2, 3, replay_capacity=10, encoder_capacity=10, max_episode_steps=5)
    with pytest.raises(ValueError, match="empty"):
        ContextSampler(empty).sample_replay(np.array([0]), 4, np.random.default_rng(0))
    with pytest.raises(ValueError, match="tasks"):
        ContextSampler(empty).sample_replay(np.array([5]), 4, np.random.default_rng(0))
    ctx = ContextSampler(empty).sample_context(np.array([0, 1]), 2, 4, np.random.default_rng(0))
    assert not bool(ctx.mask.any())  # no demos, empty X_i: only padding
    assert not bool(ContextSampler(empty).sample_trajectories(np.array([0, 1]), np.random.default_rng(0)).valid.any())


def test_clear_encoder_only_touches_its_task() -> None:
    buffers = filled()
    buffers.clear_encoder(1)
    assert buffers.enc_size.tolist() == [20, 0, 20]
    ctx = ContextSampler(buffers).sample_context(np.array([0, 1]), 0, 4, np.random.default_rng(0))
    assert ctx.mask.sum(1).tolist() == [4, 0]
    assert buffers.replay_size[1] == 20  # B_i is kept


def test_encoder_capacity_drops_extra_transitions() -> None:
    buffers = filled()
    for _ in range(5):
        buffers.add_trajectory(
            0,
            np.zeros((10, 2)),
            np.zeros((10, 2)),
            np.zeros(10),
            np.zeros(10),
            np.zeros((10, 2)),
            np.zeros(10),
            np.zeros(3),
            np.zeros(10),
        )
    assert buffers.enc_size[0] == buffers.encoder_capacity


def test_demo_augmentation_replaces_the_worst() -> None:
    buffers = filled()
    width = buffers.width
    assert buffers.add_demo(0, np.full((10, width), 5.0), ret=5.0)
    assert buffers.add_demo(0, np.full((10, width), 6.0), ret=6.0)
    assert buffers.demo_count[0] == 3
    assert buffers.demo_mean_return(0) == pytest.approx((0 + 5 + 6) / 3)
    assert not buffers.add_demo(0, np.full((10, width), -1.0), ret=-1.0)  # worse than every demo
    assert buffers.add_demo(0, np.full((10, width), 7.0), ret=7.0)  # replaces the return-0 demo
    assert sorted(buffers.demo_return[0].tolist()) == [5.0, 6.0, 7.0]
    with pytest.raises(ValueError, match="demonstration"):
        buffers.add_demo(0, np.zeros((10, width + 1)), ret=0.0)


def with_distinct_demos(n_demos: int = 3) -> TaskBuffers:
    """:func:`filled` buffers whose demonstration ``d`` of task ``t`` holds the value ``10 t + d + 1`` everywhere."""
    buffers = filled()
    buffers.demo_count[:] = 0
    for task in range(buffers.n_tasks):
        for d in range(n_demos):
            buffers.add_demo(task, np.full((10, buffers.width), 10.0 * task + d + 1), ret=float(d))
    return buffers


def test_heldout_demonstrations_are_cloned_and_never_in_the_context() -> None:
    buffers = with_distinct_demos()
    rng = np.random.default_rng(0)
    for _ in range(20):
        ctx = ContextSampler(buffers).sample_context(np.array([0, 1, 2]), n_demos=2, n_explore=0, rng=rng, n_heldout=1)
        for i in range(3):
            in_context = set(ctx.context[i][ctx.mask[i]][:, 0].tolist())
            cloned = set(ctx.clone_rows[i][ctx.clone_mask[i]][:, 0].tolist())
            assert len(in_context) == 2 and len(cloned) == 1 and not in_context & cloned
            assert all(10 * i < v <= 10 * i + 3 for v in in_context | cloned)  # only the task's own demonstrations


def test_without_other_demonstrations_the_context_ones_are_cloned() -> None:
    buffers = with_distinct_demos(n_demos=2)
    ctx = ContextSampler(buffers).sample_context(
        np.array([0]), n_demos=2, n_explore=0, rng=np.random.default_rng(0), n_heldout=1
    )
    assert set(ctx.clone_rows[0][ctx.clone_mask[0]][:, 0].tolist()) == {1.0, 2.0}


def test_mixed_contexts_draw_demos_only_own_only_and_both() -> None:
    buffers = with_distinct_demos()
    rng = np.random.default_rng(0)
    kinds = set()
    for _ in range(60):
        ctx = ContextSampler(buffers).sample_mixed_context(np.array([0, 1, 2]), n_demos=2, max_own=2, rng=rng, n_heldout=1)
        assert ctx.clone_mask.any(1).all()  # L_bc always has demonstrations to clone
        for i in range(3):
            values = ctx.context[i][ctx.mask[i]][:, 0]
            demo_rows = int(ctx.demo_mask[i].sum())
            own = values == float(i)  # the agent's own trajectories of task i hold the value i
            assert int((~own).sum()) == demo_rows and demo_rows in (0, 20)
            assert int(own.sum()) in (0, 10, 20)  # whole trajectories (10 steps each), at most max_own
            kinds.add((demo_rows > 0, bool(own.any())))
    assert kinds == {(True, False), (False, True), (True, True)}
