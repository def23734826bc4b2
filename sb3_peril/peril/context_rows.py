"""Which rows a context keeps: the rules shared by the contexts of training (:class:`TaskBuffers`), collection,
meta-test (:meth:`PERILPolicy.cap_context`) and online use (:meth:`PERILPolicy.observe`), so that the encoder reads
alike in all of them.

The agent's own rows join a context in the order they are observed while it holds fewer than ``max_context_size``
rows; after that only a rewarded row joins (:func:`joins_context`). The rule needs nothing but the context's row count,
so the pooled statistics that ``predict`` carries follow it step by step, and a success is never lost.

A context's demonstration rows fit in ``max_demo_rows`` (the policy's; PERIL leaves ``context_batch_size`` rows of the
``max_context_size`` to the agent's own, and the demonstrations at least half of them: 192 of 256 at the cpu budget,
where three 60-step demonstrations hold 180). When they do not, as with three 500-step Meta-World demonstrations,
they are thinned to evenly spaced rows: every ``s``-th row counted back from the last one, ``s`` the smallest stride
that fits, so that each demonstration keeps rows along its whole path and the context keeps the last row of the last
demonstration. Where they fit (every family of the package at its budget), nothing changes. ``L_bc`` still clones
every row of its demonstrations.
"""

from __future__ import annotations

import numpy as np
import torch as th


def thinned_rows(n_rows: int, budget: int, device: th.device | str = "cpu") -> th.Tensor:
    """Indices of the rows kept of ``n_rows`` demonstration rows (in their order): all of them when they fit in
    ``budget``, else every ``stride``-th one counted back from the last."""
    index = th.arange(n_rows, device=device)
    stride = max(-(-n_rows // budget), 1)  # ceil(n_rows / budget)
    return index[(n_rows - 1 - index) % stride == 0]


def joins_context(rows_held: th.Tensor, rewarded: th.Tensor, max_context_size: int) -> th.Tensor:
    """Whether each of the agent's own rows joins its context: ``rows_held`` the rows the context holds when it comes,
    ``rewarded`` whether its sparse reward is positive."""
    return (rows_held < max_context_size) | rewarded


def thinned_mask(mask: np.ndarray, budget: int) -> np.ndarray:
    """:func:`thinned_rows` for each row of a padded batch: ``mask`` ``[..., n]`` marks each context's real
    demonstration rows; the result marks those kept (at most ``budget`` per context)."""
    count = mask.sum(-1, keepdims=True)
    if np.all(count <= budget):
        return mask
    stride = np.maximum(-(-count // budget), 1)
    back = count - np.cumsum(mask, axis=-1)  # real rows after this one
    return mask & (back % stride == 0)
