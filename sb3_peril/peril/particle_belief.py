"""A particle belief over the task latent for meta-test adaptation (ours; the paper samples ``z ~ q(z|c)`` once per
rollout, Algorithm 3).

The candidates are latents the encoder gives tasks: the posterior mean of the demonstrations shown, and a bank made
from the training tasks' demonstrations (each task's posterior mean, and points between each and its nearest
neighbours, so that the bank covers the places between training tasks). Their prior log-weight falls with the
squared distance to the shown demonstrations' mean, in units of :data:`PRIOR_WIDTH` times the bank's typical spacing
(the median distance of a training task to its nearest neighbour): the demonstrations say roughly where the task is.
Every observed row ``(o, a, r_sparse, o')`` then adds ``log p_psi(r | o, a, o', z_i)`` of the reward decoder
(:class:`~sb3_peril.peril.reward_decoder.RewardDecoder`) to each candidate, and the policy acts on one candidate
until another is more likely by :data:`SWITCH_MARGIN` (it starts on the demonstrations' mean, and a decoder's small
errors on the way to a goal do not make it dither between neighbours). A rollout that reaches the place a
candidate's goal would be and gets no reward rules that candidate out within a step or two, so the policy moves on
to the next most likely place while the episode goes on: a search that spirals out from where the demonstrations
point, which a product of Gaussian factors cannot make. From the first rewarded row on, the belief keeps the
candidate that was most likely after it (the task is found: the rows that follow, some just outside the goal as the
policy hovers, no longer move it, and are no longer weighed).
"""

from __future__ import annotations

import numpy as np
import torch as th

from sb3_peril.peril.presets import ADAPTATION_BELIEFS
from sb3_peril.peril.reward_decoder import RewardDecoder

#: how many nearest neighbours of each training task's latent the bank adds points towards, and at which fractions
BANK_NEIGHBOURS, BANK_FRACTIONS = 4, (1.0 / 3.0, 2.0 / 3.0)
#: the prior's width in bank spacings, chosen on Reach2D's validation tasks under the altered condition, where both
#: narrower and wider priors found fewer of the moved goals
PRIOR_WIDTH = 2.0
#: how much more likely (log-weight, nats) another candidate must be before the policy leaves the one it acts on
SWITCH_MARGIN = 3.0
#: the beliefs meta-test adaptation can hold (the option ``adaptation_belief`` of :class:`~sb3_peril.PERIL`)
BELIEFS = ADAPTATION_BELIEFS


def latent_bank(task_latents: th.Tensor) -> tuple[th.Tensor, float]:
    """The candidate latents made from the training tasks' latents ``[M, |z|]``: the latents themselves and, for each,
    the points at :data:`BANK_FRACTIONS` of the way to each of its :data:`BANK_NEIGHBOURS` nearest neighbours; and the
    bank's spacing, the median distance of a latent to its nearest neighbour.

    :raises ValueError: with fewer than 2 latents (no spacing to measure).
    """
    m = task_latents.shape[0]
    if m < 2:
        raise ValueError(f"a latent bank needs the latents of at least 2 training tasks, got {m}")
    distances = th.cdist(task_latents, task_latents)
    distances.fill_diagonal_(float("inf"))
    k = min(BANK_NEIGHBOURS, m - 1)
    nearest = distances.topk(k, dim=1, largest=False)
    spacing = float(nearest.values[:, 0].median())
    neighbours = task_latents[nearest.indices]  # [M, k, |z|]
    between = [task_latents.unsqueeze(1) + f * (neighbours - task_latents.unsqueeze(1)) for f in BANK_FRACTIONS]
    bank = th.cat([task_latents, *(b.reshape(-1, task_latents.shape[1]) for b in between)])
    return bank, max(spacing, 1e-6)


class ParticleBelief:
    """Candidate latents ``[N, |z|]`` (the shown demonstrations' posterior mean first, then the bank) with their
    log-weights.

    :param mean: the posterior mean of the shown demonstrations ``[|z|]``.
    :param bank: candidate latents ``[M, |z|]`` (:func:`latent_bank`).
    :param spacing: the bank's spacing (the prior's width is :data:`PRIOR_WIDTH` of them).
    :param decoder: the reward decoder that weighs the candidates.
    """

    def __init__(self, mean: th.Tensor, bank: th.Tensor, spacing: float, decoder: RewardDecoder) -> None:
        self.latents = th.cat([mean.unsqueeze(0), bank.to(mean.device, mean.dtype)])
        self.log_weights = -0.5 * ((self.latents - mean).pow(2).sum(-1) / (PRIOR_WIDTH * float(spacing)) ** 2)
        self.decoder = decoder
        #: the candidate kept from the first rewarded row on (``None`` before it)
        self.found: th.Tensor | None = None
        #: the index of the candidate the policy acts on
        self.current = 0

    def observe(self, rows: th.Tensor) -> None:
        """Add the log-likelihood of the context rows ``rows [T, width]`` under each candidate; at the first rewarded
        row, keep the most likely candidate from then on. The weights stop there too: nothing the belief does reads
        them once the task is found, and the decoder's pass over every candidate at every later step of the trial
        would cost most of its adaptation time."""
        if self.found is not None:
            return
        with th.no_grad():
            self.log_weights = self.log_weights + self.decoder.rows_log_likelihood(rows, self.latents)
        best = int(th.argmax(self.log_weights))
        if self.log_weights[best] > self.log_weights[self.current] + SWITCH_MARGIN:
            self.current = best
        if self.found is None and bool((rows[:, self.decoder.obs_dim + self.decoder.action_dim] > 0).any()):
            self.found = self.latents[best]

    def most_likely(self) -> th.Tensor:
        """The candidate the policy acts on ``[|z|]``: the demonstrations' mean until another is more likely by
        :data:`SWITCH_MARGIN`, then the most likely at each such switch, and from the first rewarded row on the most
        likely after it."""
        return self.found if self.found is not None else self.latents[self.current]

    def probabilities(self) -> np.ndarray:
        """The normalised weights ``[N]``."""
        return th.softmax(self.log_weights, dim=0).cpu().numpy()


def check_belief(belief: str) -> str:
    """``belief`` if it is one of :data:`BELIEFS`, else a ``ValueError`` naming the accepted values."""
    if belief not in BELIEFS:
        raise ValueError(f"belief must be one of {', '.join(repr(b) for b in BELIEFS)}, got {belief!r}")
    return belief
