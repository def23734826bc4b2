"""``benchmarks/probes/probe_reward_decoder.py``: what a reward decoder reads of the demonstrations' rewarded rows."""

from __future__ import annotations

import sys
from pathlib import Path

import gymnasium as gym
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from point_tasks import ENV_ID, point_expert, tiny_peril
from probes.probe_reward_decoder import probe


@pytest.mark.parametrize("inputs", ["transition", "next_obs"])
def test_the_probe_reports_probabilities_and_a_next_obs_decoder_ignores_the_action(inputs: str) -> None:
    model = tiny_peril(w_reward=1.0, reward_decoder_input=inputs)
    model.learn(120)
    r = probe(model, gym.make(ENV_ID), n_tasks=4, expert=point_expert)
    assert r["tasks"] >= 1
    assert all(0.0 <= r[name] <= 1.0 for name in ("own", "other", "random_action", "unrewarded", "own_above_other"))
    if inputs == "next_obs":  # o' alone: another action cannot change the probability
        assert r["random_action"] == pytest.approx(r["own"], abs=1e-6)
    else:
        assert r["random_action"] != pytest.approx(r["own"], abs=1e-6)


def test_the_probe_needs_a_decoder() -> None:
    with pytest.raises(ValueError, match="no reward decoder"):
        probe(tiny_peril(), gym.make(ENV_ID), n_tasks=4, expert=point_expert)
