"""``benchmarks/report/longer.py``: the longer budget's tables (each method at 1x and 5x, its paired gain), the order
of the methods at each budget, and the summary's verdicts, which must flip both ways on synthetic runs."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
from report.longer import BUDGET, ENVS, METHODS, SEEDS, longer_section, order_text, summary
from report.runs import Run, group_runs

N_TASKS = 10


def run(env: str, method: str, seed: int, rate: float, budget: str) -> Run:
    """A run whose test tasks succeed within 3 rollouts at ``rate`` (with a spread over tasks), half as zero-shot."""
    within = np.clip(rate + np.linspace(-0.05, 0.05, N_TASKS) + 0.01 * seed, 0.0, 1.0)
    part: dict[str, Any] = {"per_task_zero_shot": (within / 2).tolist(), "per_task_success_after_3": within.tolist()}
    record = {"env": env, "method": method, "seed": seed, "budget": budget, "adaptive": part}
    return Run(f"{env}_{method}_s{seed}_{budget}", record)


def study(rates: dict[str, float], budget: str) -> list[Run]:
    """Every family, every method of ``rates``, every seed of the study."""
    return [run(env, m, seed, rate, budget) for env in ENVS for m, rate in rates.items() for seed in SEEDS]


CPU = {"peril": 0.9, "metail": 0.3, "pearl": 0.1}


def test_the_order_needs_a_paired_interval_above_zero() -> None:
    apart = {m: [run(ENVS[0], m, s, CPU[m], BUDGET) for s in SEEDS] for m in METHODS}
    assert order_text(apart) == "PERIL > MetaIL > PEARL"
    mirrored = [run(ENVS[0], "pearl", s, CPU["metail"], BUDGET) for s in SEEDS]  # MetaIL's rates, tasks reversed
    for r in mirrored:
        r.record["adaptive"]["per_task_success_after_3"].reverse()
    close = {**apart, "pearl": mirrored}
    assert order_text(close) == "PERIL > MetaIL ~ PEARL"
    overtaken = {**apart, "metail": [run(ENVS[0], "metail", s, 0.95, BUDGET) for s in SEEDS]}
    assert order_text(overtaken).startswith("MetaIL >")
    assert order_text({m: [] for m in METHODS}) == "not run"


def test_the_summary_says_whether_peril_stays_ahead_and_is_empty_until_the_study_is_complete() -> None:
    cpu = group_runs(study(CPU, "cpu"))
    ahead = group_runs(study({"peril": 0.95, "metail": 0.5, "pearl": 0.2}, BUDGET))
    text = summary(cpu, ahead)
    assert "PERIL ahead of MetaIL on both families: **holds** (MetaIL gains at most +20 points" in text
    assert "PERIL ahead of PEARL on both families: **holds** (PEARL gains at most +10 points" in text
    caught = group_runs(study({"peril": 0.9, "metail": 0.9, "pearl": 0.2}, BUDGET))
    assert "PERIL ahead of MetaIL on both families: **fails** (MetaIL gains at most +60 points" in summary(cpu, caught)
    one = group_runs(
        [
            *study({"peril": 0.9, "pearl": 0.2}, BUDGET),
            *[run(env, "metail", s, 0.9 if env == ENVS[0] else 0.5, BUDGET) for env in ENVS for s in SEEDS],
        ]
    )
    assert f"PERIL ahead of MetaIL on both families: **fails** ({ENVS[1]} only)" in summary(cpu, one)
    partial = group_runs([r for r in study(CPU, BUDGET) if not (r.method == "pearl" and r.seed == SEEDS[-1])])
    assert summary(cpu, partial) == ""


def test_the_section_tables_both_budgets_with_the_gain_and_ignores_other_budgets() -> None:
    cpu = study(CPU, "cpu")
    longer = [r for r in study({"peril": 0.9, "metail": 0.7, "pearl": 0.1}, BUDGET) if r.env == ENVS[0]]
    longer.append(run(ENVS[1], "peril", 0, 1.0, "metaworld"))  # another budget's run
    text = "\n".join(longer_section(cpu, longer))
    first = text.split(f"### {ENVS[0]}")[1].split("###")[0]
    assert "| MetaIL | 0,1 | 30% [" in first and "| 70% [" in first and "| +40% [" in first
    assert "Order at 1x (the same seeds): PERIL > MetaIL > PEARL; at 5x: PERIL > MetaIL > PEARL." in first
    second = text.split(f"### {ENVS[1]}")[1]
    assert "| PERIL | - | - | not run | - | - | not run |" in second
    assert "The study is not complete yet" in text
