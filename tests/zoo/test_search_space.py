"""The Optuna search space of ``-optimize``: the weights' ranges come from the presets, so every preset's value lies
inside its own range, and the budget files' values inside the fixed ranges."""

from __future__ import annotations

import math
from pathlib import Path

import optuna
import pytest
import yaml

from sb3_peril.peril.presets import PRESETS, VARIANTS, preset_learning_rate
from sb3_peril.zoo import search_space
from sb3_peril.zoo.search_space import WEIGHT_SPREADS, sample_peril_params, weight_ranges

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("variant", VARIANTS)
def test_every_preset_value_lies_inside_its_range(variant: str) -> None:
    ranges = weight_ranges(variant)
    for name in WEIGHT_SPREADS:
        value = PRESETS[variant][name]
        if value > 0:
            low, high = ranges[name]
            assert low < value < high, (variant, name, value, ranges[name])
        else:  # a weight the preset turns off is not searched
            assert name not in ranges
    if variant in ("peril", "peril_a"):
        assert ranges["w_bc"][0] <= 4.0 <= ranges["w_bc"][1]  # the case: [0.1, 2] left out the preset's 4


@pytest.mark.parametrize("variant", VARIANTS)
def test_sampled_weights_stay_inside_the_ranges_around_the_preset(variant: str) -> None:
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=1))
    ranges = weight_ranges(variant)
    for _ in range(20):
        sampled = sample_peril_params(study.ask(), 3, 1, {}, variant=variant)
        assert {name for name in sampled if name in WEIGHT_SPREADS} == set(ranges)
        for name, (low, high) in ranges.items():
            assert low <= sampled[name] <= high


def test_the_ranges_follow_a_changed_preset(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(PRESETS["peril"], "w_bc", 7.0)
    monkeypatch.setitem(PRESETS["peril"], "w_aux", 0.5)
    ranges = weight_ranges("peril")
    assert ranges["w_bc"] == pytest.approx((7.0 / WEIGHT_SPREADS["w_bc"], 7.0 * WEIGHT_SPREADS["w_bc"]))
    assert "w_aux" in ranges and ranges["w_aux"][0] < 0.5 < ranges["w_aux"][1]


@pytest.mark.parametrize("budget_file", ["peril.yml", "cpu/peril.yml"])
def test_the_budget_files_values_lie_inside_the_fixed_ranges(budget_file: str) -> None:
    entries = yaml.safe_load((REPO / "hyperparams" / budget_file).read_text())
    for variant in PRESETS:  # the learning rate is the variant's own, not the budget's
        assert search_space.LEARNING_RATE_RANGE[0] <= preset_learning_rate(variant) <= search_space.LEARNING_RATE_RANGE[1]
    for env_id, entry in entries.items():
        assert "learning_rate" not in entry, env_id
        assert entry["gamma"] in search_space.GAMMAS, env_id
        low, high = search_space.BATCH_SIZE_POWS
        assert low <= math.log2(entry["batch_size"]) <= high and entry["batch_size"] & (entry["batch_size"] - 1) == 0
        assert str(entry["ent_coef"]) in search_space.ENT_COEFS, env_id
        assert entry["latent_dim"] in search_space.LATENT_DIMS, env_id
        assert entry.get("reward_scale", 1.0) in search_space.REWARD_SCALES, env_id


def test_the_described_search_space_quotes_the_derived_ranges() -> None:
    assert "peril [1, 16]" in search_space.SEARCH_SPACE["w_bc"]
    assert "peril_a [1, 16]" in search_space.SEARCH_SPACE["w_aux"] and "peril [" not in search_space.SEARCH_SPACE["w_aux"]
