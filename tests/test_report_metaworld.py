"""``benchmarks/report/metaworld.py``: the Meta-World section's tables and the verdict of issue 20's bar, which must
flip both ways on synthetic runs (PERIL within 3 against 80%, and the interval of its difference from Noisy-BC's,
paired by seed and task, against 0)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
from report.metaworld import BUDGET, ENVS, METHODS, ML10, SEEDS, budget_acting, metaworld_section, missing_lines, verdict
from report.runs import Run, estimate, matrix

N_TASKS = 10


def run(env: str, method: str, seed: int, within_3: np.ndarray, budget: str = BUDGET, actions: str | None = None) -> Run:
    """A run whose test tasks have these within-3 rates (and half of them as zero-shot), acting as ``actions`` says
    (default: as the budget does)."""
    within = np.asarray(within_3, dtype=float)
    part: dict[str, Any] = {"per_task_zero_shot": (within / 2).tolist(), "per_task_success_after_3": within.tolist()}
    part["actions"] = budget_acting(env) if actions is None else actions
    record = {"env": env, "method": method, "seed": seed, "budget": budget, "adaptive": part, "wall_s": {"total": 3600.0}}
    return Run(f"{env}_{method}_s{seed}_{budget}", record)


def runs_of(env: str, method: str, rates: list[float]) -> list[Run]:
    """One run per seed; seed ``i`` has every task at ``rates[i]``, plus a spread over tasks."""
    spread = np.linspace(-0.05, 0.05, N_TASKS)
    return [run(env, method, seed, np.clip(rate + spread, 0.0, 1.0)) for seed, rate in zip(SEEDS, rates, strict=True)]


def test_the_bar_holds_only_at_80_percent_with_the_paired_interval_above_noisy_bc() -> None:
    env = ENVS[0]
    noisy = runs_of(env, "noisy_bc", [0.30, 0.35])
    assert verdict(runs_of(env, "peril", [0.90, 0.92]), noisy) == "holds"
    assert verdict(runs_of(env, "peril", [0.76, 0.78]), noisy) == "fails"  # above Noisy-BC, below 80%
    close = runs_of(env, "noisy_bc", [0.80, 0.95])  # PERIL ahead on seed 0, behind on seed 1: the difference holds 0
    assert verdict(runs_of(env, "peril", [0.88, 0.90]), close) == "fails"
    # seeds that differ by 10 points, PERIL 3 points ahead on every seed and task: the two intervals overlap, the
    # paired difference's does not hold 0
    tasks = np.linspace(0.70, 0.85, N_TASKS)
    strong = [run(env, "noisy_bc", seed, tasks + 0.10 * seed) for seed in SEEDS]
    ahead = [run(env, "peril", seed, tasks + 0.10 * seed + 0.03) for seed in SEEDS]
    assert estimate(matrix(ahead, "within_3"))[1] < estimate(matrix(strong, "within_3"))[2]
    assert verdict(ahead, strong) == "holds"
    same = [run(env, "peril", seed, tasks + 0.10 * seed) for seed in SEEDS]
    assert verdict(same, strong) == "fails"  # the same as Noisy-BC
    assert verdict(runs_of(env, "peril", [0.90, 0.92])[:1], noisy) == "not run"
    assert verdict([], noisy) == "not run"


def test_the_section_tables_every_method_of_every_env_and_ignores_other_budgets() -> None:
    runs = [*runs_of(ENVS[0], "peril", [0.90, 0.92]), *runs_of(ENVS[0], "noisy_bc", [0.30, 0.35])]
    runs.append(run(ENVS[1], "peril", 0, np.ones(N_TASKS), budget="cpu"))  # another budget's run
    text = "\n".join(metaworld_section(runs))
    for env in ENVS:
        assert f"### {env}" in text
    reach = text.split(f"### {ENVS[0]}")[1].split("###")[0]
    assert f"| PERIL | {budget_acting(ENVS[0])} | 0,1 | 46% [" in reach and "| 60 min over 2 runs |" in reach
    assert "| MetaIL | - | - | not run | not run | - |" in reach and "**holds**" in reach
    assert "paired by seed and task: +58% [" in reach
    push = text.split(f"### {ENVS[1]}")[1].split("###")[0]
    assert "| PERIL | - | - | not run |" in push and "**not run**" in push
    assert "185,000 env steps" in text and "MAML 31.6%" in text


def test_runs_that_acted_otherwise_than_the_budget_are_marked_and_left_out_of_the_verdict() -> None:
    env = ENVS[0]
    other = "sample" if budget_acting(env) == "mean" else "mean"
    noisy = runs_of(env, "noisy_bc", [0.30, 0.35])
    stale = [run(env, "peril", seed, np.full(N_TASKS, 0.95), actions=other) for seed in SEEDS]
    assert verdict(stale, noisy) == "not run"
    assert verdict([*stale, *runs_of(env, "peril", [0.90, 0.92])], noisy) == "holds"
    text = "\n".join(metaworld_section([*stale, *noisy]))
    reach = text.split(f"### {env}")[1].split("###")[0]
    assert f"| PERIL | {other} (not the budget's) | 0,1 |" in reach and "**not run**" in reach
    assert "| Noisy-BC | own noise | 0,1 |" in reach


def test_ml10_s_table_stands_beside_the_published_rates_with_no_bar_of_its_own() -> None:
    runs = [*runs_of(ML10, "peril", [0.40, 0.45]), *runs_of(ML10, "noisy_bc", [0.30, 0.35])]
    text = "\n".join(metaworld_section(runs))
    ml10 = text.split(f"### {ML10}")[1].split("For context")[0]
    assert f"| PERIL | {budget_acting(ML10)} | 0,1 | 21% [" in ml10 and "| PEARL | - | - | not run |" in ml10
    assert "paired by seed and task: +10% [" in ml10
    assert "MAML 31.6%, RL2 35.8%, PEARL 13.0%" in ml10 and "after 185,000 env steps" in ml10
    assert "**" not in ml10  # ML1's bar is not ML10's
    reach = text.split(f"### {ENVS[0]}")[1].split("###")[0]
    assert "| PERIL | - | - | not run |" in reach  # ML10's runs are not ML1's


@pytest.mark.parametrize("env", ENVS)
def test_each_env_s_verdict_counts_the_acting_of_its_own_budget_entry(env: str) -> None:
    noisy = runs_of(env, "noisy_bc", [0.30, 0.35])
    other = "sample" if budget_acting(env) == "mean" else "mean"
    spread = np.linspace(-0.05, 0.05, N_TASKS)
    for actions, expected in ((budget_acting(env), "holds"), (other, "not run")):
        peril = [run(env, "peril", seed, np.clip(0.9 + spread, 0, 1), actions=actions) for seed in SEEDS]
        assert verdict(peril, noisy) == expected
    intro = "\n".join(metaworld_section([])).split("### ")[0]
    assert f"{env} on " in intro  # the section says how each env acts


def test_the_runs_still_to_make_are_every_method_and_env_short_of_a_seed_that_acted_as_the_budget_says() -> None:
    env = ENVS[0]
    other = "sample" if budget_acting(env) == "mean" else "mean"
    runs = [*runs_of(env, "noisy_bc", [0.30, 0.35]), run(env, "metail", 1, np.ones(N_TASKS))]
    runs += [run(env, "peril", seed, np.ones(N_TASKS), actions=other) for seed in SEEDS]  # to measure again
    runs.append(run(env, "pearl", 0, np.ones(N_TASKS), budget="cpu"))  # another budget's run
    lines = missing_lines(runs)
    assert len(lines) == len(METHODS) * (len(ENVS) + 1) - 1  # all but reach's Noisy-BC
    assert f"- `{env}` MetaIL (Meta-World): partly run, seeds 0 missing" in lines
    assert f"- `{env}` PERIL (Meta-World): not run yet, seeds 0, 1 missing" in lines
    assert f"- `{env}` PEARL (Meta-World): not run yet, seeds 0, 1 missing" in lines
    assert f"- `{ML10}` Noisy-BC (Meta-World): not run yet, seeds 0, 1 missing" in lines
    assert not any("Noisy-BC" in line and env in line for line in lines)
