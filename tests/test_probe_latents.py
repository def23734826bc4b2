"""``benchmarks/probes/probe_latents.py``: which task fields a linear probe reads back from latents."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from probes.probe_latents import probe, task_fields

import peril_envs


def test_task_fields_are_the_varying_numbers_of_the_tasks() -> None:
    _, key2d = peril_envs.task_split("Key2D-v0", 5, 8)
    fields = task_fields(key2d)
    assert set(fields) == {"goal_0", "goal_1", "alpha"}
    np.testing.assert_allclose(fields["alpha"], [t.alpha for t in key2d])
    _, reach = peril_envs.task_split("Reach2D-v0", 5, 8)
    assert set(task_fields(reach)) == {"goal_0", "goal_1"}  # alpha is 0 for every reach task: nothing to read


def test_the_probe_reads_a_linear_field_and_not_noise() -> None:
    rng = np.random.default_rng(0)
    latents = rng.normal(size=(80, 8))
    scores = probe(latents, {"linear": latents @ rng.normal(size=8), "noise": rng.normal(size=80)})
    assert scores["linear"] > 0.95 and scores["noise"] < 0.2
