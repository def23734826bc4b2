"""The corrected product encoder: the demonstrations' product of Gaussians, corrected by the agent's own rows."""

from __future__ import annotations

import pathlib

import pytest
import torch as th
from point_tasks import assert_same_predictions, tiny_peril
from point_tasks import context_rows as rows

from sb3_peril import PERIL
from sb3_peril.peril.context_encoder import ContextEncoder, CorrectedProductEncoder, make_encoder

SIZES = {"latent_dim": 3, "feature_dim": 8, "transition_arch": [16], "factor_arch": [8]}


def corrected(trained: bool = True) -> CorrectedProductEncoder:
    """A small corrected encoder; ``trained``: its correction's last layer drawn away from the zero it starts at, as
    training leaves it."""
    th.manual_seed(0)
    encoder = make_encoder("corrected", 2, 2, **SIZES)
    assert isinstance(encoder, CorrectedProductEncoder)
    if trained:
        last = encoder.correction[-1]
        assert isinstance(last, th.nn.Linear)
        th.nn.init.normal_(last.weight, std=0.3)
        th.nn.init.normal_(last.bias, std=0.3)
    return encoder


def test_the_correction_starts_as_the_identity() -> None:
    encoder = corrected(trained=False)
    demos, own_rows = rows(12, rewarded=3), rows(6, rewarded=1, seed=1)
    own = (th.arange(18) >= 12).unsqueeze(0)
    th.testing.assert_close(encoder(th.cat([demos, own_rows]).unsqueeze(0), own=own), encoder(demos.unsqueeze(0)))


def test_the_own_row_posterior_trains_the_correction_alone() -> None:
    encoder = corrected()
    context, own = rows(12, rewarded=3), th.arange(12) >= 8
    pooled = encoder.pool(encoder.row_statistics(context, own))
    mu, var = encoder.own_row_posterior_from(pooled)
    th.testing.assert_close((mu, var), encoder.posterior_from(pooled))
    (mu.sum() + var.sum()).backward()
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in encoder.correction.parameters())
    others = [p for name, p in encoder.named_parameters() if not name.startswith("correction.")]
    assert others and all(p.grad is None or p.grad.abs().sum() == 0 for p in others)
    # the product encoder's own-row posterior is its posterior, gradient and all
    product = ContextEncoder(2, 2, **SIZES)  # type: ignore[arg-type]
    product.own_row_posterior_from(product.pool(product.row_statistics(context, own)))[0].sum().backward()
    assert all(p.grad is not None for p in product.factor_net.parameters())


def test_statistics_are_additive_and_the_empty_context_is_the_prior() -> None:
    encoder = corrected()
    context, own = rows(9, rewarded=2), th.tensor([False] * 4 + [True] * 5)
    stats = encoder.row_statistics(context, own)
    assert stats.shape == (9, encoder.statistics_dim)
    whole = encoder.posterior_from(encoder.pool(stats))
    split = encoder.posterior_from(encoder.pool(stats[:3]) + encoder.pool(stats[3:]))
    th.testing.assert_close(whole, split)
    th.testing.assert_close(encoder(context.unsqueeze(0), own=own.unsqueeze(0)), tuple(x.unsqueeze(0) for x in whole))
    assert int(encoder.count_of(encoder.pool(stats)).item()) == 9
    mu, var = encoder(th.zeros(2, 0, 7))
    assert th.equal(mu, th.zeros(2, 3)) and th.equal(var, th.ones(2, 3))


def test_without_own_rows_it_is_the_product_of_the_demonstrations() -> None:
    encoder = corrected()
    product = ContextEncoder(2, 2, **SIZES)  # type: ignore[arg-type]
    product.load_state_dict({k: v for k, v in encoder.state_dict().items() if not k.startswith("correction.")})
    demos = rows(12, rewarded=3).unsqueeze(0)
    th.testing.assert_close(encoder(demos), product(demos))
    # the agent's rows change the belief, and only they reach the correction network
    own_rows = rows(6, rewarded=1, seed=1)
    context = th.cat([demos[0], own_rows]).unsqueeze(0)
    own = (th.arange(18) >= 12).unsqueeze(0)
    mu, _ = encoder(context, own=own)
    assert not th.allclose(mu, product(demos)[0])
    mu.sum().backward()
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in encoder.correction.parameters())
    encoder.zero_grad()
    encoder(demos)[0].sum().backward()
    assert all(p.grad is None or p.grad.abs().sum() == 0 for p in encoder.correction.parameters())


def test_a_rewarded_own_row_moves_the_belief_unlike_an_unrewarded_one() -> None:
    encoder = corrected()
    demos, own_row = rows(12, rewarded=3), rows(1, seed=2)
    rewarded_row = own_row.clone()
    rewarded_row[:, 4] = 1.0
    own = (th.arange(13) >= 12).unsqueeze(0)
    mu_failed, _ = encoder(th.cat([demos, own_row]).unsqueeze(0), own=own)
    mu_rewarded, _ = encoder(th.cat([demos, rewarded_row]).unsqueeze(0), own=own)
    assert not th.allclose(mu_failed, mu_rewarded)


@pytest.fixture(scope="module")
def trained() -> PERIL:
    model = tiny_peril(encoder_type="corrected", condition_share=1.0, w_mi=0.0, n_epochs=2)
    model.learn()
    return model


def test_learns_with_training_conditions_and_survives_save_and_load(trained: PERIL, tmp_path: pathlib.Path) -> None:
    assert isinstance(trained.policy.encoder, CorrectedProductEncoder)
    assert all(th.isfinite(p).all() for p in trained.policy.parameters())
    trained.save(tmp_path / "m.zip")
    loaded = PERIL.load(tmp_path / "m.zip", device="cpu")
    assert isinstance(loaded.policy.encoder, CorrectedProductEncoder) and loaded.encoder_type == "corrected"
    assert_same_predictions(trained, loaded)
    result = trained.adapt(trained.test_tasks[0], n_rollouts=3, seed=0)
    assert result.latents.shape == (3, trained.latent_dim)
