"""``benchmarks/probes/trace_key2d.py``: the phase a Key2D rollout fails in, from its distances and handle angles."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from probes.trace_key2d import phase_of, turn_table

FAR, IN = np.full(6, 100.0), np.array([100.0, 50.0, 5.0, 5.0, 5.0, 5.0])


@pytest.mark.parametrize(
    ("distances", "angles", "phase"),
    [
        (FAR, np.zeros(6), "not inserted"),
        (IN, np.zeros(6), "not turned"),
        (IN, np.array([0, 0, 0, 0.1, 0.2, 0.3]), "wrong way"),  # alpha is negative below
        (IN, np.array([0, 0, 0, -0.1, -0.2, -0.3]), "short"),
        (IN, np.array([0, 0, 0, -0.2, -0.5, -0.9]), "jumped"),
        (IN, np.array([0, 0, 0, -0.2, -0.42, -0.9]), "passed"),
        (IN, np.array([0, 0, 0, -0.2, -0.38, -0.41]), "solved"),
        (np.array([100.0, 5.0, 5.0, 5.0, 5.0, 60.0]), np.array([0, 0, -0.2, -0.4, -0.4, -0.4]), "passed"),  # pulled out
    ],
)
def test_a_rollout_is_put_in_the_first_phase_it_never_completes(distances: np.ndarray, angles: np.ndarray, phase: str) -> None:
    assert phase_of(distances, angles, alpha=-0.4) == phase


def test_the_turn_table_bins_steps_by_the_turn_left_to_alpha() -> None:
    rows = np.array(
        [
            [-0.2, -0.1, 0.3, -0.2, -0.6],  # past alpha: the expert turns back hard
            [-0.3, -0.3, 0.3, -0.4, -0.6],
            [0.0, 0.0, 0.4, 0.1, -0.2],
            [0.5, 0.4, 0.2, 0.5, 0.5],
        ]
    )
    table = turn_table(rows)
    assert table[2] == "[-inf, -0.15) | 2 | -0.20 | 0.30 | -0.30 +- 0.10 | -0.60"
    assert table[3] == "[-0.05, +0.05) | 1 | +0.00 | 0.40 | +0.10 +- 0.00 | -0.20"
    assert table[4].startswith("[+0.30, +inf) | 1 | +0.40") and len(table) == 5  # empty bins are left out
