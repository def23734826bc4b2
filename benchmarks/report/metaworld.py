"""RESULTS.md's section "Meta-World": every method on ML1's test tasks at the ``metaworld`` budget
(``hyperparams/metaworld/peril.yml``), with the budget in env steps and wall-clock, the verdict of issue 20's bar,
then ML10's (test tasks of classes never trained on) beside the published meta-test success rates, quoted as context
(they use no demonstrations).

The runs are the reproduction sweep's at that budget (:data:`COMMAND`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np
from bench_learning import budget_config

from .runs import LABELS, Group, Run, cell, estimate, group_runs, matrix, paired

BUDGET = "metaworld"
#: the ML1 environments of the study, and the methods in the order of the tables
ENVS = ("ML1-reach-v3", "ML1-push-v3", "ML1-pick-place-v3")
#: ML10, the out-of-family step after ML1 (no bar of its own: its rows stand beside the published ones)
ML10 = "ML10-v3"
METHODS = ("peril", "metail", "pearl", "noisy_bc")
#: seeds of each run of the study
SEEDS = (0, 1)
#: PERIL's bar: success within 3 trials at least this, with its interval above Noisy-BC's
BAR = 0.80
#: Env samples of the published ML1 curves (Yu et al. 2019, arXiv 1910.10897 v2)
PUBLISHED_SAMPLES = 2_500_000
#: published meta-test success rates (the same paper, Table 1), without demonstrations
PUBLISHED = (
    ("ML10", {"MAML": 31.6, "RL2": 35.8, "PEARL": 13.0}),
    ("ML45", {"MAML": 39.9, "RL2": 33.3, "PEARL": 22.0}),
)
#: how the budget's acting reads in the section's text
ACTING_TEXT = {"mean": "on the actor's mean", "sample": "on actions drawn from the actor's Gaussian"}
#: the sweep's command; ``--eval-freq`` past the budget's 185,000 steps leaves out the curve, whose every point would
#: be the protocol's 250,000 env steps of 500-step rollouts (the cpu budget's default of one every 10,000 steps would
#: make 18 of them), so a run is evaluated once, at its end
COMMAND = (
    "python benchmarks/reproduce.py --families ML1-reach-v3 ML1-push-v3 ML1-pick-place-v3 "
    "--methods peril metail pearl noisy_bc --seeds 0 1 --budget metaworld --eval-freq 1000000"
)
#: the same sweep on ML10
ML10_COMMAND = COMMAND.replace("ML1-reach-v3 ML1-push-v3 ML1-pick-place-v3", ML10)


def acting(run: Run) -> str:
    """How a run's meta-test rows acted: ``"mean"`` or ``"sample"`` (a PERIL variant's ``adaptation_actions``; a JSON
    made before the option recorded it sampled), or ``"own noise"`` (Noisy-BC)."""
    if run.method == "noisy_bc":
        return "own noise"
    return str(run.record["adaptive"].get("actions", "sample"))


@functools.cache
def budget_acting(env_id: str) -> str:
    """How the ``metaworld`` budget's runs on ``env_id`` act at meta-test (its entry's ``adaptation_actions``, chosen
    on each environment's validation tasks; PERIL's default: sampled); the budget's file is read once an env."""
    return str(budget_config(env_id, "peril", BUDGET).get("adaptation_actions", "sample"))


def as_budget_acts(run: Run) -> bool:
    """Whether a run acted at meta-test as the budget says for its env (Noisy-BC, with its own noise, always does)."""
    return acting(run) in (budget_acting(run.env), "own noise")


def verdict(peril: Sequence[Run], noisy_bc: Sequence[Run]) -> str:
    """Issue 20's bar on one environment: PERIL's success within 3 trials >= :data:`BAR`, and above Noisy-BC's, the
    interval of their difference paired by seed and test task above 0 (as every "ahead of" of this report; ``not
    run`` until both have every seed of :data:`SEEDS`, PERIL's acting as the budget says)."""
    peril = [r for r in peril if as_budget_acts(r)]
    if len(peril) < len(SEEDS) or len(noisy_bc) < len(SEEDS):
        return "not run"
    ours, _, _ = estimate(matrix(peril, "within_3"))
    difference = paired(peril, noisy_bc, "within_3")
    low = estimate(difference)[1] if difference is not None else math.nan
    holds = ours >= BAR and not math.isnan(low) and low > 0
    return "holds" if holds else "fails"


def wall_text(runs: Sequence[Run]) -> str:
    """Mean wall-clock of the runs (their JSONs' ``wall_s``), in minutes, with how many runs."""
    walls = [float(r.record["wall_s"]["total"]) for r in runs if "wall_s" in r.record]
    return f"{np.mean(walls) / 60:.0f} min over {len(walls)} run{'' if len(walls) == 1 else 's'}" if walls else "-"


def method_rows(env_id: str, groups: dict[Group, list[Run]]) -> list[str]:
    """One environment's table: each method's zero-shot and success within 3 trials, a row per way of acting."""
    header = "| method | acting | seeds | zero-shot | within 3 | run wall-clock |"
    out = [f"### {env_id}", "", header, "| --- | --- | --- | --- | --- | --- |"]
    for method in METHODS:
        runs = sorted(groups.get((env_id, method, ""), []), key=lambda r: r.seed)
        if not runs:
            out.append(f"| {LABELS[method]} | - | - | not run | not run | - |")
            continue
        for how in sorted({acting(r) for r in runs}):  # one row per way of acting (a budget that changed it)
            these = [r for r in runs if acting(r) == how]
            seeds = ",".join(str(r.seed) for r in these)
            zero, within = cell(matrix(these, "zero_shot")), cell(matrix(these, "within_3"))
            stale = "" if how in (budget_acting(env_id), "own noise") else " (not the budget's)"
            out.append(f"| {LABELS[method]} | {how}{stale} | {seeds} | {zero} | {within} | {wall_text(these)} |")
    return out


def difference_text(env_id: str, groups: dict[Group, list[Run]]) -> tuple[str, list[Run], list[Run]]:
    """PERIL - Noisy-BC within 3 trials, paired by seed and task, as text; with the PERIL rows that act as the budget
    says and Noisy-BC's."""
    peril, noisy_bc = groups.get((env_id, "peril", ""), []), groups.get((env_id, "noisy_bc", ""), [])
    peril = [r for r in peril if as_budget_acts(r)]
    difference = paired(peril, noisy_bc, "within_3")
    return f"PERIL - Noisy-BC within 3 trials, paired by seed and task: {cell(difference, signed=True)}.", peril, noisy_bc


def env_table(env_id: str, groups: dict[Group, list[Run]]) -> list[str]:
    """One ML1 environment's rows and the bar's verdict."""
    text, peril, noisy_bc = difference_text(env_id, groups)
    return [
        *method_rows(env_id, groups),
        "",
        f"{text} PERIL's success within 3 trials >= {BAR:.0%} and above Noisy-BC's (that interval above 0): "
        f"**{verdict(peril, noisy_bc)}**.",
        "",
    ]


def ml10_table(groups: dict[Group, list[Run]], steps: int) -> list[str]:
    """ML10's rows, the paired difference from Noisy-BC, and the published ML10 rates beside them."""
    text, _, _ = difference_text(ML10, groups)
    rates = dict(PUBLISHED)["ML10"]
    published = ", ".join(f"{m} {v:.1f}%" for m, v in rates.items())
    return [
        *method_rows(ML10, groups),
        "",
        f"{text} Its test tasks are of 5 classes never trained on (drawer-open, door-close, shelf-place, sweep-into, "
        f"lever-pull; 2 tasks of each), the out-of-family setting of the paper's Figure 6. Published meta-test success "
        f"on ML10 (Yu et al. 2019, Table 1): {published}, adapting from sparse-reward trials alone with no "
        f"demonstration; the rows above adapt from 3 demonstrations of each test task and then sparse-reward trials, "
        f"after {steps:,} env steps of meta-training. Made by `{ML10_COMMAND}`.",
        "",
    ]


def budget_groups(runs: Sequence[Run]) -> dict[Group, list[Run]]:
    """The runs at the ``metaworld`` budget, grouped (any others are left out)."""
    return group_runs(r for r in runs if r.record.get("budget") == BUDGET)


def missing_lines(runs: Sequence[Run]) -> list[str]:
    """One line per method and environment of the study (ML1's and ML10) short of a seed of :data:`SEEDS` that acted
    as the budget says: ``not run yet`` (no such seed) or the seeds missing (a run that acted otherwise is to run or
    measure again)."""
    groups = budget_groups(runs)
    lines = []
    for env_id in (*ENVS, ML10):
        for method in METHODS:
            seeds = {r.seed for r in groups.get((env_id, method, ""), []) if as_budget_acts(r)}
            missing = [s for s in SEEDS if s not in seeds]
            if missing:
                state = "not run yet" if not seeds else "partly run"
                seeds_text = ", ".join(map(str, missing))
                lines.append(f"- `{env_id}` {LABELS[method]} (Meta-World): {state}, seeds {seeds_text} missing")
    return lines


def metaworld_section(runs: Sequence[Run]) -> list[str]:
    """The section, from the runs at the ``metaworld`` budget (any others are ignored)."""
    groups = budget_groups(runs)
    steps = int(budget_config(ENVS[0], "peril", BUDGET)["n_timesteps"])
    acting_text = "; ".join(f"{env_id} {ACTING_TEXT[budget_acting(env_id)]}" for env_id in (*ENVS, ML10))
    out = [
        "## Meta-World",
        "",
        "ML1's own split (50 training tasks, the first 10 of its 50 test tasks; `peril_envs/metaworld.py`), demonstrations "
        "from Meta-World's scripted experts with the hidden goal given to them, at the `metaworld` budget "
        f"(`hyperparams/metaworld/peril.yml`): {steps:,} env steps a run, {steps / PUBLISHED_SAMPLES:.1%} of the "
        f"{PUBLISHED_SAMPLES:,} of the published ML1 curves. Seeds {' and '.join(map(str, SEEDS))}; 10 test tasks x 5 "
        f"trials x 10 rollouts of 500 steps, once at the end of a run (no curve); cells: mean [95% stratified-bootstrap "
        "interval]; wall-clock: the whole run, evaluation included, as Ray trials at 1 thread, two at a time on 2 "
        f"cores. Made by `{COMMAND}`. ML10 (`ML10-v3`) is the same with 5 training tasks of each of its 10 training "
        "classes and the first 10 of its test tasks. At meta-test the budget's runs act as its `adaptation_actions` "
        "says for each env, chosen on the env's validation tasks (`benchmarks/results/learning_validation/"
        f"metaworld_actions/`): {acting_text}; Noisy-BC keeps its own noise. A row that acted otherwise (an earlier "
        "acting, or a saved model measured again) is marked, and the verdicts use PERIL's rows that act as the budget "
        "says.",
        "",
    ]
    for env_id in ENVS:
        out += env_table(env_id, groups)
    out += ml10_table(groups, steps)
    published = "; ".join(f"{name}: " + ", ".join(f"{m} {v:.1f}%" for m, v in rates.items()) for name, rates in PUBLISHED)
    out += [
        "For context, the published meta-test success rates (Yu et al. 2019, arXiv 1910.10897 v2, Table 1): "
        f"{published}. They are not comparable with the ML1 rows above: those methods adapt from the sparse reward alone, "
        "with no demonstration, on ML10 and ML45, whose test tasks are task classes never trained on; ML1 is published as "
        "curves only. No published figure was found for a method that uses demonstrations and sparse-reward trials on "
        "ML1.",
        "",
    ]
    return out
