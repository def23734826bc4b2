"""The task encoder ``q_phi(z|c)``: per-transition Gaussian factors combined as a product of Gaussians.

Each context transition ``c_n = (o, a, r_sparse, o')`` is mapped by an MLP to ``d`` features and then by a second
MLP to the mean and variance of a Gaussian factor ``psi_phi(z|c_n)``. The posterior is their product
(PEARL, Rakelly et al. 2019)::

    sigma^2 = 1 / sum_n(1 / sigma_n^2),    mu = sigma^2 * sum_n(mu_n / sigma_n^2)

An empty context gives the prior N(0, I). Contexts are padded tensors ``[tasks, n, transition_dim]`` with a boolean
mask ``[tasks, n]`` so that many tasks are encoded in one forward pass.

The per-transition MLPs are most of a PERIL step's arithmetic (every context row of every task goes through them).
With ``precision="bfloat16"`` their matrix products run in bfloat16 under ``torch.autocast`` (inputs standardised in
float32 first, the factors' mean and variance and the product of Gaussians in float32); ``"auto"`` picks it where
the hardware multiplies bfloat16 natively (CPUs with AMX or AVX512-BF16, CUDA GPUs with bfloat16 support) and float32
elsewhere, where bfloat16 would be slower.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import torch as th
from stable_baselines3.common.torch_layers import create_mlp
from torch import nn
from torch.nn import functional as F

from sb3_peril.peril.presets import check_choice

#: lower bound of each factor's variance (softplus output clamped, as in PEARL)
MIN_VARIANCE = 1e-7

#: accepted values of ``precision``
PRECISIONS = ("auto", "float32", "bfloat16")


@functools.cache
def native_bfloat16(device_type: str) -> bool:
    """Whether the hardware of ``device_type`` ("cpu", "cuda") multiplies bfloat16 matrices natively."""
    if device_type == "cuda":
        return bool(th.cuda.is_available() and th.cuda.is_bf16_supported())
    if device_type == "cpu":
        checks = ("_is_amx_tile_supported", "_is_avx512_bf16_supported")
        return any(bool(getattr(th.cpu, name, lambda: False)()) for name in checks)
    return False


def check_precision(precision: Any, name: str = "precision") -> str:
    """``precision`` if it is one of :data:`PRECISIONS`, else a ``ValueError`` naming ``name`` and the accepted values."""
    return check_choice(name, precision, PRECISIONS)


def autocast_dtype(precision: str, device: th.device) -> th.dtype | None:
    """The autocast dtype of the encoder's MLPs on ``device`` (``None``: float32, no autocast)."""
    if precision == "float32" or device.type not in ("cpu", "cuda"):
        return None
    if precision == "auto" and not native_bfloat16(device.type):
        return None
    return th.bfloat16


class ContextEncoder(nn.Module):
    """Context encoder ``q_phi(z|c)`` (paper section 3.2 and A.4).

    :param obs_dim: size of an observation.
    :param action_dim: size of an action.
    :param latent_dim: size ``|z|`` of the latent task belief.
    :param feature_dim: size ``d`` of the per-transition features.
    :param transition_arch: hidden layers of the per-transition MLP ``[|o,a,r,o'|, *arch, d]``.
    :param factor_arch: hidden layers of the factor MLP ``[d, *arch, 2|z|]``.
    :param activation_fn: activation between layers.
    :param precision: ``"float32"``, ``"bfloat16"`` (the MLPs' matrix products under autocast) or ``"auto"``
        (bfloat16 where the hardware has it natively, see the module docstring).
    """

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        latent_dim: int = 8,
        feature_dim: int = 64,
        transition_arch: list[int] | None = None,
        factor_arch: list[int] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        precision: str = "float32",
    ) -> None:
        super().__init__()
        self.precision = check_precision(precision)
        for name, value in (("obs_dim", obs_dim), ("action_dim", action_dim), ("latent_dim", latent_dim)):
            if int(value) != value or value < 1:
                raise ValueError(f"ContextEncoder: {name} must be a positive integer, got {value!r}")
        self.obs_dim = int(obs_dim)
        self.action_dim = int(action_dim)
        self.latent_dim = int(latent_dim)
        self.feature_dim = int(feature_dim)
        self.transition_arch = [256, 256] if transition_arch is None else list(transition_arch)
        self.factor_arch = [64, 64] if factor_arch is None else list(factor_arch)
        #: width of one context transition (o, a, r_sparse, o')
        self.transition_dim = 2 * self.obs_dim + self.action_dim + 1
        # [|o,a,r,o'|, 256, 256, d]: per-transition features (the last layer is followed by the activation too)
        self.transition_net = nn.Sequential(
            *create_mlp(self.transition_dim, self.feature_dim, self.transition_arch, activation_fn), activation_fn()
        )
        # [d, 64, 64, 2|z|]: mean and (pre-softplus) variance of one Gaussian factor
        self.factor_net = nn.Sequential(*create_mlp(self.feature_dim, 2 * self.latent_dim, self.factor_arch, activation_fn))
        # per-feature standardisation of the transitions, fitted once on data (see fit_normalization)
        self.input_shift: th.Tensor
        self.input_scale: th.Tensor
        self.register_buffer("input_shift", th.zeros(self.transition_dim))
        self.register_buffer("input_scale", th.ones(self.transition_dim))

    def _load_from_state_dict(self, state_dict: dict, prefix: str, *args: Any, **kwargs: Any) -> None:  # type: ignore[override]
        # models saved before the standardisation existed load with the identity (shift 0, scale 1)
        for name in ("input_shift", "input_scale"):
            state_dict.setdefault(prefix + name, getattr(self, name).detach().clone())
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)

    def fit_normalization(self, rows: th.Tensor, min_scale: float = 1e-2) -> None:
        """Standardise each transition feature by the mean and std of ``rows`` (``[n, transition_dim]``).

        The task's goal moves the transitions by little in raw units (in the 2D families a goal spreads over a
        few percent of the normalised observation range), which a ReLU network resolves poorly; standardised inputs
        let the encoder tell tasks apart to the precision an insertion needs. ``min_scale`` keeps constant features
        finite.
        """
        self.check_context(rows, "rows")
        rows = rows.reshape(-1, self.transition_dim).to(self.input_shift)
        self.input_shift.copy_(rows.mean(0))
        self.input_scale.copy_(rows.std(0).clamp_min(min_scale))

    # ------------------------------------------------------------------ factors
    def check_context(self, context: th.Tensor, name: str = "context") -> None:
        """Raise a ``ValueError`` naming ``name`` unless its last dimension is the transition width."""
        if context.shape[-1] != self.transition_dim:
            raise ValueError(
                f"{name} must have transitions of width |o|+|a|+1+|o'| = {self.transition_dim} in its last dimension, "
                f"got shape {tuple(context.shape)}"
            )

    def factors(self, context: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Mean and variance of the Gaussian factor of every transition of ``context`` (``[..., transition_dim]``)."""
        self.check_context(context)
        inputs = (context - self.input_shift) / self.input_scale
        dtype = autocast_dtype(self.precision, inputs.device)
        if dtype is None:
            params = self.factor_net(self.transition_net(inputs))
        else:
            with th.autocast(inputs.device.type, dtype=dtype):
                params = self.factor_net(self.transition_net(inputs))
            params = params.float()
        mu, var_raw = params.split(self.latent_dim, dim=-1)
        return mu, F.softplus(var_raw).clamp_min(MIN_VARIANCE)

    def masked_factors(self, context: th.Tensor, mask: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """As :meth:`factors`, computed for the real rows of a padded context only (``mask`` true), ``N(0, 1)`` on the
        padding (which ``natural_params`` with the same mask leaves out): the encoder's cost follows the number of
        real transitions, not the padded size."""
        real = mask.reshape(-1) > 0
        flat = context.reshape(-1, context.shape[-1])
        mu_real, var_real = self.factors(flat[real])
        mu = flat.new_zeros((flat.shape[0], self.latent_dim)).index_put((real,), mu_real)
        var = flat.new_ones((flat.shape[0], self.latent_dim)).index_put((real,), var_real)
        return mu.reshape(*context.shape[:-1], self.latent_dim), var.reshape(*context.shape[:-1], self.latent_dim)

    @staticmethod
    def natural_params(mu: th.Tensor, var: th.Tensor, mask: th.Tensor | None = None) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """Sums over the factor axis (-2) of ``1/var`` and ``mu/var``, and the number of factors.

        Additive, so a posterior can be updated one transition at a time (see :meth:`combine`).
        """
        precision = 1.0 / var
        if mask is not None:
            precision = precision * mask.unsqueeze(-1).to(precision.dtype)
            count = mask.to(precision.dtype).sum(-1, keepdim=True)
        else:
            count = th.full((*mu.shape[:-2], 1), float(mu.shape[-2]), dtype=mu.dtype, device=mu.device)
        return precision.sum(-2), (precision * mu).sum(-2), count

    @staticmethod
    def combine(precision_sum: th.Tensor, precision_mu_sum: th.Tensor, count: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Product of Gaussians from natural parameters; the prior N(0, I) where ``count == 0``."""
        empty = count <= 0
        safe_precision = th.where(empty, th.ones_like(precision_sum), precision_sum)
        var = 1.0 / safe_precision
        mu = th.where(empty, th.zeros_like(precision_mu_sum), var * precision_mu_sum)
        return mu, var

    # ---------------------------------------------------------------- posterior
    def forward(self, context: th.Tensor, mask: th.Tensor | None = None) -> tuple[th.Tensor, th.Tensor]:
        """Posterior mean and variance ``[..., |z|]`` of a padded context ``[..., n, transition_dim]``.

        :param context: transitions ``(o, a, r_sparse, o')``; ``n`` may be 0 (the prior).
        :param mask: ``[..., n]`` booleans, ``True`` for real transitions (all real if ``None``).
        """
        self.check_context(context)
        if context.shape[-2] == 0:
            shape = (*context.shape[:-2], self.latent_dim)
            return context.new_zeros(shape), context.new_ones(shape)
        mu_n, var_n = self.factors(context)
        return self.combine(*self.natural_params(mu_n, var_n, mask))

    # ------------------------------------------------------ distribution helpers
    @staticmethod
    def sample(mu: th.Tensor, var: th.Tensor) -> th.Tensor:
        """Reparameterised sample ``z = mu + sigma * eps``."""
        return mu + var.sqrt() * th.randn_like(mu)

    @staticmethod
    def kl_to_prior(mu: th.Tensor, var: th.Tensor) -> th.Tensor:
        """``KL(N(mu, var) || N(0, I))`` summed over the latent dimensions."""
        return 0.5 * (var + mu.pow(2) - 1.0 - var.log()).sum(-1)

    @staticmethod
    def log_prob(z: th.Tensor, mu: th.Tensor, var: th.Tensor) -> th.Tensor:
        """Log-density of ``z`` under the diagonal Gaussian ``N(mu, var)``, summed over the latent dimensions."""
        return (-0.5 * ((z - mu).pow(2) / var + var.log() + math.log(2.0 * math.pi))).sum(-1)
