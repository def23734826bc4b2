"""The batches and contexts of PERIL's losses, drawn from the per-task buffers (:class:`ContextSampler`).

:class:`~sb3_peril.peril.task_buffers.TaskBuffers` stores the transitions, trajectories and demonstrations of every
training task; a :class:`ContextSampler` reads them to build what an update needs: replay transitions for the critics
and the actor, the hybrid or mixed contexts of the encoder (demonstrations, the agent's own rows, and the
demonstrations shown under a training condition), the rows ``L_bc`` clones, the contexts of ``L_infer``, the
prior-phase trajectories of ``L_info`` and the task descriptors of ``L_aux``. Sampling for ``R`` tasks at once returns
tensors of shape ``[R, batch, ...]`` with fancy indexing, never a Python loop per transition; every draw comes from the
generator it is given.
"""

from __future__ import annotations

import numpy as np
import torch as th

from sb3_peril.meta_test_conditions import truncated_lengths
from sb3_peril.peril.context_rows import thinned_mask
from sb3_peril.peril.samples import ContextSamples, InferenceSamples, ReplaySamples, TrajectorySamples
from sb3_peril.peril.task_buffers import TaskBuffers


class ContextSampler:
    """Draws the losses' batches and contexts from ``buffers``, on ``buffers.device``; it keeps nothing of its own, so
    that one can be made for buffers at any time (the buffers may be replaced by loaded ones).

    :param buffers: the task buffers to draw from.
    """

    def __init__(self, buffers: TaskBuffers) -> None:
        self.buffers = buffers

    def truncated_demos(self, task: int, n_demos: int, rng: np.random.Generator) -> list[np.ndarray]:
        """``n_demos`` demonstrations of ``D_i``, each cut before its first rewarded row (the ``truncated``
        condition; one never rewarded is kept whole, one rewarded from its first row keeps that row)."""
        buffers = self.buffers
        task = buffers.check_task(task)
        chosen, exists = self._choose_demos(np.array([task]), min(int(n_demos), buffers.max_demos), rng)
        slots = chosen[0][exists[0]]
        rewards = buffers.demo_context[task, slots, :, buffers.obs_dim + buffers.action_dim]
        lengths = truncated_lengths(rewards, buffers.demo_len[task, slots])
        return [buffers.demo_context[task, slot, :length] for slot, length in zip(slots, lengths)]

    def sample_replay(self, tasks: np.ndarray, batch_size: int, rng: np.random.Generator) -> ReplaySamples:
        """``batch_size`` transitions of each task of ``tasks`` from ``B_i`` (uniform, with replacement)."""
        buffers = self.buffers
        tasks = buffers.check_tasks(tasks)
        sizes = buffers.replay_size[tasks]
        if np.any(sizes == 0):
            raise ValueError(f"the replay buffers of tasks {tasks[sizes == 0].tolist()} are empty")
        idx = (rng.random((len(tasks), batch_size)) * sizes[:, None]).astype(np.int64)
        rows = tasks[:, None]
        return ReplaySamples(
            observations=self._tensor(buffers.observations[rows, idx]),
            actions=self._tensor(buffers.actions[rows, idx]),
            next_observations=self._tensor(buffers.next_observations[rows, idx]),
            rewards=self._tensor(buffers.rewards[rows, idx]),
            sparse_rewards=self._tensor(buffers.sparse_rewards[rows, idx]),
            dones=self._tensor(buffers.dones[rows, idx]),
        )

    def _choose_demos(self, tasks: np.ndarray, n_demos: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Indices ``[R, n_demos]`` of demonstrations (without replacement) and whether each exists."""
        buffers = self.buffers
        keys = rng.random((len(tasks), buffers.max_demos))
        keys[np.arange(buffers.max_demos)[None, :] >= buffers.demo_count[tasks][:, None]] = np.inf
        chosen = np.argsort(keys, axis=1)[:, :n_demos]
        return chosen, np.take_along_axis(keys, chosen, axis=1) < np.inf

    def demo_rows(self, tasks: np.ndarray, n_demos: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """``n_demos`` demonstrations of each task as padded rows ``[R, n_demos * H, width]`` and their mask."""
        buffers = self.buffers
        tasks = buffers.check_tasks(tasks)
        n_demos = min(int(n_demos), buffers.max_demos)
        chosen, exists = self._choose_demos(tasks, n_demos, rng)
        rows = tasks[:, None]
        context = buffers.demo_context[rows, chosen].reshape(len(tasks), n_demos * buffers.horizon, buffers.width)
        lengths = np.where(exists, buffers.demo_len[rows, chosen], 0)
        mask = (np.arange(buffers.horizon)[None, None, :] < lengths[:, :, None]).reshape(len(tasks), -1)
        return context, mask

    def split_demo_rows(
        self, tasks: np.ndarray, n_demos: int, n_heldout: int, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``n_demos`` demonstrations for each task's context and up to ``n_heldout`` others of the same task for
        ``L_bc`` to clone.

        :return: the context's rows ``[R, n_demos * H, width]`` and mask, and the rows to clone with their mask: the
            held-out demonstrations, or the context's own where a task has no other one.
        """
        buffers = self.buffers
        tasks = buffers.check_tasks(tasks)
        n_demos = min(int(n_demos), buffers.max_demos)
        n_all = min(n_demos + max(int(n_heldout), 0), buffers.max_demos)
        rows, mask = self.demo_rows(tasks, n_all, rng)
        split = n_demos * buffers.horizon
        context, full_mask = rows[:, :split], mask[:, :split]
        context_mask = self.thinned(full_mask)
        if n_all == n_demos:
            return context, context_mask, context, full_mask
        heldout, heldout_mask = rows[:, split:], mask[:, split:]
        no_heldout = ~heldout_mask.any(axis=1)
        if not no_heldout.any():
            return context, context_mask, heldout, heldout_mask
        # some tasks have no other demonstration: they clone their context's own
        width = max(split, heldout.shape[1])
        clone = np.zeros((len(tasks), width, buffers.width), dtype=np.float32)
        clone_mask = np.zeros((len(tasks), width), dtype=bool)
        clone[:, : heldout.shape[1]] = heldout
        clone_mask[:, : heldout.shape[1]] = heldout_mask
        clone[no_heldout, :split] = context[no_heldout]
        clone_mask[no_heldout, :split] = full_mask[no_heldout]
        return context, context_mask, clone, clone_mask

    def shown_demo_rows(self, tasks: np.ndarray, n_demos: int) -> tuple[np.ndarray, np.ndarray]:
        """The first ``n_demos`` demonstrations shown to each task under its training condition, as padded rows
        ``[R, n_demos * H, width]`` and their mask (empty for a task without)."""
        buffers = self.buffers
        tasks = buffers.check_tasks(tasks)
        n_demos = min(int(n_demos), buffers.max_demos)
        rows = buffers.shown_context[tasks, :n_demos].reshape(len(tasks), -1, buffers.width)
        lengths = np.where(buffers.shown_condition[tasks, None] > 0, buffers.shown_len[tasks, :n_demos], 0)
        return rows, self.thinned((np.arange(buffers.horizon)[None, None, :] < lengths[:, :, None]).reshape(len(tasks), -1))

    def thinned(self, mask: np.ndarray) -> np.ndarray:
        """The demonstration rows of ``mask`` (``[R, n]``) that a context keeps: at most ``max_demo_rows`` per context,
        evenly spaced (:func:`~sb3_peril.peril.context_rows.thinned_mask`); all of them without a limit."""
        return mask if self.buffers.max_demo_rows is None else thinned_mask(mask, self.buffers.max_demo_rows)

    def sample_context(
        self, tasks: np.ndarray, n_demos: int, n_explore: int, rng: np.random.Generator, n_heldout: int = 0
    ) -> ContextSamples:
        """Hybrid contexts ``c_i = {tau_E} U {x_i}``: ``n_demos`` demos of ``D_i`` and ``n_explore`` rows of ``X_i``.

        Rows of an empty ``X_i`` (or missing demos) are masked out. ``L_bc`` clones ``n_heldout`` demonstrations that
        are not in the context (see :meth:`split_demo_rows`).
        """
        buffers = self.buffers
        tasks = buffers.check_tasks(tasks)
        n = len(tasks)
        empty = np.zeros((n, 0, buffers.width), dtype=np.float32)
        parts, masks, demo_masks = [empty], [empty[..., 0] > 0], [empty[..., 0] > 0]
        clone, clone_mask = empty, empty[..., 0] > 0
        if n_demos > 0:
            demo_context, demo_mask, clone, clone_mask = self.split_demo_rows(tasks, n_demos, n_heldout, rng)
            parts.append(demo_context)
            masks.append(demo_mask)
            demo_masks.append(demo_mask)
        if n_explore > 0:
            sizes = buffers.enc_size[tasks]
            idx = (rng.random((n, n_explore)) * np.maximum(sizes, 1)[:, None]).astype(np.int64)
            parts.append(buffers.enc_context[tasks[:, None], idx])
            masks.append(np.broadcast_to(sizes[:, None] > 0, idx.shape))
            demo_masks.append(np.zeros(idx.shape, dtype=bool))
        return ContextSamples(
            context=self._tensor(np.concatenate(parts, axis=1)),
            mask=self._tensor(np.concatenate(masks, axis=1)),
            demo_mask=self._tensor(np.concatenate(demo_masks, axis=1)),
            clone_rows=self._tensor(clone),
            clone_mask=self._tensor(clone_mask),
        )

    def sample_mixed_context(
        self,
        tasks: np.ndarray,
        n_demos: int,
        max_own: int,
        rng: np.random.Generator,
        n_heldout: int = 0,
    ) -> ContextSamples:
        """Contexts drawn like meta-test contexts: per task, at random, its ``n_demos`` demonstrations only, the
        demonstrations plus 1 to ``max_own`` whole trajectories of ``X_i``, or those trajectories only.

        ``mask`` marks the rows in each context, ``demo_mask`` its demonstration rows; ``L_bc`` clones ``n_heldout``
        held-out demonstrations (see :meth:`split_demo_rows`). A task without trajectories in ``X_i`` gets its
        demonstrations only. A task whose last collection was under a training condition keeps its own
        demonstrations here: the actor and the critics act on a belief of the true task.
        """
        buffers = self.buffers
        tasks = buffers.check_tasks(tasks)
        n = len(tasks)
        demo_context, demo_exists, clone, clone_mask = self.split_demo_rows(tasks, max(n_demos, 1), n_heldout, rng)
        if n_demos <= 0:
            demo_exists = np.zeros_like(demo_exists)
            clone_mask = np.zeros_like(clone_mask)
        own_context, own_mask = self._own_trajectories(tasks, max_own, rng)
        # 0: demonstrations only, 1: demonstrations and own, 2: own only (a task of a training condition keeps its
        # demonstrations: its posterior is the target of L_infer)
        mode = rng.integers(0, 3, size=n) if n_demos > 0 else np.full(n, 2)
        has_own = np.asarray(own_mask.any(axis=1), dtype=bool)
        shown = (buffers.shown_condition[tasks] > 0) & has_own & (n_demos > 0)
        mode = np.where(has_own, np.where(shown, np.minimum(mode, 1), mode), 0)
        use_demos = (mode < 2)[:, None] & demo_exists
        use_own = (mode > 0)[:, None] & own_mask
        inference = None
        if n_demos > 0 and has_own.any() and bool((buffers.shown_condition > 0).any()):  # training conditions in use
            inference = self._inference_samples(tasks, shown, has_own, demo_context, demo_exists, own_context, own_mask, rng)
        return ContextSamples(
            context=self._tensor(np.concatenate([demo_context, own_context], axis=1)),
            mask=self._tensor(np.concatenate([use_demos, use_own], axis=1)),
            demo_mask=self._tensor(np.concatenate([use_demos, np.zeros_like(own_mask)], axis=1)),
            clone_rows=self._tensor(clone),
            clone_mask=self._tensor(clone_mask),
            inference=inference,
        )

    def _own_trajectories(self, tasks: np.ndarray, max_own: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """A random number from 1 to ``max_own`` of distinct whole trajectories of ``X_i`` per task (fewer where it has
        fewer), as padded rows ``[R, max_own * H, width]`` and their mask (each trajectory in its own ``H`` rows)."""
        buffers = self.buffers
        n, horizon = len(tasks), buffers.horizon
        max_traj = buffers.enc_traj_start.shape[1]
        keys = rng.random((n, max_traj))
        keys[np.arange(max_traj)[None, :] >= buffers.enc_traj_count[tasks][:, None]] = np.inf
        chosen = np.argsort(keys, axis=1)[:, :max_own]
        exists = np.take_along_axis(keys, chosen, axis=1) < np.inf
        exists &= np.arange(max_own)[None, :] < rng.integers(1, max_own + 1, size=(n, 1))
        steps = np.arange(horizon)[None, None, :]
        start = buffers.enc_traj_start[tasks[:, None], chosen]
        length = np.where(exists, buffers.enc_traj_len[tasks[:, None], chosen], 0)
        idx = np.minimum(start[:, :, None] + steps, buffers.encoder_capacity - 1).reshape(n, -1)
        return buffers.enc_context[tasks[:, None], idx], (steps < length[:, :, None]).reshape(n, -1)

    def _inference_samples(
        self,
        tasks: np.ndarray,
        swap: np.ndarray,
        has_own: np.ndarray,
        demo_context: np.ndarray,
        demo_exists: np.ndarray,
        own_context: np.ndarray,
        own_mask: np.ndarray,
        rng: np.random.Generator,
    ) -> InferenceSamples:
        """The contexts of ``L_infer`` for the tasks with own rows (``has_own``): demonstrations, then the agent's own
        rows.

        The demonstrations are those shown under the task's condition for a task under one, the hybrid context's
        (``demo_context``) for the others; ``swap`` marks the tasks under a condition whose hybrid context holds their
        own demonstrations instead.
        The encoder must learn when its own rows contradict the demonstrations, not that they always do (at
        meta-test, most demonstrations are right). The own rows are, half the time each, the trajectories of
        ``own_context`` (for a task under a condition, collected under the shown demonstrations, which mostly
        failed) or as many stretches of ``H`` transitions of the task's replay buffer (all its past rollouts, many of
        them rewarded): the encoder learns both to leave the demonstrations' task after a failure and to follow a
        rewarded row of its own."""
        buffers = self.buffers
        n, horizon = len(tasks), buffers.horizon
        n_windows = own_context.shape[1] // horizon
        sizes = buffers.replay_size[tasks]
        starts = (rng.random((n, n_windows)) * np.maximum(sizes, 1)[:, None]).astype(np.int64)
        idx = (starts[:, :, None] + np.arange(horizon)[None, None, :]) % np.maximum(sizes, 1)[:, None, None]
        idx = idx.reshape(n, -1)
        rows = tasks[:, None]
        replay = buffers.pack(
            buffers.observations[rows, idx],
            buffers.actions[rows, idx],
            buffers.sparse_rewards[rows, idx],
            buffers.next_observations[rows, idx],
        )
        use_replay = (rng.random(n) < 0.5) & (sizes >= horizon)
        context = np.where(use_replay[:, None, None], replay, own_context)
        # as many whole replay stretches as own trajectories were drawn (1 to max_own)
        replay_mask = np.repeat(own_mask.reshape(n, n_windows, horizon).any(2), horizon, axis=1)
        mask = np.where(use_replay[:, None], replay_mask, own_mask)
        demo_rows, demo_mask = demo_context, demo_exists
        if swap.any():
            shown_rows, shown_mask = self.shown_demo_rows(tasks, demo_context.shape[1] // horizon)
            demo_rows = np.where(swap[:, None, None], shown_rows, demo_context)
            demo_mask = np.where(swap[:, None], shown_mask, demo_exists)
        # the demonstrations not swapped and the trajectories of own_context are the hybrid context's rows, in place
        shared = np.concatenate(
            [np.broadcast_to(~swap[:, None], demo_mask.shape), np.broadcast_to(~use_replay[:, None], mask.shape)], axis=1
        )
        return InferenceSamples(
            context=self._tensor(np.concatenate([demo_rows, context], axis=1)),
            mask=self._tensor(np.concatenate([demo_mask & has_own[:, None], mask & has_own[:, None]], axis=1)),
            own=self._tensor(np.concatenate([np.zeros_like(demo_mask), mask], axis=1)),
            tasks=self._tensor(has_own),
            shared=self._tensor(np.ascontiguousarray(shared)),
        )

    def sample_trajectories(self, tasks: np.ndarray, rng: np.random.Generator) -> TrajectorySamples:
        """One prior-phase trajectory of ``X_i`` per task, padded to ``H`` (``valid`` is False where there is none)."""
        buffers = self.buffers
        tasks = buffers.check_tasks(tasks)
        max_traj = buffers.enc_traj_start.shape[1]
        keys = rng.random((len(tasks), max_traj))
        usable = (np.arange(max_traj)[None, :] < buffers.enc_traj_count[tasks][:, None]) & buffers.enc_traj_prior[tasks]
        keys[~usable] = np.inf
        choice = np.argmin(keys, axis=1)
        valid = usable[np.arange(len(tasks)), choice]
        start = buffers.enc_traj_start[tasks, choice]
        length = np.where(valid, buffers.enc_traj_len[tasks, choice], 0)
        steps = np.arange(buffers.horizon)[None, :]
        idx = np.minimum(start[:, None] + steps, buffers.encoder_capacity - 1)
        mask = steps < length[:, None]
        rows = tasks[:, None]
        return TrajectorySamples(
            context=self._tensor(buffers.enc_context[rows, idx]),
            mask=self._tensor(mask),
            latents=self._tensor(buffers.enc_traj_latent[tasks, choice]),
            log_probs=self._tensor(buffers.enc_log_probs[rows, idx]),
            valid=self._tensor(valid),
        )

    def sample_descriptors(self, tasks: np.ndarray) -> th.Tensor:
        """Privileged task descriptors ``[R, |b|]`` (for ``L_aux``)."""
        return self._tensor(self.buffers.descriptors[self.buffers.check_tasks(tasks)])

    def _tensor(self, array: np.ndarray) -> th.Tensor:
        return th.as_tensor(array, device=self.buffers.device)
