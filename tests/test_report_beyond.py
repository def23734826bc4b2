"""``benchmarks/report/beyond.py``: the section "Beyond the demonstrations" reads each run's rows under the altered
and truncated conditions, and its verdicts flip with the numbers: the gain adaptive - frozen, its interval, the
number of families, and the reaching families' success within 10 rollouts."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
from report.beyond import beyond_section, gain_holds, runs_under, verdicts, write_beyond_figures
from report.runs import FAMILIES, Run, group_runs

N_TASKS, N_TRIALS, N_ROLLOUTS = 10, 5, 10


def rows(k: int | None, rng: np.random.Generator, spread: float = 0.0) -> dict[str, Any]:
    """A part of the JSON's rows whose trials are first solved at rollout ``k`` (``None``: never), a share
    ``spread`` of them never instead."""
    k_shots = [[None if (k is None or rng.random() < spread) else k for _ in range(N_TRIALS)] for _ in range(N_TASKS)]
    per_rollout = [
        [float(np.mean([s is not None and s <= j for s in trials])) for j in range(N_ROLLOUTS)] for trials in k_shots
    ]
    return {"k_shots": k_shots, "per_task_success_per_rollout": per_rollout}


def run(env: str, seed: int, altered: dict[str, Any], truncated: dict[str, Any], method: str = "peril") -> Run:
    record = {"env": env, "method": method, "seed": seed, "budget": "cpu", "n_rollouts": N_ROLLOUTS, "condition": "exact"}
    record["adaptive"] = {"k_shots": [[0] * N_TRIALS] * N_TASKS}
    record["conditions"] = {"altered": altered, "truncated": truncated}
    return Run(f"{env}_{method}_s{seed}_cpu", record)


def sweep(adaptive_k: dict[str, int | None], frozen_k: int | None = None, seeds: int = 3) -> list[Run]:
    """Every family's runs: PERIL adapting solves at ``adaptive_k[env]`` (most trials), frozen at ``frozen_k``."""
    rng = np.random.default_rng(0)
    out = []
    for env in FAMILIES:
        for seed in range(seeds):

            def condition(k: int | None) -> dict[str, Any]:
                parts = {"adaptive": rows(k, rng, 0.1), "frozen": rows(frozen_k, rng)}
                return {**parts, "frozen_wide": rows(frozen_k, rng), "oracle": rows(0, rng)}

            out.append(run(env, seed, condition(adaptive_k[env]), condition(adaptive_k[env])))
    return out


GOOD = dict.fromkeys(FAMILIES, 1)


def test_a_gain_on_every_family_holds_both_bars_and_the_claim() -> None:
    groups = group_runs(sweep(GOOD))
    text = "\n".join(verdicts(groups))
    assert text.count(": holds.") == 2 and 'own rollouts" holds' in text
    assert "on 5 of the 5 families run" in text and "Reach2D 90%" in text
    section = "\n".join(beyond_section(groups))
    assert "| PERIL frozen | " + " | ".join(["0% [0, 0]"] * 5) + " |" in section  # frozen never solves
    assert "| PERIL oracle (true demonstrations) | " + " | ".join(["100% [100, 100]"] * 5) + " |" in section
    assert section.count("| MetaIL adapting | " + " | ".join(["not run yet"] * 5) + " |") == 4  # 2 conditions x 2 tables


def test_no_gain_fails_both_bars() -> None:
    text = "\n".join(verdicts(group_runs(sweep(GOOD, frozen_k=1))))
    assert text.count(": does not hold.") == 2 and "does not hold on these runs" in text
    assert "on 0 of the 5 families run" in text


def test_the_reaching_families_must_reach_70_percent_within_10_under_altered() -> None:
    late = {**GOOD, "Reach2D-v0": None}  # Reach2D never solved: no gain there, and 0% within 10
    text = verdicts(group_runs(sweep(late)))
    altered, truncated = text[0], text[1]
    assert "Reach2D 0%" in altered and altered.endswith(": does not hold.")  # 4 families gain, but Reach2D's 0%
    assert truncated.endswith(": holds.")  # 4 of 5 families is enough there


def test_a_gain_below_the_bar_or_on_one_seed_does_not_count() -> None:
    groups = group_runs(sweep(GOOD, seeds=1))
    assert not gain_holds(runs_under(groups, "Peg2D-v0", "peril", "altered"))  # one seed: no interval
    rng = np.random.default_rng(1)
    small = [run("Peg2D-v0", s, *(2 * [{"adaptive": rows(1, rng, 0.9), "frozen": rows(None, rng)}])) for s in range(3)]
    assert not gain_holds(runs_under(group_runs(small), "Peg2D-v0", "peril", "altered"))  # ~10 points
    big = [run("Peg2D-v0", s, *(2 * [{"adaptive": rows(1, rng, 0.5), "frozen": rows(None, rng)}])) for s in range(3)]
    assert gain_holds(runs_under(group_runs(big), "Peg2D-v0", "peril", "altered"))  # ~50 points


def test_runs_made_under_a_condition_are_read_too_and_the_section_says_when_none_ran(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    record = {"env": "Peg2D-v0", "method": "peril", "seed": 0, "budget": "cpu", "n_rollouts": N_ROLLOUTS}
    record.update(condition="altered", adaptive=rows(1, rng), frozen=rows(None, rng))
    groups = group_runs([Run("Peg2D-v0_peril+condition=altered_s0_cpu", record)])
    found = runs_under(groups, "Peg2D-v0", "peril", "altered")
    assert len(found) == 1 and set(found[0].rows) == {"adaptive", "frozen"}
    assert runs_under(groups, "Peg2D-v0", "peril", "truncated") == []
    assert "No run under these conditions yet" in "\n".join(beyond_section({}))
    written = write_beyond_figures(group_runs(sweep(GOOD)), tmp_path)
    assert [p.name for p in written] == ["beyond_altered.png", "beyond_truncated.png"]
    assert all(p.stat().st_size > 0 for p in written)


@pytest.mark.parametrize("condition", ["altered", "truncated"])
def test_each_condition_has_its_tables(condition: str) -> None:
    section = "\n".join(beyond_section(group_runs(sweep(GOOD))))
    assert f"Success within 3 rollouts, `{condition}`:" in section and f"Success within 10 rollouts, `{condition}`:" in section
    assert f"beyond_{condition}.png" in section
