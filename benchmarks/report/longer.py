"""RESULTS.md's section "A longer budget": PERIL, MetaIL and PEARL meta-trained to five times the cpu budget's env
steps (``hyperparams/cpu5x/peril.yml``) on Peg2D and Reach2D, the question being whether the order of Table 1 is a
matter of data (issue 19). Its figure is ``fig_cpu5x_curves.png`` (the runs' curves, on the sweep's grid).

The runs are the reproduction sweep's at that budget (:data:`COMMAND`), the cpu budget's beside them are the
sweep's main runs of the same seeds. A method's gain is its success within 3 rollouts at 5x less at 1x, paired by
seed and test task; the order at a budget is the methods by that success, a pair counted as ordered only where the
interval of their difference (paired) excludes 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from itertools import combinations, pairwise

import numpy as np

from .runs import LABELS, Group, Run, cell, estimate, group_runs, matrix, paired, rounded
from .tables import FIGURES

BUDGET = "cpu5x"
#: the families, methods and seeds of the study
ENVS = ("Peg2D-v0", "Reach2D-v0")
METHODS = ("peril", "metail", "pearl")
SEEDS = (0, 1)
FIGURE = "fig_cpu5x_curves.png"
COMMAND = (
    "python benchmarks/reproduce.py --budget cpu5x --families Peg2D-v0 Reach2D-v0 --methods peril metail pearl --seeds 0 1"
)


def _seeds(runs: Sequence[Run]) -> list[Run]:
    return sorted((r for r in runs if r.seed in SEEDS), key=lambda r: r.seed)


def _common(a: Sequence[Run], b: Sequence[Run]) -> tuple[list[Run], list[Run]]:
    """``a`` and ``b`` on the seeds both ran, each by seed."""
    seeds = {r.seed for r in a} & {r.seed for r in b}
    return [r for r in a if r.seed in seeds], [r for r in b if r.seed in seeds]


def interval_text(scores: np.ndarray | None) -> str:
    """A paired difference ``[runs x tasks]`` in points, signed, with its interval (``-`` without one)."""
    return "-" if scores is None else cell(scores, signed=True)


def order_text(runs: dict[str, list[Run]]) -> str:
    """The methods that ran, by mean success within 3; ``>`` where the paired interval of the two neighbours'
    difference excludes 0, ``~`` where it does not (or where a seed is missing)."""
    ran = [m for m in METHODS if runs[m]]
    if not ran:
        return "not run"
    means = {m: float(matrix(runs[m], "within_3").mean()) for m in ran}
    ranked = sorted(ran, key=lambda m: (-means[m], METHODS.index(m)))
    text = LABELS[ranked[0]]
    for upper, lower in pairwise(ranked):
        diff = paired(runs[upper], runs[lower], "within_3")
        _, low, _ = estimate(diff) if diff is not None else (0.0, math.nan, math.nan)
        text += f" {'>' if not math.isnan(low) and low > 0 else '~'} {LABELS[lower]}"
    return text


def pair_verdicts(longer: dict[str, list[Run]]) -> list[str]:
    """For each pair of methods at 5x: which is ahead, with the paired interval of the difference."""
    out = []
    for a, b in combinations(METHODS, 2):
        x, y = _common(longer[a], longer[b])
        if len(x) < len(SEEDS):
            continue
        diff = paired(x, y, "within_3")
        _, low, high = estimate(diff) if diff is not None else (0.0, math.nan, math.nan)
        if math.isnan(low):
            continue
        state = f"{LABELS[a]} ahead" if low > 0 else f"{LABELS[b]} ahead" if high < 0 else "neither ahead"
        out.append(f"{LABELS[a]} - {LABELS[b]} {interval_text(diff)} ({state})")
    return out


def env_lines(env_id: str, cpu: dict[Group, list[Run]], longer: dict[Group, list[Run]]) -> list[str]:
    """One family's table (each method at 1x and 5x, its gain) and its order at each budget."""
    out = [
        f"### {env_id}",
        "",
        "| method | seeds at 5x | within 3 at 1x | within 3 at 5x | gain (5x - 1x, paired) | zero-shot at 1x | "
        "zero-shot at 5x |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    at_cpu = {m: _seeds(cpu.get((env_id, m, ""), [])) for m in METHODS}
    at_5x = {m: _seeds(longer.get((env_id, m, ""), [])) for m in METHODS}
    for method in METHODS:
        five = at_5x[method]
        if not five:
            out.append(f"| {LABELS[method]} | - | - | not run | - | - | not run |")
            continue
        one, five_common = _common(at_cpu[method], five)
        gain = None
        if one:
            gain = matrix(five_common, "within_3") - matrix(one, "within_3")
        seeds = ",".join(str(r.seed) for r in five)
        within_1x = cell(matrix(one, "within_3")) if one else "-"
        zero_1x = cell(matrix(one, "zero_shot")) if one else "-"
        out.append(
            f"| {LABELS[method]} | {seeds} | {within_1x} | {cell(matrix(five, 'within_3'))} | {interval_text(gain)} | "
            f"{zero_1x} | {cell(matrix(five, 'zero_shot'))} |"
        )
    cpu_same = {m: _common(at_cpu[m], at_5x[m])[0] if at_5x[m] else [] for m in METHODS}
    out += ["", f"Order at 1x (the same seeds): {order_text(cpu_same)}; at 5x: {order_text(at_5x)}."]
    verdicts = pair_verdicts(at_5x)
    if verdicts:
        out += ["", "At 5x, paired differences within 3 rollouts: " + "; ".join(verdicts) + "."]
    return [*out, ""]


def summary(cpu: dict[Group, list[Run]], longer: dict[Group, list[Run]]) -> str:
    """What the runs show about the order: whether PERIL stays ahead of each baseline at 5x on every family, and
    each baseline's largest gain; ``""`` until every run of the study is there."""
    complete = all(len(_seeds(longer.get((e, m, ""), []))) == len(SEEDS) for e in ENVS for m in METHODS)
    if not complete:
        return ""
    parts = []
    for baseline in METHODS[1:]:
        ahead = []
        for env_id in ENVS:
            diff = paired(_seeds(longer[(env_id, "peril", "")]), _seeds(longer[(env_id, baseline, "")]), "within_3")
            _, low, _ = estimate(diff) if diff is not None else (0.0, math.nan, math.nan)
            ahead.append(not math.isnan(low) and low > 0)
        gains = []
        for env_id in ENVS:
            one, five = _common(_seeds(cpu.get((env_id, baseline, ""), [])), _seeds(longer[(env_id, baseline, "")]))
            if one:
                gains.append((float((matrix(five, "within_3") - matrix(one, "within_3")).mean()), env_id))
        best = max(gains) if gains else None
        gain_text = f" ({LABELS[baseline]} gains at most {rounded(100 * best[0])} points, {best[1]})" if best else ""
        where = "" if all(ahead) or not any(ahead) else " (" + ", ".join(e for e, a in zip(ENVS, ahead) if a) + " only)"
        verdict = "holds" if all(ahead) else "fails"
        parts.append(f"PERIL ahead of {LABELS[baseline]} on both families: **{verdict}**{where}{gain_text}")
    return "At five times the data, within 3 rollouts with the paired interval above 0: " + "; ".join(parts) + "."


def longer_section(cpu_runs: Sequence[Run], longer_runs: Sequence[Run]) -> list[str]:
    """The section, from the sweep's runs at the cpu budget and at :data:`BUDGET` (others are ignored)."""
    cpu = group_runs(r for r in cpu_runs if r.record.get("budget") == "cpu")
    longer = group_runs(r for r in longer_runs if r.record.get("budget") == BUDGET)
    out = [
        "## A longer budget (5x)",
        "",
        "PERIL, MetaIL and PEARL (tuned presets) meta-trained to five times the cpu budget's env steps "
        "(`hyperparams/cpu5x/peril.yml`: 151,200 steps, 75 epochs, every other value the cpu budget's), evaluated "
        f"along the run and at the end with the protocol of Table 1, seeds {' and '.join(map(str, SEEDS))}. Made by "
        f"`{COMMAND}`. Cells: mean [95% stratified-bootstrap interval]; 1x is the sweep's cpu-budget run of the same "
        "seed. In an order, `>` marks a paired interval above 0 and `~` one that holds 0.",
        "",
    ]
    for env_id in ENVS:
        out += env_lines(env_id, cpu, longer)
    text = summary(cpu, longer)
    out += [text, ""] if text else ["The study is not complete yet: see the cells marked not run.", ""]
    if longer:
        out += [f"![5x curves]({FIGURES}/{FIGURE})", ""]
    return out
