"""PERIL's options: a variant's preset with the explicitly given values over it, and the checks of every setting.

Each check raises a ``ValueError`` naming the argument and what it accepts, before anything is built.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from sb3_peril.peril.presets import BC_LOSSES, LATENT_SCHEDULES, PRESETS, TRAINING_CONTEXTS, check_choice, get_preset

#: the options a preset sets (each also an argument of :class:`~sb3_peril.PERIL`, ``None`` there meaning "the preset's")
OPTION_NAMES = tuple(PRESETS["peril"])


def resolve_options(variant: str, given: Mapping[str, Any]) -> dict[str, Any]:
    """The options of ``variant``'s preset, with each value of ``given`` that is not ``None`` over it, typed and checked.

    :param variant: a preset name (:data:`~sb3_peril.peril.presets.VARIANTS`).
    :param given: explicit values by option name (``None``: the preset's).
    :raises ValueError: for an unknown variant or option, or a value out of range.
    """
    preset = get_preset(variant)
    unknown = sorted(set(given) - set(preset))
    if unknown:
        raise ValueError(f"unknown PERIL options {unknown}; the options are {', '.join(OPTION_NAMES)}")
    merged = {**preset, **{name: value for name, value in given.items() if value is not None}}
    options: dict[str, Any] = {
        name: bool(merged[name]) for name in ("use_demo_context", "demo_augmentation", "bc_to_encoder", "normalize_context")
    }
    options.update({name: float(merged[name]) for name in ("w_kl", "w_bc", "w_mi", "w_aux")})
    options.update({name: int(merged[name]) for name in ("pretraining_steps", "n_heldout_demos")})
    options["bc_loss"] = check_choice("bc_loss", merged["bc_loss"], BC_LOSSES)
    options["training_context"] = check_choice("training_context", merged["training_context"], TRAINING_CONTEXTS)
    options["latent_schedule"] = check_choice("latent_schedule", merged["latent_schedule"], LATENT_SCHEDULES)
    options["critic_encoder_weight"] = float(merged["critic_encoder_weight"])
    if not 0.0 <= options["critic_encoder_weight"] < math.inf:
        raise ValueError(f"critic_encoder_weight must be a finite number >= 0, got {merged['critic_encoder_weight']!r}")
    for name in ("actor_q_scale", "pretraining_learning_rate"):
        value = merged[name]
        if value is not None and not (isinstance(value, (int, float)) and 0 < value < math.inf):
            raise ValueError(f"{name} must be a positive number or None, got {value!r}")
        options[name] = None if value is None else float(value)
    for name in ("w_kl", "w_bc", "w_mi", "w_aux"):
        if not math.isfinite(options[name]) or options[name] < 0:
            raise ValueError(f"{name} must be a finite non-negative number, got {options[name]!r}")
    if not options["use_demo_context"] and (options["w_bc"] > 0 or options["w_mi"] > 0 or options["demo_augmentation"]):
        raise ValueError("use_demo_context=False (no demonstrations) cannot be combined with w_bc, w_mi or demo_augmentation")
    return options


def check_counts(positive: Mapping[str, Any], non_negative: Mapping[str, Any]) -> None:
    """Check that each value of ``positive`` is an integer >= 1 and each of ``non_negative`` an integer >= 0.

    :raises ValueError: naming the first argument that is not.
    """
    for bound, values in ((1, positive), (0, non_negative)):
        for name, value in values.items():
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < bound:
                kind = "a positive integer" if bound else "a non-negative integer"
                raise ValueError(f"{name} must be {kind}, got {value!r}")
