"""PERIL's gradient updates: one pre-training step and one training step, the optimiser steps over the losses of
:mod:`sb3_peril.peril.losses`.

In a training step the actor optimiser takes ``L_actor + w_bc L_bc``, the critic and encoder optimisers
``L_critic + w_kl L_KL + w_mi L_info + w_aux L_aux`` (the critic optimiser holds ``theta_Q``, the encoder optimiser
``phi`` and ``lambda``). The terms reach disjoint parameters, except ``L_critic``, which reaches the encoder through
``z``, and ``L_bc``, which also does with ``bc_to_encoder``: one backward pass serves all.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch as th

from sb3_peril.peril.losses import LossSettings, pretraining_losses
from sb3_peril.peril.policies import PERILPolicy
from sb3_peril.peril.task_buffers import TaskBuffers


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
    buffers: TaskBuffers,
    tasks: np.ndarray,
    settings: LossSettings,
    rng: np.random.Generator,
    n_updates: int,
) -> np.ndarray:
    """One step of ``L_bc + w_kl L_KL + w_aux L_aux`` (actor and encoder optimisers); returns the three values."""
    losses = pretraining_losses(policy, buffers, tasks, settings, rng)
    values = check_finite(
        ["bc", "kl", "aux"], th.stack([losses["bc"], losses["kl"], losses["aux"]]), "pre-training", n_updates
    )
    optimizers = [policy.actor.optimizer, policy.encoder_optimizer]
    for optimizer in optimizers:
        optimizer.zero_grad()
    (losses["bc"] + settings.w_kl * losses["kl"] + settings.w_aux * losses["aux"]).backward()
    for optimizer in optimizers:
        optimizer.step()
    return values


def run_pretraining(
    policy: PERILPolicy,
    buffers: TaskBuffers,
    steps: int,
    meta_batch_size: int,
    settings: LossSettings,
    rng: np.random.Generator,
    n_updates: int,
) -> np.ndarray:
    """``steps`` pre-training steps, each on ``meta_batch_size`` training tasks drawn without replacement; returns the
    mean ``bc``, ``kl`` and ``aux`` values."""
    history = []
    for _ in range(steps):
        tasks = rng.choice(buffers.n_tasks, meta_batch_size, replace=False)
        history.append(pretraining_step(policy, buffers, tasks, settings, rng, n_updates))
    return np.mean(np.stack(history), axis=0)


def training_step(
    policy: PERILPolicy,
    losses: dict[str, th.Tensor],
    settings: LossSettings,
    ent_coef_optimizer: th.optim.Optimizer | None,
    names: Sequence[str],
    n_updates: int,
) -> np.ndarray:
    """The optimiser steps of one training update over ``losses`` (from
    :func:`~sb3_peril.peril.losses.training_losses`); returns the values of ``names`` and, last, the mean importance
    weight."""
    stacked = th.stack([losses[name].detach().float().reshape(()) for name in [*names, "importance_weight"]])
    values = check_finite([*names, "importance_weight"], stacked, "training", n_updates)
    if ent_coef_optimizer is not None:
        ent_coef_optimizer.zero_grad()
        losses["ent_coef_loss"].backward()
        ent_coef_optimizer.step()
    optimizers = [policy.actor.optimizer, policy.critic.optimizer, policy.encoder_optimizer]
    for optimizer in optimizers:
        optimizer.zero_grad()
    actor_loss = losses["actor"] + settings.w_bc * losses["bc"]
    encoder_loss = (
        losses["critic"] + settings.w_kl * losses["kl"] + settings.w_mi * losses["info"] + settings.w_aux * losses["aux"]
    )
    (actor_loss + encoder_loss).backward()
    for optimizer in optimizers:
        optimizer.step()
    return values
