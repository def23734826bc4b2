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

Transitions of contexts are packed as ``(o, a, r_sparse, o')`` rows of width ``2|o| + |a| + 1``. The buffers store;
:class:`~sb3_peril.peril.context_sampler.ContextSampler` draws the losses' batches and contexts from them.
"""

from __future__ import annotations

import numpy as np
import torch as th

from sb3_peril import __version__


class TaskBuffers:
    """Replay, encoder and demonstration buffers of ``n_tasks`` tasks: what is added, kept, saved and loaded (a
    :class:`~sb3_peril.peril.context_sampler.ContextSampler` draws from them).

    :param n_tasks: number of (training) tasks.
    :param obs_dim: size of an observation.
    :param action_dim: size of an action.
    :param latent_dim: size of ``z``.
    :param replay_capacity: transitions kept per task in ``B_i`` (a ring).
    :param encoder_capacity: transitions kept per task in ``X_i`` (extra ones are dropped until the next clear).
    :param max_episode_steps: longest trajectory ``H``.
    :param max_demos: demonstrations kept per task in ``D_i`` (augmentation replaces the worst when full).
    :param max_demo_rows: most demonstration rows in a training context (``None``: all), thinned beyond it when a
        context is drawn (:mod:`sb3_peril.peril.context_rows`).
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

    def check_task(self, task: int) -> int:
        """``task`` as an int, checked to index one of the buffers' tasks.

        :raises ValueError: for an index out of ``[0, n_tasks)``.
        """
        if not 0 <= int(task) < self.n_tasks:
            raise ValueError(f"task index must be in [0, {self.n_tasks}), got {task}")
        return int(task)

    def check_tasks(self, tasks: np.ndarray) -> np.ndarray:
        """``tasks`` as int64 indices, checked to be a non-empty 1-D array of the buffers' tasks.

        :raises ValueError: for another shape or an index out of ``[0, n_tasks)``.
        """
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
        task = self.check_task(task)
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
        task = self.check_task(task)
        self.enc_size[task] = 0
        self.enc_traj_count[task] = 0

    def add_demo(self, task: int, context: np.ndarray, ret: float) -> bool:
        """Add a demonstration (``[T, width]`` packed rows, dense return ``ret``) to ``D_i``.

        When ``D_i`` is full the demonstration with the lowest return is replaced, if ``ret`` beats it.
        :return: whether it was stored.
        """
        task = self.check_task(task)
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
        task = self.check_task(task)
        self.shown_len[task] = 0
        self.shown_condition[task] = int(condition) if demos else 0
        if not self.shown_condition[task]:
            return
        for slot, rows in enumerate(demos[: self.max_demos]):
            length = min(len(rows), self.horizon)
            self.shown_context[task, slot, :length] = rows[:length]
            self.shown_len[task, slot] = length

    def demo_mean_return(self, task: int) -> float:
        """Mean return of the current demonstrations of ``task`` (``-inf`` if none)."""
        task = self.check_task(task)
        count = int(self.demo_count[task])
        return float(self.demo_return[task, :count].mean()) if count else -np.inf
