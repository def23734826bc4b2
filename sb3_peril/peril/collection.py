"""Data collection of meta-training (paper Algorithm 2, lines 5-13), ``n_envs`` tasks at a time.

For each task of an epoch: ``set_task`` through ``env_method``, clear its encoder buffer ``X_i``, then

- the **prior phase**, ``steps_prior`` steps with ``z ~ q(z | demos)``: trajectories go to ``B_i`` and ``X_i``;
- the **posterior phase**, ``steps_posterior`` steps with ``z ~ q(z | demos + own trajectories)``, the posterior
  updated after each trajectory: trajectories go to ``B_i`` (and to ``X_i`` with ``training_context="mixed"``); one
  whose return beats the mean return of the task's current demonstrations joins ``D_i`` (demo augmentation,
  Algorithm 1 line 7).

The behaviour log-probabilities ``log pi_b`` of Eq. 17 are recorded here, at collection time: identical to a frozen
copy of the actor refreshed once per collection epoch, since the actor does not change during one.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.torch_layers import FlattenExtractor
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.sac.policies import LOG_STD_MAX, LOG_STD_MIN, Actor
from torch import nn
from torch.nn import functional as F

from sb3_peril.meta_test_conditions import CONDITIONS
from sb3_peril.peril.context_sampler import ContextSampler
from sb3_peril.peril.policies import PERILPolicy
from sb3_peril.peril.task_buffers import TaskBuffers
from sb3_peril.progress import PhaseProgress
from sb3_peril.task_interface import sparse_reward


@dataclass(frozen=True)
class CollectionSettings:
    """How trajectories are collected and stored.

    :param n_demos: ``k``, demonstrations in the prior context.
    :param use_demo_context: whether the prior context holds demonstrations (PEARL: empty).
    :param reward_scale: factor on the dense reward stored for the critic.
    :param training_context: ``"mixed"``: posterior-phase trajectories also join ``X_i``.
    :param demo_augmentation: whether good posterior-phase trajectories join ``D_i``.
    :param condition_share: the share of tasks collected under a training condition (see
        :mod:`sb3_peril.peril.presets`).
    """

    n_demos: int
    use_demo_context: bool
    reward_scale: float
    training_context: str
    demo_augmentation: bool
    condition_share: float = 0.0


class GroupSteps:
    """The steps of a group's sub-envs, step-major: each env step is written for every sub-env at once, and a
    trajectory is a slice ``[start, end)`` of one sub-env's column.

    :param horizon: steps of the group.
    :param n_active: sub-envs that collect.
    :param obs_dim: observation size.
    :param action_dim: action size.
    """

    def __init__(self, horizon: int, n_active: int, obs_dim: int, action_dim: int) -> None:
        self.obs = np.zeros((horizon, n_active, obs_dim), dtype=np.float32)
        self.next_obs = np.zeros_like(self.obs)
        self.actions = np.zeros((horizon, n_active, action_dim), dtype=np.float32)
        # rewards, sparse rewards, dones (terminal, not truncated), behaviour log-probabilities
        self.scalars = np.zeros((4, horizon, n_active), dtype=np.float32)

    def record(
        self,
        step: int,
        obs: np.ndarray,
        actions: np.ndarray,
        scalars: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
        next_obs: np.ndarray,
    ) -> None:
        """Write env step ``step`` of every sub-env (``scalars``: rewards, sparse rewards, dones, log-probs)."""
        self.obs[step], self.actions[step], self.next_obs[step] = obs, actions, next_obs
        self.scalars[:, step] = scalars

    def trajectory(self, j: int, start: int, end: int) -> tuple[np.ndarray, ...]:
        """Steps ``[start, end)`` of sub-env ``j``: ``obs, actions, rewards, sparse rewards, next obs, dones,
        log_probs`` as float32 arrays."""
        rewards, sparse, dones, log_probs = self.scalars[:, start:end, j].copy()
        obs, next_obs = self.obs[start:end, j].copy(), self.next_obs[start:end, j].copy()
        return obs, self.actions[start:end, j].copy(), rewards, sparse, next_obs, dones, log_probs


def posterior_latents(policy: PERILPolicy, statistics: Sequence[th.Tensor]) -> th.Tensor:
    """``z ~ q(z|c)`` for each context, given as the statistics ``[n_i, statistics_dim]`` of its transitions (pooled
    and read in one pass: the transitions are encoded once, when they are first used)."""
    encoder = policy.encoder
    with th.no_grad():
        pooled = th.stack([rows.sum(0) for rows in statistics])
        return encoder.sample(*encoder.posterior_from(pooled))


def row_statistics(policy: PERILPolicy, contexts: Sequence[th.Tensor], own: bool) -> list[th.Tensor]:
    """The encoder's statistics of the transitions of each of ``contexts``, the agent's own rows or demonstrations
    (``own``), in one forward pass over them all."""
    with th.no_grad():
        stats = policy.encoder.row_statistics(th.cat(list(contexts)), own=own)
    return list(stats.split([len(c) for c in contexts]))


def action_dist_params(actor: Actor, actor_input: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """The actor's ``(mean, log_std)``, as :meth:`Actor.get_action_dist_params` computes them, with functional calls
    on its own parameters: at the few rows of a collection step, ``nn.Module`` call overhead is most of the cost."""
    if actor.use_sde or not isinstance(actor.features_extractor, FlattenExtractor):
        mean, log_std, _ = actor.get_action_dist_params(actor_input)
        return mean, log_std
    x = actor_input.flatten(1)
    for layer in actor.latent_pi:
        x = F.linear(x, layer.weight, layer.bias) if isinstance(layer, nn.Linear) else layer(x)
    mu, log_std_layer = actor.mu, actor.log_std
    assert isinstance(mu, nn.Linear) and isinstance(log_std_layer, nn.Linear)
    log_std = th.clamp(F.linear(x, log_std_layer.weight, log_std_layer.bias), LOG_STD_MIN, LOG_STD_MAX)
    return F.linear(x, mu.weight, mu.bias), log_std


def action_and_log_prob(policy: PERILPolicy, actor_input: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """Squashed-Gaussian action and its log-probability, without ``torch.distributions`` overhead."""
    mean, log_std = action_dist_params(policy.actor, actor_input)
    noise = th.randn_like(mean)
    actions = th.tanh(mean + log_std.exp() * noise)
    log_prob = (-0.5 * noise.pow(2) - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
    log_prob = log_prob - th.log(1 - actions.pow(2) + policy.actor.action_dist.epsilon).sum(-1)  # type: ignore[attr-defined]
    return actions, log_prob


class TaskCollector:
    """Collects trajectories of training tasks into their :class:`TaskBuffers`.

    :param env: the training env (each sub-env collects one task).
    :param buffers: the task buffers.
    :param policy: the policy (actor and encoder).
    :param tasks: the training tasks (buffer ``i`` belongs to ``tasks[i]``).
    :param settings: how to collect and store.
    :param rng: the model's generator (demonstrations drawn into prior contexts).
    :param shown_demos: ``(task index, condition) -> demonstrations`` (packed rows, one array each) shown to a task
        collected under a training condition; ``None``: every task is collected exact.
    :param conditions: the training conditions drawn from (``"altered"``, ``"truncated"``).
    """

    def __init__(
        self,
        env: VecEnv,
        buffers: TaskBuffers,
        policy: PERILPolicy,
        tasks: Sequence[Any],
        settings: CollectionSettings,
        rng: np.random.Generator,
        shown_demos: Callable[[int, str], list[np.ndarray]] | None = None,
        conditions: Sequence[str] = (),
    ) -> None:
        self.env, self.buffers, self.policy, self.tasks = env, buffers, policy, tasks
        self.sampler = ContextSampler(buffers)  # the prior contexts of the tasks' collections
        self.settings, self.rng = settings, rng
        self.shown_demos, self.conditions = shown_demos, tuple(conditions)
        self.device = policy.device  # looked up once: the policy's device property walks its parameters
        self.n_augmented = 0

    def collect(
        self,
        task_indices: Sequence[int],
        steps_prior: int,
        steps_posterior: int,
        on_step: Callable[[dict[str, Any], int], bool],
        budget_reached: Callable[[], bool],
        clear_encoder: bool = True,
    ) -> bool:
        """Collect ``steps_prior + steps_posterior`` steps on each task of ``task_indices``.

        :param on_step: called after every env step with the step's ``infos``, ``dones`` etc. and the number of
            sub-envs that collected; returns False to stop (a callback asked to).
        :param budget_reached: whether the step budget is spent (collection then ends after storing what it has).
        :return: False if ``on_step`` asked to stop.
        """
        n_envs = self.env.num_envs
        for group_start in range(0, len(task_indices), n_envs):
            group = list(task_indices[group_start : group_start + n_envs])
            for j, t in enumerate(group):
                self.env.env_method("set_task", self.tasks[t], indices=j)
                if clear_encoder:
                    self.buffers.clear_encoder(t)  # Algorithm 2 line 6
                    self._draw_condition(t)
            for j in range(len(group), n_envs):  # idle sub-envs replay the group's first task (their data is dropped)
                self.env.env_method("set_task", self.tasks[group[0]], indices=j)
            status = self._collect_group(group, steps_prior, steps_prior + steps_posterior, on_step, budget_reached)
            if status != "continue":
                return status == "budget"
        return True

    def _draw_condition(self, task_index: int) -> None:
        """Whether ``task_index`` is collected under a training condition this time (``condition_share`` of the
        tasks, the condition drawn uniformly), and the demonstrations it is then shown (:meth:`TaskBuffers.set_shown`)."""
        share = self.settings.condition_share
        if self.shown_demos is None or not self.conditions or share <= 0 or self.rng.random() >= share:
            self.buffers.set_shown(task_index, [], 0)
            return
        condition = self.conditions[int(self.rng.integers(len(self.conditions)))]
        self.buffers.set_shown(task_index, self.shown_demos(task_index, condition), CONDITIONS.index(condition))

    def _collect_group(
        self,
        group: list[int],
        steps_prior: int,
        horizon: int,
        on_step: Callable[[dict[str, Any], int], bool],
        budget_reached: Callable[[], bool],
    ) -> str:
        """Collect ``horizon`` steps on the tasks of ``group`` at once: ``"continue"``, ``"stop"`` or ``"budget"``."""
        active, n_envs, policy = len(group), self.env.num_envs, self.policy
        obs = np.asarray(self.env.reset())
        demo_rows = [self._demo_context_rows(t) for t in group]
        explore_rows: list[list[th.Tensor]] = [[] for _ in group]
        demo_stats = row_statistics(policy, demo_rows, own=False)
        explore_stats: list[list[th.Tensor]] = [[] for _ in group]  # filled as they are used
        latents = posterior_latents(policy, demo_stats)
        steps = GroupSteps(horizon, active, obs.shape[-1], self.buffers.actions.shape[-1])
        starts = [0] * active  # the step at which each sub-env's current trajectory started
        for step in range(horizon):
            with th.inference_mode():  # cheaper than no_grad; nothing here is kept for autograd
                actions_t, log_prob_t = action_and_log_prob(policy, policy.actor_input(self._tensor(obs[:active]), latents))
            buffer_actions, log_probs = actions_t.cpu().numpy(), log_prob_t.reshape(-1).cpu().numpy()
            env_actions = policy.unscale_action(buffer_actions)
            if active < n_envs:
                env_actions = np.concatenate([env_actions, np.repeat(env_actions[:1], n_envs - active, axis=0)])
            new_obs_raw, rewards, dones, infos = self.env.step(env_actions)
            new_obs = np.asarray(new_obs_raw)
            if not on_step({"new_obs": new_obs, "rewards": rewards, "dones": dones, "infos": infos}, active):
                return "stop"
            steps.record(
                step,
                obs[:active],
                buffer_actions,
                self._step_scalars(rewards, dones, infos, log_probs, active),
                self._next_obs(new_obs, dones, infos, active),
            )
            finished = [j for j in range(active) if dones[j]] if step < horizon - 1 else list(range(active))
            for j in finished:
                self._keep_descriptor(group[j], infos[j])
                prior_phase = starts[j] < steps_prior
                # the trajectory joins this task's exploration context (used from the posterior phase on)
                trajectory = steps.trajectory(j, starts[j], step + 1)
                explore_rows[j].append(self._store(group[j], trajectory, latents[j], prior_phase))
                starts[j] = step + 1
            if finished and step < horizon - 1:
                new_latents = self._next_latents(demo_stats, explore_rows, explore_stats, starts, steps_prior)
                for j in finished:
                    latents[j] = new_latents[j]
            obs = new_obs
            if budget_reached():
                for j in range(active):
                    if starts[j] <= step:
                        self._keep_descriptor(group[j], infos[j])
                        trajectory = steps.trajectory(j, starts[j], step + 1)
                        self._store(group[j], trajectory, latents[j], starts[j] < steps_prior)
                return "budget"  # learn() ends after this epoch's update
        return "continue"

    def _next_latents(
        self,
        demo_stats: list[th.Tensor],
        explore_rows: list[list[th.Tensor]],
        explore_stats: list[list[th.Tensor]],
        starts: list[int],
        steps_prior: int,
    ) -> th.Tensor:
        """The z schedule: ``z ~ q(z | demos)`` for a trajectory that starts in the prior phase, ``z ~ q(z | demos +
        own trajectories so far)`` (capped as at meta-test, :meth:`PERILPolicy.cap_context`) for one in the
        posterior phase. Each trajectory is encoded once, the first time a posterior uses it."""
        posterior = [j for j, start in enumerate(starts) if start >= steps_prior]
        new = [(j, rows) for j in posterior for rows in explore_rows[j][len(explore_stats[j]) :]]
        if new:
            for (j, _), stats in zip(new, row_statistics(self.policy, [rows for _, rows in new], own=True)):
                explore_stats[j].append(stats)
        contexts = list(demo_stats)
        for j in posterior:
            demo, own = demo_stats[j], explore_stats[j]
            rows = th.cat(explore_rows[j]) if own else th.zeros((0, self.buffers.width), device=self.device)
            demo_index, kept = self.policy.capped_rows(len(demo), rows)
            own_stats = th.cat(own) if own else demo[:0]
            contexts[j] = th.cat([demo[demo_index], own_stats[kept]])
        return posterior_latents(self.policy, contexts)

    @staticmethod
    def _step_scalars(
        rewards: np.ndarray, dones: np.ndarray, infos: list[dict[str, Any]], log_probs: np.ndarray, active: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Rewards, sparse rewards, terminal flags (done and not a time-limit truncation) and log-probs of one env
        step's active sub-envs."""
        sparse = np.array([sparse_reward(info) for info in infos[:active]], dtype=np.float32)
        terminal = np.array(
            [bool(dones[j]) and not infos[j].get("TimeLimit.truncated", False) for j in range(active)], dtype=np.float32
        )
        return np.asarray(rewards[:active], dtype=np.float32), sparse, terminal, log_probs

    @staticmethod
    def _next_obs(new_obs: np.ndarray, dones: np.ndarray, infos: list[dict[str, Any]], active: int) -> np.ndarray:
        """The next observations of the active sub-envs: the terminal observation where an episode ended (the
        VecEnv has already reset those)."""
        next_obs = np.array(new_obs[:active], dtype=np.float32)
        for j in np.flatnonzero(dones[:active]):
            if "terminal_observation" in infos[j]:
                next_obs[j] = infos[j]["terminal_observation"]
        return next_obs

    def _keep_descriptor(self, task_index: int, info: dict[str, Any]) -> None:
        """The task descriptor of ``info`` (privileged, for ``L_aux``) as the task's."""
        if "task_descriptor" in info:
            descriptor = np.asarray(info["task_descriptor"], dtype=np.float32).reshape(-1)
            self.buffers.descriptors[task_index] = descriptor[: self.buffers.descriptor_dim]

    def _demo_context_rows(self, task_index: int) -> th.Tensor:
        """``n_demos`` demonstrations of ``D_i`` as packed rows, or those shown under the task's training condition
        (empty without demo context)."""
        buffers = self.buffers
        if not self.settings.use_demo_context or buffers.demo_count[task_index] == 0:
            return th.zeros((0, buffers.width), device=self.device)
        if buffers.shown_condition[task_index] > 0:
            rows, mask = self.sampler.shown_demo_rows(np.array([task_index]), buffers.max_demos)
        else:
            rows, mask = self.sampler.demo_rows(np.array([task_index]), self.settings.n_demos, self.rng)
            mask = self.sampler.thinned(mask)
        return self._tensor(rows[0][mask[0]])

    def _store(self, task_index: int, trajectory: tuple[np.ndarray, ...], latent: th.Tensor, prior_phase: bool) -> th.Tensor:
        """Store one trajectory (:meth:`GroupSteps.trajectory`) in ``B_i`` (and ``X_i`` in the prior phase), augment
        ``D_i``; return its context rows. A trajectory collected under a training condition never serves ``L_info``
        (its ``z`` was inferred from demonstrations of another task)."""
        buffers, settings = self.buffers, self.settings
        obs, actions, rewards, sparse, next_obs, dones, log_probs = trajectory
        buffers.add_trajectory(
            task_index,
            obs,
            actions,
            rewards * settings.reward_scale,
            sparse,
            next_obs,
            dones,
            latent.cpu().numpy(),
            log_probs,
            to_encoder=prior_phase or settings.training_context == "mixed",
            prior=prior_phase and buffers.shown_condition[task_index] == 0,
        )
        rows = buffers.pack(obs, actions, sparse, next_obs)
        # demo augmentation (Algorithm 1 line 7): the trajectory beats the mean return of the task's demonstrations
        if settings.demo_augmentation and not prior_phase and len(obs) == buffers.horizon:
            ret = float(rewards.sum())
            if ret > buffers.demo_mean_return(task_index) and buffers.add_demo(task_index, rows, ret):
                self.n_augmented += 1
        return self._tensor(rows)

    def _tensor(self, array: np.ndarray) -> th.Tensor:
        return th.as_tensor(array, dtype=th.float32, device=self.device)


def collect_with_callback(
    model: OffPolicyAlgorithm,
    collector: TaskCollector,
    task_indices: Sequence[int],
    steps_prior: int,
    steps_posterior: int,
    callback: BaseCallback,
    total_timesteps: int,
    progress: PhaseProgress | None = None,
) -> bool:
    """Run ``collector`` on ``task_indices`` as SB3 collects rollouts: the model's step and episode counters, info
    buffer and progress are kept, and ``callback`` sees every step.

    :param progress: told the steps this call collected after each step (progress output).
    :return: False if the callback asked to stop (as SB3, no update follows then); the budget ends collection early.
    """

    started = model.num_timesteps

    def on_step(step_locals: dict[str, Any], active: int) -> bool:
        model.num_timesteps += active
        if progress is not None:
            progress.update(model.num_timesteps - started)
        callback.update_locals(step_locals)
        if not callback.on_step():
            return False
        model._update_info_buffer(step_locals["infos"][:active], step_locals["dones"][:active])
        model._update_current_progress_remaining(model.num_timesteps, model._total_timesteps)
        model._episode_num += int(np.sum(step_locals["dones"][:active]))
        return True

    model.policy.set_training_mode(False)
    callback.on_rollout_start()
    go_on = collector.collect(
        task_indices, steps_prior, steps_posterior, on_step, lambda: model.num_timesteps >= total_timesteps
    )
    if go_on:
        callback.on_rollout_end()
    return go_on
