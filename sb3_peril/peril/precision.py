"""Arithmetic of PERIL's networks: float32, or bfloat16 matrix products under ``torch.autocast``.

Most of a PERIL step's time goes to the matrix products of its MLPs: the context encoder's per-transition network
(every context row of every task goes through it) and the actor's and critics' hidden layers. With
``precision="bfloat16"`` these run in bfloat16 under ``torch.autocast`` while the parameters, the optimiser's state
and everything read as a number (the Gaussian factors and the posterior, the critics' Q-values, the actor's mean and
log-std, every loss) stay float32. ``"auto"`` picks bfloat16 where the hardware multiplies it natively (CPUs with AMX
or AVX512-BF16, CUDA GPUs with bfloat16 support) and float32 elsewhere, where bfloat16 would be slower.

:class:`MixedPrecisionMLP` is an ``nn.Sequential`` that runs its layers so: its parameters and their names are those
of the plain ``nn.Sequential`` of the same layers, so a state dict moves between the two.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any

import torch as th
from torch import nn

from sb3_peril.peril.presets import check_choice

#: accepted values of a ``precision``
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
    """The autocast dtype of ``precision`` on ``device`` (``None``: float32, no autocast)."""
    if precision == "float32" or device.type not in ("cpu", "cuda"):
        return None
    if precision == "auto" and not native_bfloat16(device.type):
        return None
    return th.bfloat16


class MixedPrecisionMLP(nn.Sequential):
    """``nn.Sequential(*layers)`` whose layers run under autocast at ``precision`` (:func:`autocast_dtype`), all but
    the last ``n_float32``, which run in float32 on the float32 cast of the others' output; float32 out.

    :param layers: the layers, in order.
    :param precision: ``"float32"`` (a plain ``nn.Sequential``), ``"bfloat16"`` or ``"auto"``.
    :param n_float32: how many of the last layers stay float32 (e.g. 1 for a critic's output layer, whose Q-value
        must resolve more than bfloat16's 8 bits).
    """

    def __init__(self, layers: Sequence[nn.Module], precision: str, n_float32: int = 0) -> None:
        super().__init__(*layers)
        self.precision = check_precision(precision)
        if not 0 <= int(n_float32) <= len(layers):
            raise ValueError(f"n_float32 must be between 0 and the number of layers ({len(layers)}), got {n_float32!r}")
        self.n_float32 = int(n_float32)

    def forward(self, x: th.Tensor) -> th.Tensor:
        dtype = autocast_dtype(self.precision, x.device)
        if dtype is None:
            return super().forward(x)
        layers = list(self)
        split = len(layers) - self.n_float32
        with th.autocast(x.device.type, dtype=dtype):
            for layer in layers[:split]:
                x = layer(x)
        x = x.float()
        for layer in layers[split:]:
            x = layer(x)
        return x
