"""The task encoders ``q_phi(z|c)``: per-transition Gaussian factors combined as a product of Gaussians (the paper's),
or pooled evidence read by a network that tells the demonstrations from the agent's own rows.

Each context transition ``c_n = (o, a, r_sparse, o')`` is mapped by an MLP to ``d`` features and then by a second
MLP to the mean and variance of a Gaussian factor ``psi_phi(z|c_n)``. The posterior is their product
(PEARL, Rakelly et al. 2019)::

    sigma^2 = 1 / sum_n(1 / sigma_n^2),    mu = sigma^2 * sum_n(mu_n / sigma_n^2)

An empty context gives the prior N(0, I). Contexts are padded tensors ``[tasks, n, transition_dim]`` with a boolean
mask ``[tasks, n]`` so that many tasks are encoded in one forward pass.

A product of Gaussians can only shrink its variance as rows arrive, and a factor cannot say "not here": a failed
rollout of the agent adds precision where it went. :class:`PooledContextEncoder` (``encoder_type="pooled"``) keeps
the per-transition network but pools its features in four sums, the demonstrations' rows, their rewarded rows, the
agent's own rows and their rewarded rows, and maps the four means (and the counts) to the posterior with a network:
it can follow a rewarded row of its own against the demonstrations, or widen and move the belief after a failure.

Both encoders share one interface, additive like the paper's natural parameters, so that a posterior is updated one
transition at a time (collection, ``predict`` / ``observe``): :meth:`ContextEncoder.row_statistics` per row (with
``own``, which rows are the agent's), summed over rows (:meth:`ContextEncoder.pool`), then
:meth:`ContextEncoder.posterior_from`.

The per-transition MLPs are most of a PERIL step's arithmetic (every context row of every task goes through them).
With ``precision="bfloat16"`` their matrix products run in bfloat16 under ``torch.autocast`` (inputs standardised in
float32 first, the factors' mean and variance and the product of Gaussians in float32); ``"auto"`` picks it where
the hardware multiplies bfloat16 natively (:mod:`sb3_peril.peril.precision`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from typing import Any

import torch as th
from stable_baselines3.common.torch_layers import create_mlp
from torch import nn
from torch.nn import functional as F

from sb3_peril.peril.precision import autocast_dtype, check_precision
from sb3_peril.peril.presets import ENCODER_TYPES, check_choice

#: lower bound of each factor's variance (softplus output clamped, as in PEARL)
MIN_VARIANCE = 1e-7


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
        self.activation_fn = activation_fn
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
        return self._factor_moments(
            self._standardised_through(lambda inputs: self.factor_net(self.transition_net(inputs)), context)
        )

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

    # ------------------------------------------------------- additive statistics
    @property
    def statistics_dim(self) -> int:
        """Width of one row's statistics (here ``1/var, mu/var, 1``)."""
        return 2 * self.latent_dim + 1

    def _standardised_through(self, net: Callable[[th.Tensor], th.Tensor], context: th.Tensor) -> th.Tensor:
        """``net`` on the standardised rows of ``context``, under autocast where ``precision`` says so; float32 out."""
        self.check_context(context)
        return self._at_precision(net, (context - self.input_shift) / self.input_scale)

    def _at_precision(self, net: Callable[[th.Tensor], th.Tensor], inputs: th.Tensor) -> th.Tensor:
        """``net`` on ``inputs``, under autocast where ``precision`` says so; float32 out."""
        dtype = autocast_dtype(self.precision, inputs.device)
        if dtype is None:
            return net(inputs)
        with th.autocast(inputs.device.type, dtype=dtype):
            return net(inputs).float()

    def _factor_moments(self, params: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Mean and variance of Gaussian factors from the factor network's output ``[..., 2|z|]``."""
        mu, var_raw = params.split(self.latent_dim, dim=-1)
        return mu, F.softplus(var_raw).clamp_min(MIN_VARIANCE)

    def _features(self, context: th.Tensor) -> th.Tensor:
        """The per-transition features ``h_n`` of every row of ``context``."""
        return self._standardised_through(self.transition_net, context)

    def row_statistics(self, context: th.Tensor, own: th.Tensor | bool = False) -> th.Tensor:
        """The additive statistics ``[..., n, statistics_dim]`` of every row of ``context``; ``own`` (a bool, or a
        ``[..., n]`` tensor) marks the agent's own rows (the product of Gaussians treats all rows alike)."""
        mu, var = self.factors(context)
        precision = 1.0 / var
        return th.cat([precision, precision * mu, th.ones_like(mu[..., :1])], dim=-1)

    def masked_statistics(self, context: th.Tensor, mask: th.Tensor, own: th.Tensor | bool = False) -> th.Tensor:
        """As :meth:`row_statistics`, computed for the real rows of a padded context only (``mask`` true), zero on the
        padding: the cost follows the number of real transitions, not the padded size."""
        real = mask.reshape(-1) > 0
        flat = context.reshape(-1, context.shape[-1])
        own_flat = own.reshape(-1)[real] if isinstance(own, th.Tensor) else own
        stats_real = self.row_statistics(flat[real], own_flat)
        stats = flat.new_zeros((flat.shape[0], self.statistics_dim)).index_put((real,), stats_real)
        return stats.reshape(*context.shape[:-1], self.statistics_dim)

    def masked_pools(self, context: th.Tensor, own: th.Tensor | bool, masks: Sequence[th.Tensor]) -> list[th.Tensor]:
        """The pooled statistics ``[..., statistics_dim]`` of the rows of ``context`` in each of ``masks``, as
        ``pool(row_statistics(context, own), mask)`` for each, every row that a mask holds encoded once and the rows
        that none holds (the padding) never: one encoder pass serves every posterior of an update."""
        union = functools.reduce(th.logical_or, masks[1:], masks[0])
        stats = self.masked_statistics(context, union, own)
        return [self.pool(stats, mask) for mask in masks]

    @staticmethod
    def pool(statistics: th.Tensor, mask: th.Tensor | None = None) -> th.Tensor:
        """The sum of row statistics over the row axis (-2), of the rows of ``mask`` where given."""
        if mask is not None:
            statistics = statistics * mask.unsqueeze(-1).to(statistics.dtype)
        return statistics.sum(-2)

    def count_of(self, pooled: th.Tensor) -> th.Tensor:
        """The number of rows ``[..., 1]`` behind pooled statistics."""
        return pooled[..., -1:]

    def posterior_from(self, pooled: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Posterior mean and variance from pooled statistics; the prior N(0, I) where they hold no row."""
        zd = self.latent_dim
        return self.combine(pooled[..., :zd], pooled[..., zd : 2 * zd], pooled[..., 2 * zd :])

    def own_row_posterior_from(self, pooled: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """The posterior of pooled statistics as ``L_infer`` trains it: its gradient reaches only the part of the
        encoder that reads the agent's own rows. The product and the pooled encoder read every row with the same
        networks, so here it is :meth:`posterior_from`."""
        return self.posterior_from(pooled)

    # ---------------------------------------------------------------- posterior
    def forward(
        self, context: th.Tensor, mask: th.Tensor | None = None, own: th.Tensor | bool = False
    ) -> tuple[th.Tensor, th.Tensor]:
        """Posterior mean and variance ``[..., |z|]`` of a padded context ``[..., n, transition_dim]``.

        :param context: transitions ``(o, a, r_sparse, o')``; ``n`` may be 0 (the prior).
        :param mask: ``[..., n]`` booleans, ``True`` for real transitions (all real if ``None``).
        :param own: ``[..., n]`` booleans (or one bool), ``True`` for the agent's own transitions, ``False`` for
            demonstrations.
        """
        self.check_context(context)
        if context.shape[-2] == 0:
            shape = (*context.shape[:-2], self.latent_dim)
            return context.new_zeros(shape), context.new_ones(shape)
        if mask is None:
            return self.posterior_from(self.pool(self.row_statistics(context, own)))
        return self.posterior_from(self.masked_pools(context, own, [mask])[0])  # the padding is never encoded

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


class PooledContextEncoder(ContextEncoder):
    """Context encoder of pooled evidence: the per-transition MLP's features ``h_n`` are averaged over four groups of
    rows, the demonstrations', their rewarded rows, the agent's own and their rewarded rows, and a network maps the
    four means and ``log(1 + count)`` of each group to the posterior's mean and variance.

    Unlike a product of Gaussians it can move its belief away from where a failed rollout went, widen it, and follow
    one rewarded row of the agent's own against all the demonstrations. The parameters are those of
    :class:`ContextEncoder`, ``factor_arch`` being the hidden layers of the network on the pooled means.
    """

    #: the row groups pooled: (own, rewarded) of each
    GROUPS = ((False, False), (False, True), (True, False), (True, True))

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        del self.factor_net
        n_groups = len(self.GROUPS)
        # [4 (d + 1), 64, 64, 2|z|]: posterior mean and (pre-softplus) variance from the pooled means and counts
        self.head = nn.Sequential(
            *create_mlp(n_groups * (self.feature_dim + 1), 2 * self.latent_dim, self.factor_arch, self.activation_fn)
        )

    @property
    def statistics_dim(self) -> int:
        """Width of one row's statistics: per group, ``h_n`` and ``1`` when the row is in it, zeros when not."""
        return len(self.GROUPS) * (self.feature_dim + 1)

    def factors(self, context: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        raise TypeError("a PooledContextEncoder has no per-transition factors: use row_statistics / posterior_from")

    def _memberships(self, context: th.Tensor, own: th.Tensor | bool) -> th.Tensor:
        """``[..., n, len(GROUPS)]``: 1 where a row of ``context`` is in a group, else 0 (a row is in two groups: all
        rows of its source, and the rewarded ones if it is rewarded)."""
        own_t = th.as_tensor(own, device=context.device).to(th.float32).expand(context.shape[:-1])
        rewarded = (context[..., self.obs_dim + self.action_dim] > 0).to(th.float32)
        member = [
            (own_t if is_own else 1.0 - own_t) * (rewarded if is_rewarded else 1.0) for is_own, is_rewarded in self.GROUPS
        ]
        return th.stack(member, dim=-1)

    def row_statistics(self, context: th.Tensor, own: th.Tensor | bool = False) -> th.Tensor:
        features = self._features(context)
        member = self._memberships(context, own)
        return th.cat([features.unsqueeze(-2) * member.unsqueeze(-1), member.unsqueeze(-1)], dim=-1).flatten(-2)

    def masked_pools(self, context: th.Tensor, own: th.Tensor | bool, masks: Sequence[th.Tensor]) -> list[th.Tensor]:
        # the features of the real rows once, then per mask and group a weighted sum over the rows (one batched matrix
        # product), never the per-row statistics, four times as wide as the features
        union = functools.reduce(th.logical_or, masks[1:], masks[0])
        real = union.reshape(-1) > 0
        flat = context.reshape(-1, context.shape[-1])
        features = flat.new_zeros((flat.shape[0], self.feature_dim)).index_put((real,), self._features(flat[real]))
        features = features.reshape(*context.shape[:-1], self.feature_dim)
        member = self._memberships(context, own)
        pools = []
        for mask in masks:
            weights = member * mask.unsqueeze(-1).to(member.dtype)  # [..., n, groups]
            sums = weights.transpose(-1, -2) @ features  # [..., groups, d]
            pools.append(th.cat([sums, weights.sum(-2).unsqueeze(-1)], dim=-1).flatten(-2))
        return pools

    def count_of(self, pooled: th.Tensor) -> th.Tensor:
        width = self.feature_dim + 1
        groups = pooled.unflatten(-1, (len(self.GROUPS), width))
        return groups[..., 0, -1:] + groups[..., 2, -1:]  # demonstrations' rows and own rows

    def posterior_from(self, pooled: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        groups = pooled.unflatten(-1, (len(self.GROUPS), self.feature_dim + 1))
        sums, counts = groups[..., :-1], groups[..., -1:]
        means = sums / counts.clamp_min(1.0)
        inputs = th.cat([means.flatten(-2), th.log1p(counts.flatten(-2))], dim=-1)
        mu, var_raw = self.head(inputs).split(self.latent_dim, dim=-1)
        var = F.softplus(var_raw).clamp_min(MIN_VARIANCE)
        empty = self.count_of(pooled) <= 0
        return th.where(empty, th.zeros_like(mu), mu), th.where(empty, th.ones_like(var), var)


class CorrectedProductEncoder(ContextEncoder):
    """The product of Gaussian factors of the demonstrations' rows, corrected by the agent's own rows: a network reads
    the mean per-transition features of the agent's rows and of their rewarded rows, their counts, and the
    demonstrations' posterior, and shifts its mean and scales its variance.

    Without rows of the agent's own it is the paper's product over the demonstrations (so the demonstrations' belief
    keeps the product's precision, which a pooled mean loses); with them it can move the belief away from where a
    failed rollout went, widen it, or follow one rewarded row against every demonstration. The parameters are those
    of :class:`ContextEncoder`; ``factor_arch`` is also the correction network's hidden layers.
    """

    #: the agent's row groups pooled for the correction: all its rows, its rewarded rows
    OWN_GROUPS = (False, True)

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        width = len(self.OWN_GROUPS) * (self.feature_dim + 1) + 2 * self.latent_dim
        # [2 (d + 1) + 2|z|, 64, 64, 2|z|]: the shift of the mean and the log-factor of the variance
        self.correction = nn.Sequential(*create_mlp(width, 2 * self.latent_dim, self.factor_arch, self.activation_fn))
        # zero shift and unit variance scale at the start: the correction begins as the identity, so the agent's first
        # rows leave the demonstrations' product as it is instead of moving it by a random amount
        last = self.correction[-1]
        assert isinstance(last, nn.Linear)
        nn.init.zeros_(last.weight)
        nn.init.zeros_(last.bias)

    @property
    def statistics_dim(self) -> int:
        """Width of one row's statistics: the product's ``1/var, mu/var, 1`` (zeros for the agent's rows), then per own
        group ``h_n`` and ``1`` when the row is in it."""
        return 2 * self.latent_dim + 1 + len(self.OWN_GROUPS) * (self.feature_dim + 1)

    def row_statistics(self, context: th.Tensor, own: th.Tensor | bool = False) -> th.Tensor:
        features = self._features(context)
        mu, var = self._factor_moments(self._at_precision(self.factor_net, features))
        precision = 1.0 / var
        own_t = th.as_tensor(own, device=context.device).to(th.float32).expand(context.shape[:-1]).unsqueeze(-1)
        rewarded = (context[..., self.obs_dim + self.action_dim] > 0).to(th.float32).unsqueeze(-1)
        demo = 1.0 - own_t
        parts = [demo * precision, demo * precision * mu, demo]
        for is_rewarded in self.OWN_GROUPS:
            member = own_t * rewarded if is_rewarded else own_t
            parts += [member * features, member]
        return th.cat(parts, dim=-1)

    def count_of(self, pooled: th.Tensor) -> th.Tensor:
        zd, d = self.latent_dim, self.feature_dim
        return pooled[..., 2 * zd : 2 * zd + 1] + pooled[..., 2 * zd + d + 1 : 2 * zd + d + 2]  # demonstrations + own

    def posterior_from(self, pooled: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        zd, d = self.latent_dim, self.feature_dim
        mu, var = self.combine(pooled[..., :zd], pooled[..., zd : 2 * zd], pooled[..., 2 * zd : 2 * zd + 1])
        groups = pooled[..., 2 * zd + 1 :].unflatten(-1, (len(self.OWN_GROUPS), d + 1))
        sums, counts = groups[..., :-1], groups[..., -1:]
        means = sums / counts.clamp_min(1.0)
        inputs = th.cat([means.flatten(-2), th.log1p(counts.flatten(-2)), mu, var.log()], dim=-1)
        shift, log_scale = self.correction(inputs).split(self.latent_dim, dim=-1)
        has_own = counts[..., 0, :] > 0
        corrected_var = (var * th.exp(log_scale.clamp(-10.0, 10.0))).clamp_min(MIN_VARIANCE)
        return th.where(has_own, mu + shift, mu), th.where(has_own, corrected_var, var)

    def own_row_posterior_from(self, pooled: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """The posterior with its gradient stopped at the pooled statistics: ``L_infer`` trains the correction network
        alone, and never the per-transition networks that the demonstrations' product is made of, so that learning
        to read the agent's own rows cannot cost what the demonstrations already give."""
        return self.posterior_from(pooled.detach())


def make_encoder(encoder_type: str, *args: Any, **kwargs: Any) -> ContextEncoder:
    """The encoder of ``encoder_type`` (:data:`ENCODER_TYPES`) with the constructor arguments of :class:`ContextEncoder`."""
    kind = check_choice("encoder_type", encoder_type, ENCODER_TYPES)
    classes = {"product": ContextEncoder, "pooled": PooledContextEncoder, "corrected": CorrectedProductEncoder}
    return classes[kind](*args, **kwargs)
