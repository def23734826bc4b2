"""PERIL's gradient updates: one pre-training step and one training step, the optimiser steps over the losses of
:mod:`sb3_peril.peril.losses`.

In a training step the actor optimiser takes ``L_actor + w_bc L_bc``, the critic and encoder optimisers
``L_critic + w_kl L_KL + w_mi L_info + w_aux L_aux + w_infer L_infer + w_reward L_reward`` (the critic optimiser
holds ``theta_Q``, the encoder optimiser ``phi``, ``lambda`` and the reward decoder's ``psi``). The terms reach
disjoint parameters, except ``L_critic``, which reaches the encoder through ``z``, and ``L_bc``, which also does with
``bc_to_encoder``: one backward pass serves all.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch as th

from sb3_peril.peril.context_sampler import ContextSampler
from sb3_peril.peril.losses import LossSettings, pretraining_losses
from sb3_peril.peril.policies import PERILPolicy


def check_finite(names: Sequence[str], values: th.Tensor, phase: str, n_updates: int) -> np.ndarray:
    """The loss values as an array; a ``FloatingPointError`` naming the first that is not finite."""
    array = values.detach().cpu().numpy()
    bad = ~np.isfinite(array)
    if bad.any():
        name = names[int(np.argmax(bad))]
        raise FloatingPointError(
            f"PERIL {phase}: the {name} loss is {array[int(np.argmax(bad))]} at update {n_updates}; "
            "training stopped (try a lower learning_rate or reward_scale)"
        )
    return array


def pretraining_step(
    policy: PERILPolicy,
    sampler: ContextSampler,
    tasks: np.ndarray,
    settings: LossSettings,
    rng: np.random.Generator,
    n_updates: int,
) -> np.ndarray:
    """One step of ``L_bc + w_kl L_KL + w_aux L_aux + w_reward L_reward`` (actor and encoder optimisers); returns the
    values of the first three."""
    losses = pretraining_losses(policy, sampler, tasks, settings, rng)
    values = check_finite(
        ["bc", "kl", "aux"], th.stack([losses["bc"], losses["kl"], losses["aux"]]), "pre-training", n_updates
    )
    optimizers = [policy.actor.optimizer, policy.encoder_optimizer]
    for optimizer in optimizers:
        optimizer.zero_grad()
    (
        losses["bc"] + settings.w_kl * losses["kl"] + settings.w_aux * losses["aux"] + settings.w_reward * losses["reward"]
    ).backward()
    for optimizer in optimizers:
        optimizer.step()
    return values


@dataclass
class PretrainingResult:
    """What a pre-training run did: the mean ``bc``, ``kl`` and ``aux`` values and its steps."""

    means: np.ndarray
    steps: int


def run_pretraining(
    policy: PERILPolicy,
    sampler: ContextSampler,
    steps: int,
    meta_batch_size: int,
    settings: LossSettings,
    rng: np.random.Generator,
    n_updates: int,
    on_step: Callable[[int, np.ndarray], None] | None = None,
) -> PretrainingResult:
    """``steps`` pre-training steps on every training task, as the paper, each on ``meta_batch_size`` of them drawn
    without replacement. ``on_step`` is called after each step with its number and its ``bc``, ``kl`` and ``aux``
    values (progress output).
    """
    train_tasks = np.arange(sampler.buffers.n_tasks)
    history = []
    for step in range(1, steps + 1):
        tasks = rng.choice(train_tasks, meta_batch_size, replace=False)
        history.append(pretraining_step(policy, sampler, tasks, settings, rng, n_updates))
        if on_step is not None:
            on_step(step, history[-1])
    means = np.mean(np.stack(history), axis=0) if history else np.full(3, np.nan)
    return PretrainingResult(means, len(history))


def training_step(
    policy: PERILPolicy,
    losses: dict[str, th.Tensor],
    settings: LossSettings,
    ent_coef_optimizer: th.optim.Optimizer | None,
    names: Sequence[str],
    n_updates: int,
    actor_follows_critic: bool = True,
) -> np.ndarray:
    """The optimiser steps of one training update over ``losses`` (from
    :func:`~sb3_peril.peril.losses.training_losses`), the ``n_updates``-th of the run, with ``L_actor`` in the actor's
    step unless ``actor_follows_critic`` is False (the critic's warm-up); returns the values of ``names`` and, last,
    the mean importance weight."""
    stacked = th.stack([losses[name].detach().float().reshape(()) for name in [*names, "importance_weight"]])
    values = check_finite([*names, "importance_weight"], stacked, "training", n_updates)
    if ent_coef_optimizer is not None:
        ent_coef_optimizer.zero_grad()
        losses["ent_coef_loss"].backward()
        ent_coef_optimizer.step()
    optimizers = [policy.actor.optimizer, policy.critic.optimizer, policy.encoder_optimizer]
    for optimizer in optimizers:
        optimizer.zero_grad()
    actor_term = losses["actor"] if actor_follows_critic else 0.0 * losses["actor"]
    actor_loss = actor_term + settings.w_bc * losses["bc"]
    encoder_loss = (
        losses["critic"]
        + settings.w_kl * losses["kl"]
        + settings.w_mi * losses["info"]
        + settings.w_aux * losses["aux"]
        + settings.w_infer * losses["infer"]
        + settings.w_reward * losses["reward"]
    )
    (actor_loss + encoder_loss).backward()
    for optimizer in optimizers:
        optimizer.step()
    return values
