"""The reward decoder and the particle belief of meta-test adaptation: ``L_reward`` trains the decoder alone, a row
without reward rules out the candidate whose goal it reached, the bank lies between the training tasks' latents, and a
model trained with ``w_reward`` adapts with particles before and after ``save``/``load``."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import torch as th

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from point_tasks import tiny_peril

from sb3_peril import PERIL
from sb3_peril.peril.particle_belief import ParticleBelief, latent_bank
from sb3_peril.peril.reward_decoder import RewardDecoder


def _goal_decoder() -> RewardDecoder:
    """A decoder fitted to ``r = 1`` iff ``o'`` lies within 0.15 of the goal ``z[:2]`` (2-d observations and actions)."""
    th.manual_seed(0)
    decoder = RewardDecoder(2, 2, 2, net_arch=[64, 64])
    optimizer = th.optim.Adam(decoder.parameters(), lr=3e-3)
    for _ in range(1500):
        z = th.rand(512, 2) * 2 - 1
        near = th.rand(512, 1) < 0.5  # half the rows at the goal
        next_obs = th.where(near, z + 0.05 * th.randn(512, 2), th.rand(512, 2) * 2 - 1)
        rewards = ((next_obs - z).norm(dim=1) < 0.15).float()
        loss = decoder.loss(th.zeros(512, 2), th.zeros(512, 2), next_obs, z, rewards)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return decoder


def _row(next_obs: list[float], reward: float) -> th.Tensor:
    return th.tensor([[0.0, 0.0, 0.0, 0.0, reward, *next_obs]])


def test_a_row_without_reward_rules_out_the_candidate_whose_goal_it_reached() -> None:
    decoder = _goal_decoder()
    shown, other = th.tensor([0.5, 0.5]), th.tensor([-0.5, 0.0])
    belief = ParticleBelief(shown, th.stack([other, th.tensor([0.0, -0.8])]), spacing=1.0, decoder=decoder)
    assert th.equal(belief.most_likely(), shown)  # before any row: the demonstrations' mean
    belief.observe(_row([0.5, 0.5], 0.0))  # at the shown goal, no reward
    assert th.equal(belief.most_likely(), other)  # the nearest candidate left
    belief.observe(_row([-0.5, 0.0], 1.0))  # rewarded at the other: it stays, the shown one is far behind
    weights = belief.probabilities()
    assert weights[1] > 0.9 and weights[0] < 0.05 and weights.sum() == pytest.approx(1.0)
    for _ in range(5):  # hovering just off the goal found, unrewarded: the belief keeps it, weighing no more rows
        belief.observe(_row([-0.5, 0.0], 0.0))
    assert th.equal(belief.most_likely(), other)
    np.testing.assert_array_equal(belief.probabilities(), weights)


def test_the_bank_holds_the_latents_and_points_between_neighbours() -> None:
    latents = th.tensor([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0], [5.0, 5.0], [5.0, 6.0], [9.0, 9.0]])
    bank, spacing = latent_bank(latents)
    assert bank.shape == (6 + 6 * 4 * 2, 2) and th.equal(bank[:6], latents)
    assert spacing == pytest.approx(float(th.tensor([1.0, 1.0, 2.0, 1.0, 1.0, 5.0]).median()))
    assert any(th.allclose(point, th.tensor([1.0 / 3.0, 0.0])) for point in bank)  # a third of the way from 0 to 1
    lo, hi = latents.min(0).values, latents.max(0).values
    assert bool(((bank >= lo - 1e-6) & (bank <= hi + 1e-6)).all())  # never outside the latents' box
    with pytest.raises(ValueError, match="at least 2 training tasks"):
        latent_bank(latents[:1])


def test_l_reward_trains_the_decoder_and_nothing_else() -> None:
    model = tiny_peril(w_reward=1.0, gradient_steps=0, n_epochs=1)
    model.learn(60)
    assert model.policy.reward_decoder is not None
    losses = model.compute_losses(np.arange(2), 16)
    model.policy.zero_grad()
    losses["reward"].backward()
    decoder, others = model.policy.reward_decoder, [model.policy.encoder, model.policy.actor, model.policy.critic]
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in decoder.parameters())
    assert all(p.grad is None or p.grad.abs().sum() == 0 for module in others for p in module.parameters())
    decoder_params = {id(p) for p in decoder.parameters()}
    assert decoder_params <= {id(p) for g in model.policy.encoder_optimizer.param_groups for p in g["params"]}


def test_a_model_with_a_decoder_adapts_with_particles_and_keeps_it_through_save(tmp_path: Path) -> None:
    model = tiny_peril(w_reward=1.0)
    model.learn(200)
    summary = model.evaluate_tasks(n_rollouts=2, belief="particles", condition="truncated")
    assert summary["belief"] == "particles" and summary["n_trials"] == len(model.test_tasks)
    # the trials run side by side each keep their own belief: as one at a time
    alone = model.evaluate_tasks(n_rollouts=2, belief="particles", condition="truncated", n_envs=1)
    for a, b in zip(alone["results"], summary["results"], strict=True):
        np.testing.assert_allclose(a.latents, b.latents, rtol=1e-4, atol=1e-5)
        np.testing.assert_allclose(a.returns, b.returns, rtol=1e-4, atol=1e-4)
    model.save(tmp_path / "m.zip")
    loaded = PERIL.load(tmp_path / "m.zip")
    assert loaded.policy.reward_decoder is not None
    for a, b in zip(model.policy.reward_decoder.parameters(), loaded.policy.reward_decoder.parameters(), strict=True):
        assert th.equal(a, b)
    first = model.adapt(model.test_tasks[0], n_rollouts=3, belief="particles", seed=4)
    again = loaded.adapt(loaded.test_tasks[0], n_rollouts=3, belief="particles", seed=4)
    np.testing.assert_array_equal(first.latents, again.latents)
    np.testing.assert_array_equal(first.successes, again.successes)
    # frozen takes the posterior's path, the ablation's, whatever the belief
    frozen = model.adapt(model.test_tasks[0], n_rollouts=3, belief="particles", seed=4, frozen=True)
    posterior = model.adapt(model.test_tasks[0], n_rollouts=3, seed=4, frozen=True)
    np.testing.assert_array_equal(frozen.latents, posterior.latents)


def test_particles_need_a_decoder_and_a_known_belief() -> None:
    model = tiny_peril()
    model.learn(60)
    assert model.policy.reward_decoder is None  # w_reward 0: no decoder is built
    with pytest.raises(ValueError, match=r"belief=\"particles\" needs a model trained with a reward decoder \(w_reward > 0\)"):
        model.evaluate_tasks(n_rollouts=1, belief="particles")
    with pytest.raises(ValueError, match="belief must be one of 'posterior', 'particles', got 'mixture'"):
        model.adapt(model.test_tasks[0], n_rollouts=1, belief="mixture")


def test_the_option_adaptation_belief_is_what_adaptation_holds_when_not_told_and_survives_save(tmp_path: Path) -> None:
    model = tiny_peril(w_reward=1.0, adaptation_belief="particles")
    model.learn(200)
    assert model.evaluate_tasks(n_rollouts=2)["belief"] == "particles"
    assert model.evaluate_tasks(n_rollouts=2, frozen=True)["belief"] == "posterior"  # the ablation's path
    told = model.adapt(model.test_tasks[0], n_rollouts=3, belief="particles", seed=4)
    default = model.adapt(model.test_tasks[0], n_rollouts=3, seed=4)
    posterior = model.adapt(model.test_tasks[0], n_rollouts=3, belief="posterior", seed=4)
    np.testing.assert_array_equal(told.latents, default.latents)
    assert not np.array_equal(default.latents, posterior.latents)  # the two beliefs act on different latents
    model.save(tmp_path / "m.zip")
    loaded = PERIL.load(tmp_path / "m.zip")
    assert loaded.adaptation_belief == "particles"
    np.testing.assert_array_equal(loaded.adapt(loaded.test_tasks[0], n_rollouts=3, seed=4).latents, default.latents)


def test_adaptation_belief_particles_needs_a_reward_decoder_and_a_known_name() -> None:
    with pytest.raises(ValueError, match=r"adaptation_belief='particles' needs w_reward > 0"):
        tiny_peril(adaptation_belief="particles")
    with pytest.raises(ValueError, match="adaptation_belief must be one of 'posterior', 'particles', got 'mixture'"):
        tiny_peril(w_reward=1.0, adaptation_belief="mixture")
    assert tiny_peril().adaptation_belief == "posterior"


def test_the_decoder_reads_the_whole_transition() -> None:
    th.manual_seed(0)
    obs, actions, next_obs, z = th.randn(6, 2), th.randn(6, 2), th.randn(6, 2), th.randn(2)
    decoder = RewardDecoder(2, 2, 2)  # reads (o, a, o'): another action, another probability
    assert decoder.net[0].in_features == 2 + 2 + 2 + 2
    assert not th.allclose(decoder(obs, actions, next_obs, z), decoder(obs, actions + 1.0, next_obs, z))
