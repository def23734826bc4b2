"""The auxiliary belief module ``d_lambda(b|z)`` of PERIL-A (paper section 3.4, Eq. 8).

It maps a latent task belief ``z`` to a Gaussian over the privileged task descriptor ``b`` (the normalised goal).
Its loss trains the context encoder and the module itself, never the actor or the critics.
"""

from __future__ import annotations

import math

import torch as th
from stable_baselines3.common.torch_layers import create_mlp
from torch import nn


class BeliefModule(nn.Module):
    """Auxiliary belief module ``d_lambda(b|z)`` of PERIL-A (Eq. 8): ``[|z|, 32, 16, 2|b|]`` -> mean and log-std.

    :param latent_dim: size of ``z``.
    :param descriptor_dim: size ``|b|`` of the task descriptor.
    :param net_arch: hidden layers.
    :param activation_fn: activation between layers.
    """

    def __init__(
        self,
        latent_dim: int = 8,
        descriptor_dim: int = 2,
        net_arch: list[int] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
    ) -> None:
        super().__init__()
        self.latent_dim = int(latent_dim)
        self.descriptor_dim = int(descriptor_dim)
        self.net_arch = [32, 16] if net_arch is None else list(net_arch)
        self.net = nn.Sequential(*create_mlp(self.latent_dim, 2 * self.descriptor_dim, self.net_arch, activation_fn))

    def forward(self, z: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Mean and log-std (clamped to [-5, 2]) of the belief over the task descriptor."""
        mean, log_std = self.net(z).split(self.descriptor_dim, dim=-1)
        return mean, log_std.clamp(-5.0, 2.0)

    def nll(self, z: th.Tensor, descriptor: th.Tensor) -> th.Tensor:
        """``-log N(b_true; mu_b, sigma_b)`` summed over the descriptor dimensions (Eq. 8, one value per row)."""
        mean, log_std = self(z)
        return (0.5 * ((descriptor - mean) / log_std.exp()).pow(2) + log_std + 0.5 * math.log(2.0 * math.pi)).sum(-1)
