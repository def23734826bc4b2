"""The reward decoder ``p_psi(r | o, a, o', z)``: the probability that a transition earns the sparse reward in the task
that ``z`` stands for (ours; the paper has no such module).

The context encoder's product of Gaussian factors can only add precision: a failed rollout cannot say "the goal is not
here". The decoder can: under the belief ``z`` of a goal at the place a rollout reached, it predicts the sparse reward
there, and the rollout's zero rewards make that ``z`` unlikely. Meta-test adaptation weighs candidate latents by it
(:mod:`sb3_peril.peril.particle_belief`). It trains on the replay rows of the training tasks with the ``z`` of the
task's context, detached (:func:`~sb3_peril.peril.losses.reward_loss`): it reads the encoder, never trains it.
"""

from __future__ import annotations

import torch as th
from stable_baselines3.common.torch_layers import create_mlp
from torch import nn
from torch.nn import functional as F

#: the decoder's probabilities are kept within ``[PROB_FLOOR, 1 - PROB_FLOOR]`` in a likelihood: one row never makes
#: a latent impossible, so a decoder that is wrong on a row costs a bounded amount of belief
PROB_FLOOR = 0.02


class RewardDecoder(nn.Module):
    """``p_psi(r = 1 | o, a, o', z)`` as an MLP ``[2|o| + |a| + |z|, 64, 64, 1]`` with a logit output.

    :param obs_dim: size of an observation.
    :param action_dim: size of an action (scaled to [-1, 1], as in the context rows).
    :param latent_dim: size of ``z``.
    :param net_arch: hidden layers.
    :param activation_fn: activation between layers.
    """

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        latent_dim: int,
        net_arch: list[int] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
    ) -> None:
        super().__init__()
        self.obs_dim, self.action_dim, self.latent_dim = int(obs_dim), int(action_dim), int(latent_dim)
        self.net_arch = [64, 64] if net_arch is None else list(net_arch)
        self.net = nn.Sequential(
            *create_mlp(2 * self.obs_dim + self.action_dim + self.latent_dim, 1, self.net_arch, activation_fn)
        )

    def forward(self, obs: th.Tensor, actions: th.Tensor, next_obs: th.Tensor, z: th.Tensor) -> th.Tensor:
        """The logit of the sparse reward of each transition ``[...]`` (``z`` broadcast over the rows)."""
        z = z.expand(*next_obs.shape[:-1], self.latent_dim)
        return self.net(th.cat([obs, actions, next_obs, z], dim=-1)).squeeze(-1)

    def rows_logits(self, rows: th.Tensor, latents: th.Tensor) -> th.Tensor:
        """The logits ``[N, T]`` of the sparse reward of context rows ``rows [T, 2|o| + |a| + 1]`` ``(o, a, r_sparse,
        o')`` under each of ``latents [N, |z|]``."""
        od, ad = self.obs_dim, self.action_dim
        obs, actions, next_obs = rows[:, :od], rows[:, od : od + ad], rows[:, od + ad + 1 :]
        n, t = latents.shape[0], rows.shape[0]

        def tiled(x: th.Tensor) -> th.Tensor:
            return x.unsqueeze(0).expand(n, t, x.shape[-1])

        return self(tiled(obs), tiled(actions), tiled(next_obs), latents.unsqueeze(1))

    def rows_log_likelihood(self, rows: th.Tensor, latents: th.Tensor) -> th.Tensor:
        """``sum_t log p_psi(r_t | o_t, a_t, o'_t, z_i)`` for each latent: ``rows [T, 2|o| + |a| + 1]`` context rows
        ``(o, a, r_sparse, o')``, ``latents [N, |z|]``; returns ``[N]``, each probability kept off 0 and 1
        (:data:`PROB_FLOOR`)."""
        rewards = rows[:, self.obs_dim + self.action_dim] > 0
        p = th.sigmoid(self.rows_logits(rows, latents)).clamp(PROB_FLOOR, 1.0 - PROB_FLOOR)
        return th.where(rewards, p.log(), (1.0 - p).log()).sum(dim=1)

    def loss(self, obs: th.Tensor, actions: th.Tensor, next_obs: th.Tensor, z: th.Tensor, rewards: th.Tensor) -> th.Tensor:
        """The binary cross-entropy of the predicted sparse rewards against ``rewards`` (> 0: rewarded), mean over
        rows."""
        logits = self(obs, actions, next_obs, z)
        return F.binary_cross_entropy_with_logits(logits, (rewards.reshape(logits.shape) > 0).to(logits.dtype))
