"""The variants of the paper as presets of one algorithm: each is only a set of flags and weights.

============  ===========  =====  =====  =====  ============  ============  ================
variant       demo context  w_bc   w_mi   w_aux  augmentation  pre-training  paper
============  ===========  =====  =====  =====  ============  ============  ================
``peril``     yes           0.5    0.2    0.0    yes           1000          PERIL
``peril_a``   yes           0.5    0.2    4.0    yes           1000          PERIL-A
``metail``    yes           0.0    0.0    0.0    no            0             MetaIL
``pearl``     no            0.0    0.0    0.0    no            0             PEARL (sparse context)
============  ===========  =====  =====  =====  ============  ============  ================

All share ``w_kl = 0.1``. "demo context" means the context starts from the task's demonstrations (at collection,
in training and at meta-test); without it (PEARL) the prior context is empty and no demonstration is used anywhere.
Any value given explicitly to :class:`~sb3_peril.PERIL` overrides its preset.
"""

from __future__ import annotations

from typing import Any


#: the presets, by variant name
def _preset(**flags: Any) -> dict[str, Any]:
    return flags


PRESETS: dict[str, dict[str, Any]] = {
    "peril": _preset(
        use_demo_context=True, w_kl=0.1, w_bc=0.5, w_mi=0.2, w_aux=0.0, demo_augmentation=True, pretraining_steps=1000
    ),
    "peril_a": _preset(
        use_demo_context=True, w_kl=0.1, w_bc=0.5, w_mi=0.2, w_aux=4.0, demo_augmentation=True, pretraining_steps=1000
    ),
    "metail": _preset(
        use_demo_context=True, w_kl=0.1, w_bc=0.0, w_mi=0.0, w_aux=0.0, demo_augmentation=False, pretraining_steps=0
    ),
    "pearl": _preset(
        use_demo_context=False, w_kl=0.1, w_bc=0.0, w_mi=0.0, w_aux=0.0, demo_augmentation=False, pretraining_steps=0
    ),
}

#: variant names
VARIANTS = tuple(PRESETS)


def get_preset(variant: str) -> dict[str, Any]:
    """The flags and weights of ``variant`` (a copy).

    :raises ValueError: for an unknown variant, listing the accepted ones.
    """
    if not isinstance(variant, str) or variant.lower() not in PRESETS:
        raise ValueError(f"variant must be one of {', '.join(VARIANTS)}, got {variant!r}")
    return dict(PRESETS[variant.lower()])
