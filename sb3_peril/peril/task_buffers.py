"""Per-task buffers of PERIL, stored for all tasks at once in vectorised numpy arrays.

For each training task ``i`` (paper section 3.5, Algorithm 2):

- the replay buffer ``B_i`` (a ring of transitions: observations, actions, dense and sparse rewards, next observations,
  terminations, the latent ``z`` the trajectory was collected with and the behaviour log-probability of the action);
- the encoder buffer ``X_i`` (the recent transitions, as whole trajectories, cleared at each collection epoch of
  the task);
- the demonstration buffer ``D_i`` (the ``k`` demonstrations of the task, augmented online with good trajectories);
- the shown demonstrations ``D'_i`` of a training condition (:mod:`sb3_peril.meta_test_conditions`): when the task
  was last collected with a context of altered or truncated demonstrations, those demonstrations; with the task's
  own trajectories they make the context that ``L_infer`` trains to infer the true task from.

Transitions of contexts are packed as ``(o, a, r_sparse, o')`` rows of width ``2|o| + |a| + 1``. Sampling for ``R``
tasks at once returns tensors of shape ``[R, batch, ...]`` with fancy indexing, never a Python loop per transition.
"""

from __future__ import annotations

import numpy as np
import torch as th

from sb3_peril import __version__
from sb3_peril.meta_test_conditions import truncated_lengths
from sb3_peril.peril.context_rows import thinned_mask
from sb3_peril.peril.samples import ContextSamples, InferenceSamples, ReplaySamples, TrajectorySamples


class TaskBuffers:
    """Replay, encoder and demonstration buffers of ``n_tasks`` tasks.

    :param n_tasks: number of (training) tasks.
    :param obs_dim: size of an observation.
    :param action_dim: size of an action.
    :param latent_dim: size of ``z``.
    :param replay_capacity: transitions kept per task in ``B_i`` (a ring).
    :param encoder_capacity: transitions kept per task in ``X_i`` (extra ones are dropped until the next clear).
    :param max_episode_steps: longest trajectory ``H``.
    :param max_demos: demonstrations kept per task in ``D_i`` (augmentation replaces the worst when full).
    :param max_demo_rows: most demonstration rows in a training context (``None``: all), thinned beyond it
        (:mod:`sb3_peril.peril.context_rows`).
    :param descriptor_dim: size of the privileged task descriptor ``b`` (for ``L_aux``).
    :param device: device of the sampled tensors.
    """

    def __init__(
        self,
        n_tasks: int,
        obs_dim: int,
        action_dim: int,
        latent_dim: int,
        replay_capacity: int = 25_000,
        encoder_capacity: int = 480,
        max_episode_steps: int = 60,
        max_demos: int = 10,
        descriptor_dim: int = 2,
        device: th.device | str = "cpu",
        max_demo_rows: int | None = None,
    ) -> None:
        for name, value in (
            ("n_tasks", n_tasks),
            ("replay_capacity", replay_capacity),
            ("encoder_capacity", encoder_capacity),
            ("max_episode_steps", max_episode_steps),
            ("max_demos", max_demos),
        ):
            if int(value) != value or value < 1:
                raise ValueError(f"TaskBuffers: {name} must be a positive integer, got {value!r}")
        self.n_tasks = int(n_tasks)
        self.obs_dim = int(obs_dim)
        self.action_dim = int(action_dim)
        self.latent_dim = int(latent_dim)
        self.width = 2 * self.obs_dim + self.action_dim + 1
        self.replay_capacity = int(replay_capacity)
        self.encoder_capacity = int(encoder_capacity)
        self.horizon = int(max_episode_steps)
        self.max_demos = int(max_demos)
        self.descriptor_dim = int(descriptor_dim)
        self.device = th.device(device)
        self.max_demo_rows = None if max_demo_rows is None else int(max_demo_rows)
        #: the sb3-peril version of the buffers, checked when they are loaded (:mod:`sb3_peril.peril.saved_models`)
        self.sb3_peril_version = __version__
        self._allocate()

    def _allocate(self) -> None:
        """The arrays of every buffer, zero-filled."""
        n, f32 = self.n_tasks, np.float32
        # B_i: replay ring per task
        self.observations = np.zeros((n, self.replay_capacity, self.obs_dim), dtype=f32)
        self.actions = np.zeros((n, self.replay_capacity, self.action_dim), dtype=f32)
        self.next_observations = np.zeros((n, self.replay_capacity, self.obs_dim), dtype=f32)
        self.rewards = np.zeros((n, self.replay_capacity), dtype=f32)
        self.sparse_rewards = np.zeros((n, self.replay_capacity), dtype=f32)
        self.dones = np.zeros((n, self.replay_capacity), dtype=f32)
        self.latents = np.zeros((n, self.replay_capacity, self.latent_dim), dtype=f32)
        self.log_probs = np.zeros((n, self.replay_capacity), dtype=f32)
        self.replay_pos = np.zeros(n, dtype=np.int64)
        self.replay_size = np.zeros(n, dtype=np.int64)
        # X_i: encoder buffer (whole trajectories, packed context rows)
        max_traj = self.encoder_capacity  # upper bound on the number of trajectories
        self.enc_context = np.zeros((n, self.encoder_capacity, self.width), dtype=f32)
        self.enc_log_probs = np.zeros((n, self.encoder_capacity), dtype=f32)
        self.enc_size = np.zeros(n, dtype=np.int64)
        self.enc_traj_start = np.zeros((n, max_traj), dtype=np.int64)
        self.enc_traj_len = np.zeros((n, max_traj), dtype=np.int64)
        self.enc_traj_latent = np.zeros((n, max_traj, self.latent_dim), dtype=f32)
        self.enc_traj_prior = np.zeros((n, max_traj), dtype=bool)
        self.enc_traj_count = np.zeros(n, dtype=np.int64)
        # D_i: demonstrations
        self.demo_context = np.zeros((n, self.max_demos, self.horizon, self.width), dtype=f32)
        self.demo_len = np.zeros((n, self.max_demos), dtype=np.int64)
        self.demo_return = np.zeros((n, self.max_demos), dtype=np.float64)
        self.demo_count = np.zeros(n, dtype=np.int64)
        # D'_i: the demonstrations shown under the condition of the task's last collection (0: exact, none)
        self.shown_context = np.zeros((n, self.max_demos, self.horizon, self.width), dtype=f32)
        self.shown_len = np.zeros((n, self.max_demos), dtype=np.int64)
        self.shown_condition = np.zeros(n, dtype=np.int64)
        # privileged task descriptors b_i
        self.descriptors = np.zeros((n, self.descriptor_dim), dtype=f32)

    # ------------------------------------------------------------------ helpers
    def pack(self, obs: np.ndarray, actions: np.ndarray, sparse_rewards: np.ndarray, next_obs: np.ndarray) -> np.ndarray:
        """Pack transitions into context rows ``(o, a, r_sparse, o')`` (leading dimensions kept)."""
        return np.concatenate(
            [obs, actions, np.asarray(sparse_rewards, dtype=np.float32)[..., None], next_obs], axis=-1, dtype=np.float32
        )

    def _tensor(self, array: np.ndarray) -> th.Tensor:
        return th.as_tensor(array, device=self.device)

    def _check_task(self, task: int) -> int:
        if not 0 <= int(task) < self.n_tasks:
            raise ValueError(f"task index must be in [0, {self.n_tasks}), got {task}")
        return int(task)

    def _check_tasks(self, tasks: np.ndarray) -> np.ndarray:
        tasks = np.asarray(tasks, dtype=np.int64)
        if tasks.ndim != 1 or tasks.size == 0 or tasks.min() < 0 or tasks.max() >= self.n_tasks:
            raise ValueError(f"tasks must be a non-empty 1-D array of indices in [0, {self.n_tasks}), got {tasks!r}")
        return tasks

    # --------------------------------------------------------------- additions
    def add_trajectory(
        self,
        task: int,
        obs: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        sparse_rewards: np.ndarray,
        next_obs: np.ndarray,
        dones: np.ndarray,
        latent: np.ndarray,
        log_probs: np.ndarray,
        to_encoder: bool = True,
        prior: bool = True,
    ) -> None:
        """Add one trajectory of ``T`` transitions of ``task`` to ``B_i`` (and to ``X_i`` if ``to_encoder``).

        :param latent: the ``z`` the trajectory was collected with (``[|z|]``).
        :param log_probs: behaviour log-probabilities of the actions (``[T]``).
        :param prior: whether ``z`` was sampled from the demonstration (prior) context; only those trajectories
            serve ``L_info``.
        """
        task = self._check_task(task)
        length = len(obs)
        if length == 0:
            return
        idx = (self.replay_pos[task] + np.arange(length)) % self.replay_capacity
        self.observations[task, idx] = obs
        self.actions[task, idx] = actions
        self.next_observations[task, idx] = next_obs
        self.rewards[task, idx] = rewards
        self.sparse_rewards[task, idx] = sparse_rewards
        self.dones[task, idx] = dones
        self.latents[task, idx] = latent
        self.log_probs[task, idx] = log_probs
        self.replay_pos[task] = (self.replay_pos[task] + length) % self.replay_capacity
        self.replay_size[task] = min(self.replay_size[task] + length, self.replay_capacity)
        if to_encoder:
            start = int(self.enc_size[task])
            n_traj = int(self.enc_traj_count[task])
            length = min(length, self.encoder_capacity - start)
            if length <= 0:
                return
            self.enc_context[task, start : start + length] = self.pack(obs, actions, sparse_rewards, next_obs)[:length]
            self.enc_log_probs[task, start : start + length] = log_probs[:length]
            self.enc_traj_start[task, n_traj] = start
            self.enc_traj_len[task, n_traj] = length
            self.enc_traj_latent[task, n_traj] = latent
            self.enc_traj_prior[task, n_traj] = prior
            self.enc_traj_count[task] = n_traj + 1
            self.enc_size[task] = start + length

    def clear_encoder(self, task: int) -> None:
        """Empty ``X_i`` (Algorithm 2 line 6: reduces the on-policy mismatch of the context)."""
        task = self._check_task(task)
        self.enc_size[task] = 0
        self.enc_traj_count[task] = 0

    def add_demo(self, task: int, context: np.ndarray, ret: float) -> bool:
        """Add a demonstration (``[T, width]`` packed rows, dense return ``ret``) to ``D_i``.

        When ``D_i`` is full the demonstration with the lowest return is replaced, if ``ret`` beats it.
        :return: whether it was stored.
        """
        task = self._check_task(task)
        context = np.asarray(context, dtype=np.float32)
        if context.ndim != 2 or context.shape[1] != self.width:
            raise ValueError(f"a demonstration must be [T, {self.width}] packed transitions, got shape {context.shape}")
        length = min(len(context), self.horizon)
        count = int(self.demo_count[task])
        if count < self.max_demos:
            slot = count
            self.demo_count[task] = count + 1
        else:
            slot = int(np.argmin(self.demo_return[task]))
            if ret <= self.demo_return[task, slot]:
                return False
        self.demo_context[task, slot] = 0.0
        self.demo_context[task, slot, :length] = context[:length]
        self.demo_len[task, slot] = length
        self.demo_return[task, slot] = float(ret)
        return True

    def set_shown(self, task: int, demos: list[np.ndarray], condition: int) -> None:
        """Keep ``demos`` (each ``[T, width]`` packed rows, at most ``max_demos``) as the demonstrations shown to
        ``task`` under ``condition`` (a code > 0); ``condition`` 0 (exact) clears them."""
        task = self._check_task(task)
        self.shown_len[task] = 0
        self.shown_condition[task] = int(condition) if demos else 0
        if not self.shown_condition[task]:
            return
        for slot, rows in enumerate(demos[: self.max_demos]):
            length = min(len(rows), self.horizon)
            self.shown_context[task, slot, :length] = rows[:length]
            self.shown_len[task, slot] = length

    def truncated_demos(self, task: int, n_demos: int, rng: np.random.Generator) -> list[np.ndarray]:
        """``n_demos`` demonstrations of ``D_i``, each cut before its first rewarded row (the ``truncated``
        condition; one never rewarded is kept whole, one rewarded from its first row keeps that row)."""
        task = self._check_task(task)
        chosen, exists = self._choose_demos(np.array([task]), min(int(n_demos), self.max_demos), rng)
        slots = chosen[0][exists[0]]
        rewards = self.demo_context[task, slots, :, self.obs_dim + self.action_dim]
        lengths = truncated_lengths(rewards, self.demo_len[task, slots])
        return [self.demo_context[task, slot, :length] for slot, length in zip(slots, lengths)]

    def demo_mean_return(self, task: int) -> float:
        """Mean return of the current demonstrations of ``task`` (``-inf`` if none)."""
        task = self._check_task(task)
        count = int(self.demo_count[task])
        return float(self.demo_return[task, :count].mean()) if count else -np.inf

    # ---------------------------------------------------------------- sampling
    def sample_replay(self, tasks: np.ndarray, batch_size: int, rng: np.random.Generator) -> ReplaySamples:
        """``batch_size`` transitions of each task of ``tasks`` from ``B_i`` (uniform, with replacement)."""
        tasks = self._check_tasks(tasks)
        sizes = self.replay_size[tasks]
        if np.any(sizes == 0):
            raise ValueError(f"the replay buffers of tasks {tasks[sizes == 0].tolist()} are empty")
        idx = (rng.random((len(tasks), batch_size)) * sizes[:, None]).astype(np.int64)
        rows = tasks[:, None]
        return ReplaySamples(
            observations=self._tensor(self.observations[rows, idx]),
            actions=self._tensor(self.actions[rows, idx]),
            next_observations=self._tensor(self.next_observations[rows, idx]),
            rewards=self._tensor(self.rewards[rows, idx]),
            sparse_rewards=self._tensor(self.sparse_rewards[rows, idx]),
            dones=self._tensor(self.dones[rows, idx]),
        )

    def _choose_demos(self, tasks: np.ndarray, n_demos: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Indices ``[R, n_demos]`` of demonstrations (without replacement) and whether each exists."""
        keys = rng.random((len(tasks), self.max_demos))
        keys[np.arange(self.max_demos)[None, :] >= self.demo_count[tasks][:, None]] = np.inf
        chosen = np.argsort(keys, axis=1)[:, :n_demos]
        return chosen, np.take_along_axis(keys, chosen, axis=1) < np.inf

    def demo_rows(self, tasks: np.ndarray, n_demos: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """``n_demos`` demonstrations of each task as padded rows ``[R, n_demos * H, width]`` and their mask."""
        tasks = self._check_tasks(tasks)
        n_demos = min(int(n_demos), self.max_demos)
        chosen, exists = self._choose_demos(tasks, n_demos, rng)
        rows = tasks[:, None]
        context = self.demo_context[rows, chosen].reshape(len(tasks), n_demos * self.horizon, self.width)
        lengths = np.where(exists, self.demo_len[rows, chosen], 0)
        mask = (np.arange(self.horizon)[None, None, :] < lengths[:, :, None]).reshape(len(tasks), -1)
        return context, mask

    def split_demo_rows(
        self, tasks: np.ndarray, n_demos: int, n_heldout: int, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``n_demos`` demonstrations for each task's context and up to ``n_heldout`` others of the same task for
        ``L_bc`` to clone.

        :return: the context's rows ``[R, n_demos * H, width]`` and mask, and the rows to clone with their mask: the
            held-out demonstrations, or the context's own where a task has no other one.
        """
        tasks = self._check_tasks(tasks)
        n_demos = min(int(n_demos), self.max_demos)
        n_all = min(n_demos + max(int(n_heldout), 0), self.max_demos)
        rows, mask = self.demo_rows(tasks, n_all, rng)
        split = n_demos * self.horizon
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
        clone = np.zeros((len(tasks), width, self.width), dtype=np.float32)
        clone_mask = np.zeros((len(tasks), width), dtype=bool)
        clone[:, : heldout.shape[1]] = heldout
        clone_mask[:, : heldout.shape[1]] = heldout_mask
        clone[no_heldout, :split] = context[no_heldout]
        clone_mask[no_heldout, :split] = full_mask[no_heldout]
        return context, context_mask, clone, clone_mask

    def shown_demo_rows(self, tasks: np.ndarray, n_demos: int) -> tuple[np.ndarray, np.ndarray]:
        """The first ``n_demos`` demonstrations shown to each task under its training condition, as padded rows
        ``[R, n_demos * H, width]`` and their mask (empty for a task without)."""
        tasks = self._check_tasks(tasks)
        n_demos = min(int(n_demos), self.max_demos)
        rows = self.shown_context[tasks, :n_demos].reshape(len(tasks), -1, self.width)
        lengths = np.where(self.shown_condition[tasks, None] > 0, self.shown_len[tasks, :n_demos], 0)
        return rows, self.thinned((np.arange(self.horizon)[None, None, :] < lengths[:, :, None]).reshape(len(tasks), -1))

    def thinned(self, mask: np.ndarray) -> np.ndarray:
        """The demonstration rows of ``mask`` (``[R, n]``) that a context keeps: at most ``max_demo_rows`` per context,
        evenly spaced (:func:`~sb3_peril.peril.context_rows.thinned_mask`); all of them without a limit."""
        return mask if self.max_demo_rows is None else thinned_mask(mask, self.max_demo_rows)

    def sample_context(
        self, tasks: np.ndarray, n_demos: int, n_explore: int, rng: np.random.Generator, n_heldout: int = 0
    ) -> ContextSamples:
        """Hybrid contexts ``c_i = {tau_E} U {x_i}``: ``n_demos`` demos of ``D_i`` and ``n_explore`` rows of ``X_i``.

        Rows of an empty ``X_i`` (or missing demos) are masked out. ``L_bc`` clones ``n_heldout`` demonstrations that
        are not in the context (see :meth:`split_demo_rows`).
        """
        tasks = self._check_tasks(tasks)
        n = len(tasks)
        empty = np.zeros((n, 0, self.width), dtype=np.float32)
        parts, masks, demo_masks = [empty], [empty[..., 0] > 0], [empty[..., 0] > 0]
        clone, clone_mask = empty, empty[..., 0] > 0
        if n_demos > 0:
            demo_context, demo_mask, clone, clone_mask = self.split_demo_rows(tasks, n_demos, n_heldout, rng)
            parts.append(demo_context)
            masks.append(demo_mask)
            demo_masks.append(demo_mask)
        if n_explore > 0:
            sizes = self.enc_size[tasks]
            idx = (rng.random((n, n_explore)) * np.maximum(sizes, 1)[:, None]).astype(np.int64)
            parts.append(self.enc_context[tasks[:, None], idx])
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
        act_under_conditions: bool = False,
    ) -> ContextSamples:
        """Contexts drawn like meta-test contexts: per task, at random, its ``n_demos`` demonstrations only, the
        demonstrations plus 1 to ``max_own`` whole trajectories of ``X_i``, or those trajectories only.

        ``mask`` marks the rows in each context, ``demo_mask`` its demonstration rows; ``L_bc`` clones ``n_heldout``
        held-out demonstrations (see :meth:`split_demo_rows`). A task without trajectories in ``X_i`` gets its
        demonstrations only. With ``act_under_conditions``, a task whose last collection was under a training
        condition has the demonstrations it was shown in place of its own (what the agent saw when it collected
        the trajectories of ``X_i``, and sees at meta-test); ``bc_tasks`` then leaves it out of ``L_bc``, whose
        ``z`` must be inferred from demonstrations of the true task.
        """
        tasks = self._check_tasks(tasks)
        n, horizon = len(tasks), self.horizon
        demo_context, demo_exists, clone, clone_mask = self.split_demo_rows(tasks, max(n_demos, 1), n_heldout, rng)
        acting = np.zeros(n, dtype=bool)
        if act_under_conditions and n_demos > 0:
            acting = self.shown_condition[tasks] > 0
            if acting.any():
                shown_rows, shown_mask = self.shown_demo_rows(tasks, demo_context.shape[1] // horizon)
                demo_context = np.where(acting[:, None, None], shown_rows, demo_context)
                demo_exists = np.where(acting[:, None], shown_mask, demo_exists)
        if n_demos <= 0:
            demo_exists = np.zeros_like(demo_exists)
            clone_mask = np.zeros_like(clone_mask)
        # 1..max_own distinct whole trajectories of X_i per task
        max_traj = self.enc_traj_start.shape[1]
        keys = rng.random((n, max_traj))
        keys[np.arange(max_traj)[None, :] >= self.enc_traj_count[tasks][:, None]] = np.inf
        chosen = np.argsort(keys, axis=1)[:, :max_own]
        exists = np.take_along_axis(keys, chosen, axis=1) < np.inf
        exists &= np.arange(max_own)[None, :] < rng.integers(1, max_own + 1, size=(n, 1))
        steps = np.arange(horizon)[None, None, :]
        start = self.enc_traj_start[tasks[:, None], chosen]
        length = np.where(exists, self.enc_traj_len[tasks[:, None], chosen], 0)
        idx = np.minimum(start[:, :, None] + steps, self.encoder_capacity - 1).reshape(n, -1)
        own_context = self.enc_context[tasks[:, None], idx]
        own_mask = (steps < length[:, :, None]).reshape(n, -1)
        # 0: demonstrations only, 1: demonstrations and own, 2: own only (a task of a training condition keeps its
        # demonstrations: its posterior is the target of L_infer)
        mode = rng.integers(0, 3, size=n) if n_demos > 0 else np.full(n, 2)
        has_own = np.asarray(own_mask.any(axis=1), dtype=bool)
        shown = (self.shown_condition[tasks] > 0) & has_own & (n_demos > 0)
        mode = np.where(has_own, np.where(shown, np.minimum(mode, 1), mode), 0)
        use_demos = (mode < 2)[:, None] & demo_exists
        use_own = (mode > 0)[:, None] & own_mask
        inference = None
        if n_demos > 0 and has_own.any() and bool((self.shown_condition > 0).any()):  # training conditions in use
            inference = self._inference_samples(
                tasks, shown & ~acting, has_own, demo_context, demo_exists, own_context, own_mask, rng
            )
        return ContextSamples(
            context=self._tensor(np.concatenate([demo_context, own_context], axis=1)),
            mask=self._tensor(np.concatenate([use_demos, use_own], axis=1)),
            demo_mask=self._tensor(np.concatenate([use_demos, np.zeros_like(own_mask)], axis=1)),
            clone_rows=self._tensor(clone),
            clone_mask=self._tensor(clone_mask),
            inference=inference,
            bc_tasks=self._tensor(~acting) if acting.any() else None,
        )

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
        own demonstrations instead (all of them, unless ``act_under_conditions`` put the shown ones there already).
        The encoder must learn when its own rows contradict the demonstrations, not that they always do (at
        meta-test, most demonstrations are right). The own rows are, half the time each, the trajectories of
        ``own_context`` (for a task under a condition, collected under the shown demonstrations, which mostly
        failed) or as many stretches of ``H`` transitions of the task's replay buffer (all its past rollouts, many of
        them rewarded): the encoder learns both to leave the demonstrations' task after a failure and to follow a
        rewarded row of its own."""
        n, horizon = len(tasks), self.horizon
        n_windows = own_context.shape[1] // horizon
        sizes = self.replay_size[tasks]
        starts = (rng.random((n, n_windows)) * np.maximum(sizes, 1)[:, None]).astype(np.int64)
        idx = (starts[:, :, None] + np.arange(horizon)[None, None, :]) % np.maximum(sizes, 1)[:, None, None]
        idx = idx.reshape(n, -1)
        rows = tasks[:, None]
        replay = self.pack(
            self.observations[rows, idx],
            self.actions[rows, idx],
            self.sparse_rewards[rows, idx],
            self.next_observations[rows, idx],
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
        tasks = self._check_tasks(tasks)
        max_traj = self.enc_traj_start.shape[1]
        keys = rng.random((len(tasks), max_traj))
        usable = (np.arange(max_traj)[None, :] < self.enc_traj_count[tasks][:, None]) & self.enc_traj_prior[tasks]
        keys[~usable] = np.inf
        choice = np.argmin(keys, axis=1)
        valid = usable[np.arange(len(tasks)), choice]
        start = self.enc_traj_start[tasks, choice]
        length = np.where(valid, self.enc_traj_len[tasks, choice], 0)
        steps = np.arange(self.horizon)[None, :]
        idx = np.minimum(start[:, None] + steps, self.encoder_capacity - 1)
        mask = steps < length[:, None]
        rows = tasks[:, None]
        return TrajectorySamples(
            context=self._tensor(self.enc_context[rows, idx]),
            mask=self._tensor(mask),
            latents=self._tensor(self.enc_traj_latent[tasks, choice]),
            log_probs=self._tensor(self.enc_log_probs[rows, idx]),
            valid=self._tensor(valid),
        )

    def sample_descriptors(self, tasks: np.ndarray) -> th.Tensor:
        """Privileged task descriptors ``[R, |b|]`` (for ``L_aux``)."""
        return self._tensor(self.descriptors[self._check_tasks(tasks)])
