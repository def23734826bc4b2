"""The context encoder: product of Gaussians, prior, KL and log-density against closed forms."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from hypothesis import given, settings
from hypothesis import strategies as st

from sb3_peril.peril.belief import BeliefModule
from sb3_peril.peril.context_encoder import ContextEncoder


def make_encoder(latent_dim: int = 3) -> ContextEncoder:
    th.manual_seed(0)
    return ContextEncoder(obs_dim=2, action_dim=2, latent_dim=latent_dim, feature_dim=8, transition_arch=[16], factor_arch=[8])


def test_product_of_gaussians_matches_closed_form() -> None:
    encoder = make_encoder()
    context = th.randn(2, 5, encoder.transition_dim)
    mu_n, var_n = encoder.factors(context)
    mu, var = encoder(context)
    expected_var = 1.0 / (1.0 / var_n).sum(1)
    expected_mu = expected_var * (mu_n / var_n).sum(1)
    assert th.allclose(var, expected_var, rtol=1e-5)
    assert th.allclose(mu, expected_mu, rtol=1e-4, atol=1e-6)
    assert mu.shape == (2, 3) and var.shape == (2, 3)


@settings(max_examples=25, deadline=None)
@given(
    mus=st.lists(st.floats(-3, 3), min_size=1, max_size=6),
    variances=st.lists(st.floats(0.05, 4.0), min_size=6, max_size=6),
)
def test_combine_two_factor_closed_form(mus: list[float], variances: list[float]) -> None:
    # 1-D Gaussians: the product of N(m_i, v_i) is N(sum(m_i/v_i)/sum(1/v_i), 1/sum(1/v_i))
    n = len(mus)
    mu_n = th.tensor(mus, dtype=th.float64).reshape(1, n, 1)
    var_n = th.tensor(variances[:n], dtype=th.float64).reshape(1, n, 1)
    mu, var = ContextEncoder.combine(*ContextEncoder.natural_params(mu_n, var_n))
    precision = sum(1.0 / v for v in variances[:n])
    assert var.item() == pytest.approx(1.0 / precision, rel=1e-9)
    assert mu.item() == pytest.approx(sum(m / v for m, v in zip(mus, variances[:n])) / precision, rel=1e-7, abs=1e-9)


def test_empty_context_is_the_prior_and_mask_ignores_padding() -> None:
    encoder = make_encoder()
    mu, var = encoder(th.zeros(4, 0, encoder.transition_dim))
    assert th.equal(mu, th.zeros(4, 3)) and th.equal(var, th.ones(4, 3))
    context = th.randn(2, 6, encoder.transition_dim)
    mask = th.tensor([[True] * 3 + [False] * 3, [False] * 6])
    mu, var = encoder(context, mask)
    mu_ref, var_ref = encoder(context[:1, :3])
    assert th.allclose(mu[0], mu_ref[0], atol=1e-6) and th.allclose(var[0], var_ref[0], atol=1e-6)
    assert th.equal(mu[1], th.zeros(3)) and th.equal(var[1], th.ones(3))


def test_natural_params_are_additive() -> None:
    encoder = make_encoder()
    context = th.randn(1, 8, encoder.transition_dim)
    mu_n, var_n = encoder.factors(context)
    a = encoder.natural_params(mu_n[:, :5], var_n[:, :5])
    b = encoder.natural_params(mu_n[:, 5:], var_n[:, 5:])
    mu, var = encoder.combine(a[0] + b[0], a[1] + b[1], a[2] + b[2])
    mu_all, var_all = encoder(context)
    assert th.allclose(mu, mu_all, atol=1e-5) and th.allclose(var, var_all, atol=1e-6)


def test_kl_and_log_prob_match_torch_distributions() -> None:
    mu = th.randn(5, 3)
    var = th.rand(5, 3) + 0.1
    z = th.randn(5, 3)
    q = th.distributions.Normal(mu, var.sqrt())
    prior = th.distributions.Normal(th.zeros(3), th.ones(3))
    kl = th.distributions.kl_divergence(q, prior).sum(-1)
    assert th.allclose(ContextEncoder.kl_to_prior(mu, var), kl, atol=1e-5)
    assert th.allclose(ContextEncoder.log_prob(z, mu, var), q.log_prob(z).sum(-1), atol=1e-5)


def test_sample_is_reparameterised() -> None:
    mu = th.zeros(2, 3, requires_grad=True)
    var = th.ones(2, 3, requires_grad=True)
    ContextEncoder.sample(mu, var).sum().backward()
    assert mu.grad is not None and var.grad is not None
    th.manual_seed(0)
    samples = ContextEncoder.sample(th.full((20000, 1), 2.0), th.full((20000, 1), 0.25))
    assert samples.mean().item() == pytest.approx(2.0, abs=0.02)
    assert samples.std().item() == pytest.approx(0.5, abs=0.02)


def test_variance_floor_and_wrong_width() -> None:
    encoder = make_encoder()
    _, var = encoder.factors(th.randn(3, encoder.transition_dim) * 1e3)
    assert bool((var >= 1e-7).all())
    with pytest.raises(ValueError, match="context"):
        encoder(th.zeros(1, 4, encoder.transition_dim + 1))
    with pytest.raises(ValueError, match="latent_dim"):
        ContextEncoder(2, 2, latent_dim=0)


def test_belief_module_nll() -> None:
    belief = BeliefModule(latent_dim=3, descriptor_dim=2)
    z = th.randn(4, 3)
    b = th.randn(4, 2)
    mean, log_std = belief(z)
    expected = -th.distributions.Normal(mean, log_std.exp()).log_prob(b).sum(-1)
    assert th.allclose(belief.nll(z, b), expected, atol=1e-5)
    assert np.isfinite(belief.nll(z, b).detach().numpy()).all()


def test_standardisation_is_fitted_and_kept_in_the_state_dict() -> None:
    encoder = make_encoder()
    rows = th.randn(50, encoder.transition_dim) * 3.0 + 5.0
    encoder.fit_normalization(rows)
    assert th.allclose(encoder.input_shift, rows.mean(0)) and th.allclose(encoder.input_scale, rows.std(0))
    standardised = make_encoder()
    standardised.load_state_dict(encoder.state_dict())
    assert th.allclose(standardised(rows.unsqueeze(0))[0], encoder(rows.unsqueeze(0))[0])
    # a state dict without the standardisation is refused, not read as the identity
    partial = {k: v for k, v in encoder.state_dict().items() if not k.startswith("input_")}
    with pytest.raises(RuntimeError, match="input_shift"):
        make_encoder().load_state_dict(partial)


def test_bfloat16_factors_follow_float32_and_train_the_encoder() -> None:
    encoder = make_encoder()
    context = th.randn(3, 40, encoder.transition_dim)
    mu32, var32 = encoder.factors(context)
    encoder.precision = "bfloat16"
    mu16, var16 = encoder.factors(context)
    # the factors leave the encoder in float32, within bfloat16's rounding of the float32 ones, and not equal to them
    assert mu16.dtype == var16.dtype == th.float32
    assert th.allclose(mu16, mu32, atol=0.05) and th.allclose(var16, var32, rtol=0.05, atol=0.01)
    assert not th.equal(mu16, mu32)
    mu, var = encoder(context)
    (mu.sum() + var.sum()).backward()
    for name, parameter in encoder.named_parameters():
        assert parameter.grad is not None and parameter.grad.dtype == th.float32, name
        assert th.isfinite(parameter.grad).all() and parameter.grad.abs().sum() > 0, name


def test_precision_is_checked_and_auto_resolves_by_hardware() -> None:
    from sb3_peril.peril.precision import autocast_dtype, native_bfloat16

    with pytest.raises(ValueError, match="precision must be one of 'auto', 'float32', 'bfloat16', got 'bf16'"):
        ContextEncoder(obs_dim=2, action_dim=2, precision="bf16")
    cpu = th.device("cpu")
    assert autocast_dtype("float32", cpu) is None
    assert autocast_dtype("bfloat16", cpu) == th.bfloat16
    assert autocast_dtype("auto", cpu) == (th.bfloat16 if native_bfloat16("cpu") else None)
