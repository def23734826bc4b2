"""Which loss reaches which parameters (paper Figure 8 and Eqs. 11-17)."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from point_tasks import tiny_peril

from sb3_peril import PERIL
from sb3_peril.peril.collection import action_and_log_prob
from sb3_peril.peril.losses import actor_loss
from sb3_peril.peril.presets import TASK_INFERENCES


@pytest.fixture(scope="module")
def model() -> PERIL:
    # L_info on (w_mi > 0, the paper's Eq. 14) so that its gradient can be checked; the presets have it off
    model = tiny_peril(variant="peril_a", w_mi=0.2, gradient_steps=0, pretraining_steps=0)
    model.learn()
    return model


def grads_of(model: PERIL, loss: th.Tensor) -> dict[str, bool]:
    """Whether ``loss`` gives a non-zero gradient to each module of the policy."""
    modules = {
        "actor": model.actor,
        "critic": model.critic,
        "critic_target": model.critic_target,
        "encoder": model.policy.encoder,
        "belief": model.policy.belief,
    }
    for module in modules.values():
        module.zero_grad(set_to_none=True)
    loss.backward()
    return {
        name: any(p.grad is not None and bool(p.grad.abs().sum() > 0) for p in module.parameters())
        for name, module in modules.items()
    }


def losses(model: PERIL) -> dict[str, th.Tensor]:
    th.manual_seed(0)
    return model.compute_losses(np.arange(model.meta_batch_size), model.batch_size)


def test_critic_loss_reaches_critic_and_encoder_only(model: PERIL) -> None:
    reached = grads_of(model, losses(model)["critic"])
    assert reached == {"actor": False, "critic": True, "critic_target": False, "encoder": True, "belief": False}


def test_actor_loss_does_not_reach_the_encoder(model: PERIL) -> None:
    reached = grads_of(model, losses(model)["actor"])
    assert reached["actor"] and not reached["encoder"] and not reached["belief"]


def test_bc_loss_reaches_actor_and_encoder_with_bc_to_encoder(model: PERIL) -> None:
    assert model.inference.bc_to_encoder
    reached = grads_of(model, losses(model)["bc"])
    assert reached == {"actor": True, "critic": False, "critic_target": False, "encoder": True, "belief": False}


def test_bc_loss_reaches_the_actor_only_as_in_the_paper() -> None:
    # Eq. 15 as written: z detached
    model = tiny_peril(variant="peril_paper", gradient_steps=0, pretraining_steps=0)
    model.learn()
    assert not model.inference.bc_to_encoder
    reached = grads_of(model, losses(model)["bc"])
    assert reached == {"actor": True, "critic": False, "critic_target": False, "encoder": False, "belief": False}


def test_aux_loss_never_touches_actor_or_critic(model: PERIL) -> None:
    reached = grads_of(model, losses(model)["aux"])
    assert reached == {"actor": False, "critic": False, "critic_target": False, "encoder": True, "belief": True}


@pytest.mark.parametrize("name", ["kl", "info"])
def test_encoder_only_losses(model: PERIL, name: str) -> None:
    reached = grads_of(model, losses(model)[name])
    assert reached == {"actor": False, "critic": False, "critic_target": False, "encoder": True, "belief": False}


def test_importance_weight_is_truncated(model: PERIL) -> None:
    weight = losses(model)["importance_weight"]
    assert not weight.requires_grad and 0.0 < weight.item() <= 1.0


def test_one_update_moves_each_optimiser_group(model: PERIL) -> None:
    before = {
        name: [p.detach().clone() for p in m.parameters()]
        for name, m in (
            ("actor", model.actor),
            ("critic", model.critic),
            ("encoder", model.policy.encoder),
            ("belief", model.policy.belief),
        )
    }
    target_before = [p.detach().clone() for p in model.critic_target.parameters()]
    model.train(gradient_steps=1, batch_size=model.batch_size)
    for name, module in (
        ("actor", model.actor),
        ("critic", model.critic),
        ("encoder", model.policy.encoder),
        ("belief", model.policy.belief),
    ):
        changed = any(not th.equal(a, b) for a, b in zip(before[name], module.parameters()))
        assert changed, f"{name} did not change"
    assert any(not th.equal(a, b) for a, b in zip(target_before, model.critic_target.parameters()))
    for key in (
        "train/critic_loss",
        "train/actor_loss",
        "train/bc_loss",
        "train/kl_loss",
        "train/info_loss",
        "train/aux_loss",
    ):
        assert key in model.logger.name_to_value


def test_fast_collection_log_prob_matches_sb3(model: PERIL) -> None:
    rows = th.randn(64, model.policy.obs_dim + model.latent_dim)
    th.manual_seed(1)
    actions, log_prob = action_and_log_prob(model.policy, rows)
    mean, log_std, _ = model.actor.get_action_dist_params(rows)
    reference = model.actor.action_dist.proba_distribution(mean, log_std).log_prob(actions)  # type: ignore[attr-defined]
    assert th.allclose(log_prob, reference, atol=1e-3, rtol=1e-4)


def test_critic_warmup_keeps_l_actor_off_the_actor_for_its_updates() -> None:
    model = tiny_peril(w_bc=0.0, critic_warmup_updates=4, gradient_steps=0, pretraining_steps=0)
    model.learn()
    actor_before = [p.detach().clone() for p in model.actor.parameters()]
    critic_before = [p.detach().clone() for p in model.critic.parameters()]
    model.train(4, model.batch_size)  # the warm-up: no L_bc (w_bc 0), and L_actor held off the actor
    assert all(th.equal(a, p) for a, p in zip(actor_before, model.actor.parameters()))
    assert not all(th.equal(c, p) for c, p in zip(critic_before, model.critic.parameters()))  # the critic fits
    model.train(1, model.batch_size)  # the first update after it: L_actor reaches the actor
    assert not all(th.equal(a, p) for a, p in zip(actor_before, model.actor.parameters()))


def test_actor_q_scale_zero_is_the_papers_unscaled_l_actor() -> None:
    assert TASK_INFERENCES["peril"].actor_q_scale == 1.0
    assert TASK_INFERENCES["paper"].actor_q_scale is None  # off, as the paper
    assert tiny_peril(task_inference="paper")._loss_settings().actor_q_scale is None
    log_prob, q_pi, alpha = th.tensor([[-1.0], [0.5]]), th.tensor([[4.0, 6.0], [-8.0, 2.0]]), th.tensor(0.1)
    plain = (alpha * log_prob - th.tensor([[4.0], [-8.0]])).mean()
    assert th.allclose(actor_loss(log_prob, q_pi, alpha, None), plain)
    assert th.allclose(actor_loss(log_prob, q_pi, alpha, 2.0), plain * 2.0 / 6.0)  # mean |min_j Q_j| = 6
