"""The batches :class:`~sb3_peril.peril.task_buffers.TaskBuffers` samples for ``R`` tasks at once, as tensors."""

from __future__ import annotations

from typing import NamedTuple

import torch as th


class ReplaySamples(NamedTuple):
    """A batch of ``R`` tasks x ``batch`` transitions (all ``[R, batch, ...]``)."""

    observations: th.Tensor
    actions: th.Tensor
    next_observations: th.Tensor
    rewards: th.Tensor
    sparse_rewards: th.Tensor
    dones: th.Tensor


class InferenceSamples(NamedTuple):
    """The contexts of a training condition for ``L_infer``: ``context [R, n, width]`` (the demonstrations shown under
    the condition, then the agent's own trajectories), ``mask`` (its real rows), ``own`` (the agent's rows),
    ``tasks [R]`` (which tasks have one) and ``shared [R, n]``: the places where ``context`` holds the very rows of
    the hybrid context (:class:`ContextSamples`, laid out alike: demonstrations, then own rows), whose statistics one
    encoder pass then serves to both."""

    context: th.Tensor
    mask: th.Tensor
    own: th.Tensor
    tasks: th.Tensor
    shared: th.Tensor


class ContextSamples(NamedTuple):
    """Padded contexts of ``R`` tasks: ``context [R, n, width]``, ``mask`` (its real rows), ``demo_mask`` (its
    demonstration rows), the demonstration rows ``L_bc`` clones, ``clone_rows [R, m, width]`` with ``clone_mask``,
    and the contexts of a training condition (``None`` where no task has one)."""

    context: th.Tensor
    mask: th.Tensor
    demo_mask: th.Tensor
    clone_rows: th.Tensor
    clone_mask: th.Tensor
    inference: InferenceSamples | None = None


class TrajectorySamples(NamedTuple):
    """One encoder-buffer trajectory per task, for ``L_info``: ``context [R, H, width]``, ``mask [R, H]``,
    ``latents [R, |z|]`` (the z it was collected with), ``log_probs [R, H]`` (behaviour policy), ``valid [R]``."""

    context: th.Tensor
    mask: th.Tensor
    latents: th.Tensor
    log_probs: th.Tensor
    valid: th.Tensor
