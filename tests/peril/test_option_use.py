"""Every option of PERIL is used: each is set, by a shipped preset, a family's options or a hyperparameter file, to a
value that some preset does not have, and there are at most :data:`MAX_OPTIONS` of them. An option that nothing sets
apart any more fails here: delete it, with its code path and its tests, or name the user that sets it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from sb3_peril.peril.options import OPTION_NAMES
from sb3_peril.peril.presets import FAMILY_OPTIONS, PRESETS

REPO = Path(__file__).resolve().parents[2]
#: the most options PERIL may have
MAX_OPTIONS = 20

#: option -> its user: ``preset:<variant>``, ``family:<task family>`` (:data:`FAMILY_OPTIONS`) or ``file:<path>`` (a
#: hyperparameter file of the repository)
OPTION_USE: dict[str, str] = {
    "use_demo_context": "preset:pearl",
    "w_kl": "preset:peril",
    "w_bc": "preset:peril",
    "w_mi": "preset:peril_paper",
    "w_aux": "preset:peril_a",
    "w_reward": "family:Reach2D",
    "demo_augmentation": "preset:peril",
    "pretraining_steps": "preset:peril",
    "task_inference": "preset:peril",
    "adaptation_belief": "family:Reach2D",
    "adaptation_actions": "file:hyperparams/metaworld/peril.yml",
    "critic_warmup_updates": "family:Peg2D",
    "encoder_type": "family:Peg2D",
    "condition_share": "family:Peg2D",
    "w_infer": "family:Peg2D",
}


def _values_in(node: Any, option: str) -> list[Any]:
    """Every value a parsed YAML document gives ``option``, at any depth."""
    if isinstance(node, dict):
        found = [node[option]] if option in node else []
        return found + [value for child in node.values() for value in _values_in(child, option)]
    if isinstance(node, list):
        return [value for child in node for value in _values_in(child, option)]
    return []


def values_set_by(user: str, option: str) -> list[Any]:
    """The values ``user`` (an entry of :data:`OPTION_USE`) sets ``option`` to; empty where it does not set it."""
    kind, name = user.split(":", 1)
    if kind == "preset":
        return [PRESETS[name][option]]
    if kind == "family":
        return [FAMILY_OPTIONS[name][option]] if option in FAMILY_OPTIONS.get(name, {}) else []
    if kind == "file":
        return _values_in(yaml.safe_load((REPO / name).read_text()), option)
    raise ValueError(f"unknown kind of user {user!r}")


def test_every_option_has_a_user_and_every_user_an_option() -> None:
    assert set(OPTION_USE) == set(OPTION_NAMES)


def test_there_are_at_most_twenty_options() -> None:
    assert len(OPTION_NAMES) <= MAX_OPTIONS


@pytest.mark.parametrize("option", sorted(OPTION_USE))
def test_each_user_sets_its_option_to_a_value_some_preset_has_not(option: str) -> None:
    values = values_set_by(OPTION_USE[option], option)
    assert values, f"{OPTION_USE[option]} does not set {option}"
    presets = {variant: preset[option] for variant, preset in PRESETS.items()}
    assert any(value != other for value in values for other in presets.values()), (
        f"{OPTION_USE[option]} sets {option} to {values}, which every preset has: the option is not used"
    )
