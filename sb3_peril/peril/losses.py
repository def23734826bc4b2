"""The PERIL losses: one function per term of the paper, and the two objectives built from them.

Terms (the equation numbers are the paper's):

- :func:`critic_loss`, Eq. 11, with :func:`soft_q_target` ``r + gamma V_bar(o', z_bar)``;
- :func:`actor_loss`, Eq. 12;
- :func:`bc_loss`, Eq. 15 (log-likelihood as written, or the squared error of the squashed mean);
- :func:`truncated_importance_weights` and :func:`info_loss`, Eq. 17 with ``w = min(exp(log pi - log pi_b), 1)``;
- :func:`kl_loss`, the KL of the posterior to the prior;
- :func:`aux_loss`, Eq. 8 (the belief module's negative log-likelihood of the task descriptor);
- :func:`reward_loss` (ours, no equation in the paper): the reward decoder's cross-entropy of the sparse rewards of
  the training contexts' rows (and, in training, the replay rows) given the task's ``z``, detached;
- :func:`inference_loss` (ours, no equation in the paper): with training conditions, ``L_bc`` of the true task's
  demonstrations with ``z`` drawn from the posterior of demonstrations (those shown under a condition, else the
  task's own) plus the agent's own rows, reaching the encoder only;
- :func:`entropy_coef_loss`, SAC's temperature loss.

:func:`training_losses` computes every term for one update over ``R`` tasks in one forward pass over
``[R x batch]`` rows; :func:`pretraining_losses` the terms of pre-training on the demonstrations.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch as th
from stable_baselines3.common.distributions import SquashedDiagGaussianDistribution
from torch.nn import functional as F

from sb3_peril.peril.belief import BeliefModule
from sb3_peril.peril.context_encoder import ContextEncoder
from sb3_peril.peril.context_sampler import ContextSampler
from sb3_peril.peril.policies import PERILPolicy
from sb3_peril.peril.reward_decoder import RewardDecoder
from sb3_peril.peril.samples import ContextSamples, InferenceSamples, ReplaySamples, TrajectorySamples

#: most of the agent's own trajectories in a "mixed" training context (meta-test contexts hold up to R - 1 of them)
MIXED_OWN_TRAJECTORIES = 3

#: demonstration actions are clipped to this magnitude for the BC log-likelihood (atanh stays finite)
BC_ACTION_BOUND = 0.995


# ------------------------------------------------------------------------------------------------ terms
def critic_loss(current_q: Sequence[th.Tensor], target_q: th.Tensor) -> th.Tensor:
    """``L_critic`` (Eq. 11): half the squared TD error of each critic against the soft target."""
    loss = 0.5 * sum(F.mse_loss(q, target_q) for q in current_q)
    assert isinstance(loss, th.Tensor)
    return loss


def soft_q_target(
    rewards: th.Tensor, dones: th.Tensor, gamma: float, next_q: th.Tensor, next_log_prob: th.Tensor, ent_coef: th.Tensor
) -> th.Tensor:
    """The target of Eq. 11, ``r + gamma (1 - d) (min_j Q_bar_j(o', a', z_bar) - alpha log pi(a'|o', z_bar))``."""
    min_next_q, _ = th.min(next_q, dim=1, keepdim=True)
    return rewards + (1 - dones) * gamma * (min_next_q - ent_coef * next_log_prob.reshape(-1, 1))


def actor_loss(log_prob: th.Tensor, q_pi: th.Tensor, ent_coef: th.Tensor, q_scale: float | None) -> th.Tensor:
    """``L_actor`` (Eq. 12), ``E[alpha log pi(a|o, z_bar) - min_j Q_j(o, a, z_bar)]``; divided by the batch's mean
    ``|Q|`` and multiplied by ``q_scale`` when set (as TD3+BC), so that ``w_bc L_bc`` keeps its weight as ``Q`` grows."""
    min_q_pi, _ = th.min(q_pi, dim=1, keepdim=True)
    loss = (ent_coef * log_prob - min_q_pi).mean()
    if q_scale is not None:
        loss = loss * (q_scale / min_q_pi.abs().mean().detach().clamp_min(1e-6))
    return loss


def bc_loss(
    mean: th.Tensor,
    log_std: th.Tensor,
    actions: th.Tensor,
    valid: th.Tensor,
    kind: str,
    action_dist: SquashedDiagGaussianDistribution,
) -> th.Tensor:
    """``L_bc`` (Eq. 15) over demonstration rows of the actor's ``(mean, log_std)``: the negative log-likelihood of
    the demonstrated actions (``kind="nll"``) or the squared error of ``tanh(mean)`` (``"mse"``), over valid rows."""
    flat_valid = valid.reshape(-1).to(mean.dtype)
    if kind == "mse":
        per_row = (th.tanh(mean) - actions).pow(2).sum(-1)
    else:
        per_row = -action_dist.proba_distribution(mean, log_std).log_prob(actions)
    return (per_row * flat_valid).sum() / flat_valid.sum().clamp_min(1)


def truncated_importance_weights(log_pi: th.Tensor, log_pi_b: th.Tensor, mask: th.Tensor) -> th.Tensor:
    """The weight of Eq. 17 per trajectory ``[R]``: the mean over its transitions of ``min(pi / pi_b, 1)``."""
    w = th.exp(log_pi - log_pi_b).clamp(max=1.0) * mask
    return w.sum(1) / mask.sum(1).clamp_min(1)


def info_loss(log_q: th.Tensor, weights: th.Tensor, valid: th.Tensor) -> th.Tensor:
    """``L_info`` (Eq. 17): ``-E[w log q_phi(z_b | tau_b)]`` over the tasks with a behaviour trajectory (``valid``)."""
    valid_f = valid.float()
    return -(valid_f * weights * log_q).sum() / valid_f.sum().clamp_min(1)


def kl_loss(encoder: ContextEncoder, mu: th.Tensor, var: th.Tensor) -> th.Tensor:
    """``L_KL``: the KL divergence of the posteriors ``N(mu, var)`` to the prior ``N(0, I)``, averaged over tasks."""
    return encoder.kl_to_prior(mu, var).mean()


def aux_loss(belief: BeliefModule, z: th.Tensor, descriptors: th.Tensor) -> th.Tensor:
    """``L_aux`` (Eq. 8): the belief module's negative log-likelihood of the task descriptors given ``z``."""
    return belief.nll(z, descriptors).mean()


def reward_loss(decoder: RewardDecoder, ctx: ContextSamples, z: th.Tensor, rb: ReplaySamples | None = None) -> th.Tensor:
    """``L_reward``: ``-log p_psi(r_sparse | o, a, o', z)`` over the real rows of the contexts ``ctx`` (the
    demonstrations, rewarded where they reach the goal, and the agent's own rows), and over the replay rows ``rb``
    when given (the mean of the two), ``z [R, |z|]`` each task's latent, detached: the decoder reads the encoder,
    never trains it."""
    od, ad = decoder.obs_dim, decoder.action_dim
    rows, z_bar = ctx.context[ctx.mask], z.detach().unsqueeze(1).expand(-1, ctx.mask.shape[1], -1)[ctx.mask]
    loss = decoder.loss(rows[:, :od], rows[:, od : od + ad], rows[:, od + ad + 1 :], z_bar, rows[:, od + ad])
    if rb is None:
        return loss
    z_task = z.detach().unsqueeze(1)  # [R, 1, |z|], broadcast over each task's replay rows
    replay = decoder.loss(rb.observations, rb.actions, rb.next_observations, z_task, rb.sparse_rewards)
    return 0.5 * (loss + replay)


def entropy_coef_loss(log_ent_coef: th.Tensor, log_prob: th.Tensor, target_entropy: float) -> th.Tensor:
    """SAC's temperature loss ``-E[log alpha (log pi + H_target)]``."""
    return -(log_ent_coef * (log_prob + target_entropy).detach()).mean()


# ------------------------------------------------------------------------------------------- objectives
@dataclass(frozen=True)
class LossSettings:
    """The options of PERIL that shape its losses (see :class:`~sb3_peril.PERIL` and :mod:`sb3_peril.peril.presets`)."""

    n_demos: int
    context_batch_size: int
    bc_batch_size: int
    n_heldout_demos: int
    use_demo_context: bool
    training_context: str
    bc_to_encoder: bool
    bc_loss: str
    w_kl: float
    w_bc: float
    w_mi: float
    w_aux: float
    w_infer: float
    w_reward: float
    critic_encoder_weight: float
    actor_q_scale: float | None
    gamma: float


def training_context(
    sampler: ContextSampler, tasks: np.ndarray, n_demos: int, n_explore: int, settings: LossSettings, rng: np.random.Generator
) -> ContextSamples:
    """The contexts of ``tasks`` for one update: ``training_context="mixed"`` draws them like meta-test contexts
    (in pre-training too, from the initial collection's trajectories), ``"demos"`` as the paper (``n_demos``
    demonstrations plus ``n_explore`` rows of ``X_i``)."""
    if settings.training_context == "mixed":
        return sampler.sample_mixed_context(tasks, n_demos, MIXED_OWN_TRAJECTORIES, rng, settings.n_heldout_demos)
    return sampler.sample_context(tasks, n_demos, n_explore, rng, settings.n_heldout_demos)


def sample_bc_rows(
    policy: PERILPolicy, context: th.Tensor, demo_mask: th.Tensor, n: int, rng: np.random.Generator
) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
    """``n`` demonstration transitions per task (uniform among the rows of ``demo_mask``, with replacement):
    observations, actions ``[R, n, .]`` and validity (False for a task without any)."""
    weights = demo_mask.to(th.float32)
    has_rows = weights.sum(1, keepdim=True) > 0
    weights = th.where(has_rows, weights, th.ones_like(weights))
    generator = th.Generator(device=weights.device)
    generator.manual_seed(int(rng.integers(2**62)))
    idx = th.multinomial(weights, n, replacement=True, generator=generator)
    rows = th.gather(context, 1, idx.unsqueeze(-1).expand(-1, -1, context.shape[-1]))
    valid = th.gather(demo_mask, 1, idx) & has_rows
    od, ad = policy.obs_dim, policy.action_dim
    return rows[..., :od], rows[..., od : od + ad].clamp(-BC_ACTION_BOUND, BC_ACTION_BOUND), valid


def _action_dist(policy: PERILPolicy) -> SquashedDiagGaussianDistribution:
    return policy.actor.action_dist  # type: ignore[return-value]


def pretraining_losses(
    policy: PERILPolicy, sampler: ContextSampler, tasks: np.ndarray, settings: LossSettings, rng: np.random.Generator
) -> dict[str, th.Tensor]:
    """``bc``, ``kl``, ``aux`` and ``reward`` of one pre-training step, each context ``k`` demonstrations
    (``"demos"``) or drawn like a meta-test context (``"mixed"``)."""
    ctx = training_context(sampler, tasks, settings.n_demos, 0, settings, rng)
    mu, var = policy.encoder(ctx.context, ctx.mask, own_rows(ctx))
    z = policy.encoder.sample(mu, var)
    kl = kl_loss(policy.encoder, mu, var)
    aux = aux_loss(policy.belief, z, sampler.sample_descriptors(tasks)) if settings.w_aux > 0 else kl * 0.0
    obs_d, act_d, valid = sample_bc_rows(policy, ctx.clone_rows, ctx.clone_mask, settings.bc_batch_size, rng)
    z_bc = z if settings.bc_to_encoder else z.detach()
    mean, log_std, _ = policy.actor.get_action_dist_params(policy.actor_input(obs_d, z_bc.unsqueeze(1)).flatten(0, 1))
    bc = bc_loss(mean, log_std, act_d.flatten(0, 1), valid, settings.bc_loss, _action_dist(policy))
    reward = kl * 0.0
    if settings.w_reward > 0 and policy.reward_decoder is not None:
        reward = reward_loss(policy.reward_decoder, ctx, z)
    return {"bc": bc, "kl": kl, "aux": aux, "reward": reward}


@dataclass
class EntropyTemperature:
    """SAC's entropy temperature: learnt (``log_ent_coef`` set, ``ent_coef="auto"``) or fixed (``fixed``)."""

    log_ent_coef: th.Tensor | None
    fixed: th.Tensor | None
    target_entropy: float


@dataclass
class _Posteriors:
    """The encoder's output for one update: the hybrid contexts' posteriors, the pooled statistics of their
    demonstrations alone (``None`` unless asked for), the posteriors of the ``L_info`` trajectories (``None`` without
    ``L_info``) and the pooled statistics of ``L_infer``'s contexts (``None`` without it)."""

    mu: th.Tensor
    var: th.Tensor
    traj: TrajectorySamples | None
    demo_pooled: th.Tensor | None = None
    mu_traj: th.Tensor | None = None
    var_traj: th.Tensor | None = None
    inference_pooled: th.Tensor | None = None


def own_rows(ctx: ContextSamples) -> th.Tensor:
    """Which rows of the contexts are the agent's own (in the context and not a demonstration's)."""
    return ctx.mask & ~ctx.demo_mask


def _posteriors(
    encoder: ContextEncoder,
    ctx: ContextSamples,
    traj: TrajectorySamples | None,
    inference: InferenceSamples | None = None,
    demos_alone: bool = False,
) -> _Posteriors:
    """One encoder pass over the real rows of the hybrid contexts, of the ``L_info`` trajectories and of
    ``L_infer``'s contexts (``inference``), each row once (:meth:`ContextEncoder.masked_pools`): a row that
    ``L_infer``'s context shares with the hybrid context (``inference.shared``) is encoded in the hybrid context's
    place, even where that context leaves it out, and serves both. ``demos_alone``: also pool the demonstrations of
    the hybrid contexts alone."""
    contexts, owns = [ctx.context], [own_rows(ctx)]
    # each posterior's rows, per part of the rows laid side by side: hybrid contexts | L_infer's own rows | trajectories
    parts: dict[str, list[th.Tensor]] = {"main": [ctx.mask]}
    if demos_alone:
        parts["demos"] = [ctx.demo_mask]
    if inference is not None:
        owns[0] = owns[0] | (inference.own & inference.shared)
        contexts.append(inference.context)
        owns.append(inference.own)
        parts["inference"] = [inference.mask & inference.shared, inference.mask & ~inference.shared]
    if traj is not None:
        traj_mask = traj.mask.to(ctx.mask.dtype)
        contexts.append(traj.context)
        owns.append(traj_mask)
        parts["traj"] = [traj_mask]
    widths = [c.shape[1] for c in contexts]
    offsets = {"main": 0, "demos": 0, "inference": 0, "traj": sum(widths) - widths[-1]}
    masks = []
    for name, held in parts.items():
        mask = ctx.mask.new_zeros((ctx.mask.shape[0], sum(widths)))
        start = offsets[name]
        for part in held:
            mask[:, start : start + part.shape[1]] = part
            start += part.shape[1]
        masks.append(mask)
    context = contexts[0] if len(contexts) == 1 else th.cat(contexts, dim=1)
    own = owns[0] if len(owns) == 1 else th.cat(owns, dim=1)
    pooled = dict(zip(parts, encoder.masked_pools(context, own, masks), strict=True))
    post = _Posteriors(*encoder.posterior_from(pooled["main"]), traj, pooled.get("demos"))
    post.inference_pooled = pooled.get("inference")
    if traj is not None:
        post.mu_traj, post.var_traj = encoder.posterior_from(pooled["traj"])
    return post


def _demo_latent(
    policy: PERILPolicy, post: _Posteriors, ctx: ContextSamples, z: th.Tensor, settings: LossSettings
) -> th.Tensor:
    """The ``z`` that ``L_bc`` conditions on: that of the task's training context with ``"mixed"``, else a draw from
    the posterior of the context's demonstrations alone, ``z ~ q(z | tau_E)``; detached unless ``bc_to_encoder``."""
    if settings.training_context == "mixed":
        z_demo = z
    else:
        encoder = policy.encoder
        assert post.demo_pooled is not None
        z_demo = encoder.sample(*encoder.posterior_from(post.demo_pooled))
    return z_demo if settings.bc_to_encoder else z_demo.detach()  # detached in Eq. 15 as written


def inference_loss(
    policy: PERILPolicy, ctx: ContextSamples, settings: LossSettings, rng: np.random.Generator, post: _Posteriors
) -> th.Tensor:
    """``L_infer``: for the tasks with own rows (``ctx.inference``), ``L_bc`` (Eq. 15's form) of the true task's
    held-out demonstrations (``ctx.clone_rows``) with ``z ~ q(z | demonstrations + own rows)``, the demonstrations
    being those shown under the task's training condition where it has one and its own otherwise, through the actor
    with its weights frozen: it trains the encoder alone to infer, from the agent's own rows, the task the
    demonstrations got wrong, and to keep the task they got right, while the actor keeps one meaning of ``z``.
    Zero for the tasks without own rows. The pooled statistics come from ``post`` where its encoder pass made them
    (:func:`_posteriors`)."""
    inference = ctx.inference
    assert inference is not None
    encoder = policy.encoder
    pooled = post.inference_pooled
    if pooled is None:
        pooled = encoder.masked_pools(inference.context, inference.own, [inference.mask])[0]
    z = encoder.sample(*encoder.own_row_posterior_from(pooled))
    obs_d, act_d, valid = sample_bc_rows(policy, ctx.clone_rows, ctx.clone_mask, settings.bc_batch_size, rng)
    valid = valid & inference.tasks.unsqueeze(1)
    policy.actor.requires_grad_(False)
    try:
        mean, log_std, _ = policy.actor.get_action_dist_params(policy.actor_input(obs_d, z.unsqueeze(1)).flatten(0, 1))
    finally:
        policy.actor.requires_grad_(True)
    return bc_loss(mean, log_std, act_d.flatten(0, 1), valid, settings.bc_loss, _action_dist(policy))


def _soft_target(
    policy: PERILPolicy,
    rb: ReplaySamples,
    z_bar: th.Tensor,
    ent_coef: th.Tensor,
    post: _Posteriors,
    gamma: float,
) -> tuple[th.Tensor, th.Tensor | None]:
    """Without gradients: the target of Eq. 11, and the truncated importance weights of the ``L_info`` trajectories
    (one actor pass for the next actions and ``log pi_theta`` of those trajectories)."""
    n_rows = z_bar.shape[0]
    next_obs = rb.next_observations.reshape(n_rows, -1)
    with th.no_grad():
        rows = [policy.actor_input(next_obs, z_bar)]
        traj = post.traj
        if traj is not None:
            rows.append(policy.actor_input(traj.context[..., : policy.obs_dim], traj.latents.unsqueeze(1)).flatten(0, 1))
        t_mean, t_log_std, _ = policy.actor.get_action_dist_params(th.cat(rows, dim=0))
        next_actions, next_log_prob = _action_dist(policy).log_prob_from_params(t_mean[:n_rows], t_log_std[:n_rows])
        next_q = th.cat(policy.critic_target(policy.actor_input(next_obs, z_bar), next_actions), dim=1)
        target_q = soft_q_target(rb.rewards.reshape(-1, 1), rb.dones.reshape(-1, 1), gamma, next_q, next_log_prob, ent_coef)
        if traj is None:
            return target_q, None
        od, ad = policy.obs_dim, policy.action_dim
        traj_actions = traj.context[..., od : od + ad].flatten(0, 1)
        log_pi = _action_dist(policy).proba_distribution(t_mean[n_rows:], t_log_std[n_rows:]).log_prob(traj_actions)
        return target_q, truncated_importance_weights(log_pi.reshape(traj.mask.shape), traj.log_probs, traj.mask)


def _temperature(temperature: EntropyTemperature, log_prob: th.Tensor, zero: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """The entropy coefficient ``alpha`` of this update (detached) and its loss (zero when ``alpha`` is fixed)."""
    if temperature.log_ent_coef is None:
        assert temperature.fixed is not None
        return temperature.fixed, zero
    ent_coef = th.exp(temperature.log_ent_coef.detach())
    return ent_coef, entropy_coef_loss(temperature.log_ent_coef, log_prob, temperature.target_entropy)


def _frozen_critic_q(policy: PERILPolicy, obs: th.Tensor, z_bar: th.Tensor, actions_pi: th.Tensor) -> th.Tensor:
    """``Q_j(o, a_pi, z_bar)`` of every critic ``[n, n_critics]``, differentiable in the actions only: the critic's
    weights need no gradient of ``L_actor``, which never updates them."""
    policy.critic.requires_grad_(False)
    try:
        return th.cat(policy.critic(policy.actor_input(obs, z_bar), actions_pi), dim=1)
    finally:
        policy.critic.requires_grad_(True)


def _actor_pass(
    policy: PERILPolicy,
    obs: th.Tensor,
    z_bar: th.Tensor,
    z: th.Tensor,
    post: _Posteriors,
    ctx: ContextSamples,
    settings: LossSettings,
    rng: np.random.Generator,
) -> tuple[th.Tensor, th.Tensor, th.Tensor | None]:
    """One actor pass over ``[RL rows | BC rows]``: the replay rows ``[obs, z_bar]`` and, where ``L_bc`` is on, the
    demonstration rows it clones with the ``z`` inferred for them.

    :return: the RL rows' actions drawn from the policy, their log-probabilities ``[N, 1]``, and ``L_bc`` (Eq. 15;
        ``None`` where it is off).
    """
    rows = [policy.actor_input(obs, z_bar)]
    bc_on = settings.w_bc > 0 and settings.use_demo_context
    if bc_on:
        z_demo = _demo_latent(policy, post, ctx, z, settings)
        obs_d, act_d, valid_d = sample_bc_rows(policy, ctx.clone_rows, ctx.clone_mask, settings.bc_batch_size, rng)
        rows.append(policy.actor_input(obs_d, z_demo.unsqueeze(1)).flatten(0, 1))
    mean, log_std, _ = policy.actor.get_action_dist_params(th.cat(rows, dim=0))
    n_rl = obs.shape[0]
    actions_pi, log_prob = _action_dist(policy).log_prob_from_params(mean[:n_rl], log_std[:n_rl])
    bc = None
    if bc_on:
        bc = bc_loss(mean[n_rl:], log_std[n_rl:], act_d.flatten(0, 1), valid_d, settings.bc_loss, _action_dist(policy))
    return actions_pi, log_prob.reshape(-1, 1), bc


def training_losses(
    policy: PERILPolicy,
    sampler: ContextSampler,
    tasks: np.ndarray,
    batch_size: int,
    settings: LossSettings,
    rng: np.random.Generator,
    temperature: EntropyTemperature,
) -> dict[str, th.Tensor]:
    """Every PERIL loss for one update on the training tasks ``tasks``, each with its graph: ``critic`` (Eq. 11),
    ``actor`` (Eq. 12), ``bc`` (Eq. 15), ``kl``, ``info`` (Eq. 17), ``aux`` (Eq. 8), ``infer``, ``reward``,
    ``ent_coef_loss``, and
    the detached ``ent_coef`` and ``importance_weight``."""
    zero = th.zeros((), device=policy.device)
    rb = sampler.sample_replay(tasks, batch_size, rng)
    ctx = training_context(
        sampler, tasks, settings.n_demos if settings.use_demo_context else 0, settings.context_batch_size, settings, rng
    )
    inference = ctx.inference if settings.w_infer > 0 else None
    traj = sampler.sample_trajectories(tasks, rng) if settings.w_mi > 0 else None
    bc_alone = settings.w_bc > 0 and settings.use_demo_context and settings.training_context != "mixed"
    post = _posteriors(policy.encoder, ctx, traj, inference, demos_alone=bc_alone)
    z = policy.encoder.sample(post.mu, post.var)  # z ~ q_phi(z | c_i), [R, |z|]
    z_rl = z.unsqueeze(1).expand(len(tasks), batch_size, policy.latent_dim).reshape(-1, policy.latent_dim)
    z_bar = z_rl.detach()
    obs = rb.observations.reshape(len(tasks) * batch_size, -1)
    n_rl = obs.shape[0]
    actions_pi, log_prob, bc = _actor_pass(policy, obs, z_bar, z, post, ctx, settings, rng)
    losses = {"bc": zero if bc is None else bc}
    ent_coef, losses["ent_coef_loss"] = _temperature(temperature, log_prob, zero)
    target_q, traj_weight = _soft_target(policy, rb, z_bar, ent_coef, post, settings.gamma)
    # L_critic reaches the encoder through z, its gradient there scaled by critic_encoder_weight
    w = settings.critic_encoder_weight
    z_critic = z_rl if w == 1.0 else z_bar + w * (z_rl - z_bar)
    losses["critic"] = critic_loss(policy.critic(policy.actor_input(obs, z_critic), rb.actions.reshape(n_rl, -1)), target_q)
    losses["kl"] = kl_loss(policy.encoder, post.mu, post.var)
    losses["info"] = zero
    if post.traj is not None and post.mu_traj is not None and post.var_traj is not None and traj_weight is not None:
        log_q = policy.encoder.log_prob(post.traj.latents, post.mu_traj, post.var_traj)  # z_b collected with tau_b
        losses["info"] = info_loss(log_q, traj_weight, post.traj.valid)
    losses["aux"] = aux_loss(policy.belief, z, sampler.sample_descriptors(tasks)) if settings.w_aux > 0 else zero
    losses["reward"] = zero
    if settings.w_reward > 0 and policy.reward_decoder is not None:
        losses["reward"] = reward_loss(policy.reward_decoder, ctx, z, rb)
    losses["infer"] = zero
    if ctx.inference is not None and settings.w_infer > 0:
        losses["infer"] = inference_loss(policy, ctx, settings, rng, post)
    # L_actor, z detached; the critic's weights are frozen here (the actor step never updates them)
    losses["actor"] = actor_loss(log_prob, _frozen_critic_q(policy, obs, z_bar, actions_pi), ent_coef, settings.actor_q_scale)
    losses["ent_coef"] = ent_coef.detach().reshape(())
    losses["importance_weight"] = zero + 1.0 if traj_weight is None else traj_weight.mean().detach()
    return losses
