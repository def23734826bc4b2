"""The corrected encoder: the paper's product of Gaussians, corrected from the agent's own rows by a part that
``L_infer`` alone may train, so that what the demonstrations alone say is never changed by it."""

from __future__ import annotations

import pytest
import torch as th

from sb3_peril.peril.context_encoder import ContextEncoder, CorrectedContextEncoder, make_encoder

ARGS = (2, 2)
KWARGS = {"latent_dim": 3, "feature_dim": 8, "transition_arch": [16], "factor_arch": [8]}


def corrected(perturbed: bool = True) -> CorrectedContextEncoder:
    """A corrected encoder; ``perturbed``: its correction head's zero-initialised last layer set to random weights."""
    th.manual_seed(0)
    encoder = make_encoder("corrected", *ARGS, **KWARGS)
    assert isinstance(encoder, CorrectedContextEncoder)
    if perturbed:
        last = encoder.correction_head[-1]
        assert isinstance(last, th.nn.Linear)
        th.nn.init.normal_(last.weight, std=0.5)
        th.nn.init.normal_(last.bias, std=0.5)
    return encoder


def product_of(encoder: CorrectedContextEncoder) -> ContextEncoder:
    """The product-of-Gaussians encoder with the corrected encoder's shared weights."""
    product = make_encoder("product", *ARGS, **KWARGS)
    product.load_state_dict({k: v for k, v in encoder.state_dict().items() if k in product.state_dict()})
    return product


def rows(n: int, rewarded: int = 0, seed: int = 0) -> th.Tensor:
    context = th.randn(n, 7, generator=th.Generator().manual_seed(seed))
    context[:, 4] = 0.0
    context[:rewarded, 4] = 1.0
    return context


def test_without_own_rows_the_posterior_is_the_products() -> None:
    encoder = corrected()
    product = product_of(encoder)
    demos = rows(12, rewarded=3)
    th.testing.assert_close(encoder(demos.unsqueeze(0)), product(demos.unsqueeze(0)))
    own = th.tensor([False] * 12 + [True] * 5)
    with_own = th.cat([demos, rows(5, rewarded=1, seed=1)]).unsqueeze(0)
    corrected_mu, _ = encoder(with_own, own=own.unsqueeze(0))
    product_mu, _ = product(with_own)
    assert not th.allclose(corrected_mu, product_mu, atol=1e-3)  # own rows are corrected for
    fresh = corrected(perturbed=False)  # the head starts at zero: the encoder starts as the paper's
    th.testing.assert_close(fresh(with_own, own=own.unsqueeze(0)), product_of(fresh)(with_own))


def test_corrected_statistics_are_additive_padded_and_tell_rewarded_own_rows() -> None:
    encoder = corrected()
    context, own = rows(9, rewarded=2), th.tensor([True, False, False, False, True, True, True, False, True])
    stats = encoder.row_statistics(context, own)
    assert stats.shape == (9, encoder.statistics_dim)
    whole = encoder.posterior_from(encoder.pool(stats))
    th.testing.assert_close(whole, encoder.posterior_from(encoder.pool(stats[:4]) + encoder.pool(stats[4:])))
    assert int(encoder.count_of(encoder.pool(stats)).item()) == 9
    padded = th.cat([context, th.randn(3, 7)]).unsqueeze(0)
    mask = th.tensor([[True] * 9 + [False] * 3])
    th.testing.assert_close(
        encoder(padded, mask, th.cat([own, th.ones(3, dtype=th.bool)]).unsqueeze(0)), tuple(x.unsqueeze(0) for x in whole)
    )
    unrewarded = context.clone()
    unrewarded[0, 4] = 0.0  # the one rewarded row of the agent's own loses its reward
    assert not th.allclose(encoder(unrewarded, own=own)[0], whole[0], atol=1e-4)
    mu, var = encoder(th.zeros(2, 0, 7))
    assert th.equal(mu, th.zeros(2, 3)) and th.equal(var, th.ones(2, 3))


@pytest.mark.parametrize("for_inference", [False, True])
def test_l_infer_reaches_the_correction_only(for_inference: bool) -> None:
    encoder = corrected()
    context, own = rows(10, rewarded=3), th.tensor([False] * 5 + [True] * 5)
    pooled = encoder.pool(encoder.row_statistics(context, own))
    mu, var = encoder.posterior_from(encoder.for_inference(pooled) if for_inference else pooled)
    (mu.pow(2).sum() + var.sum()).backward()
    for name, parameter in encoder.named_parameters():
        reached = parameter.grad is not None and bool(parameter.grad.abs().sum() > 0)
        shared = name.startswith(("transition_net", "factor_net"))
        assert reached == (not (for_inference and shared)), name


def test_other_encoders_let_l_infer_reach_everything() -> None:
    th.manual_seed(0)
    encoder = make_encoder("pooled", *ARGS, **KWARGS)
    pooled = encoder.pool(encoder.row_statistics(rows(6, rewarded=2), th.tensor([False] * 3 + [True] * 3)))
    assert encoder.for_inference(pooled) is pooled
