"""The section "Beyond the demonstrations" of ``benchmarks/RESULTS.md``: the meta-test conditions ``altered`` and
``truncated`` (``sb3_peril/meta_test_conditions.py``), where the demonstrations do not show the task as it is and
only what the agent infers from its own rollouts can make up for them.

A run's rows under a condition come from its JSON's ``conditions`` (``reproduce.py --condition exact altered
truncated``: the final model evaluated under each) or from a run made under that condition (``--condition altered``,
tagged ``+condition=altered``). Per condition and family: success within 3 and within 10 rollouts of PERIL adapting,
frozen at the demonstrations' posterior, frozen with that posterior's std widened (inference, not jitter), and with
demonstrations of the true task (the oracle); MetaIL, which adapts too, and Noisy-BC; and the paired difference
adaptive - frozen. The verdicts use the bars of the project's issue: ``altered`` needs adaptive - frozen >= +15
points within 3 rollouts with the interval above 0 on at least 3 families and >= 70% within 10 on Reach2D and
Reach3D; ``truncated`` needs the same difference on at least 2 families. The figure ``beyond_<condition>.png`` is
success against the rollout index.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from peril_envs.key2d import HOLD_STEPS

from .runs import CONDITION_TAG, FAMILIES, LABELS, Group, Run, cell, estimate

CONDITIONS = ("altered", "truncated")
#: the issue's bars: (least adaptive - frozen within 3, families that must reach it), and within 10 on the reaching families
GAIN_BAR, FAMILIES_NEEDED = 0.15, {"altered": 3, "truncated": 2}
WITHIN_10_BAR, WITHIN_10_FAMILIES = 0.70, ("Reach2D-v0", "Reach3D-v0")
#: (label, method, part of the rows): the lines of each condition's tables
LINES = (
    ("PERIL adapting", "peril", "adaptive"),
    ("PERIL frozen", "peril", "frozen"),
    ("PERIL frozen, std x10", "peril", "frozen_wide"),
    ("PERIL oracle (true demonstrations)", "peril", "oracle"),
    ("MetaIL adapting", "metail", "adaptive"),
    ("MetaIL frozen", "metail", "frozen"),
    ("Noisy-BC", "noisy_bc", "adaptive"),
)
FIGURES = "results/figures"
NOT_RUN = "not run yet"


@dataclass(frozen=True)
class ConditionRows:
    """One run's rows under a condition (``rows[part]`` as the JSON stores them) and its seed."""

    seed: int
    rows: dict[str, Any]
    n_rollouts: int


def condition_rows(run: Run, condition: str) -> ConditionRows | None:
    """``run``'s rows under ``condition``: its own if it ran under it, else those of its ``conditions``, else None."""
    if run.record.get("condition", "exact") == condition:
        rows = {k: v for k, v in run.record.items() if isinstance(v, dict) and "k_shots" in v}
    else:
        rows = run.record.get("conditions", {}).get(condition)
    return None if not rows else ConditionRows(run.seed, rows, int(run.record["n_rollouts"]))


def runs_under(groups: dict[Group, list[Run]], env: str, method: str, condition: str) -> list[ConditionRows]:
    """Every seed of ``method`` on ``env`` with rows under ``condition`` (a seed once, the main runs first)."""
    found: dict[int, ConditionRows] = {}
    for tag in ("", f"{CONDITION_TAG}{condition}"):
        for run in groups.get((env, method, tag), []):
            rows = condition_rows(run, condition)
            if rows is not None:
                found.setdefault(rows.seed, rows)
    return [found[seed] for seed in sorted(found)]


def within(rows: ConditionRows, part: str, n: int) -> np.ndarray | None:
    """Per test task, the share of its trials solved within ``n`` rollouts (``None`` without ``part``)."""
    if part not in rows.rows:
        return None
    k_shots = rows.rows[part]["k_shots"]
    return np.array([np.mean([k is not None and k < n for k in trials]) for trials in k_shots], dtype=np.float64)


def scores(runs: Sequence[ConditionRows], part: str, n: int, seeds: Sequence[int] | None = None) -> np.ndarray | None:
    """The ``[seeds x tasks]`` matrix of :func:`within` over ``runs`` (of ``seeds`` only, where given)."""
    chosen = [r for r in runs if seeds is None or r.seed in seeds]
    values = [within(r, part, n) for r in chosen]
    if not values or any(v is None for v in values):
        return None
    return np.stack([v for v in values if v is not None])


def gain(runs: Sequence[ConditionRows], n: int = 3) -> np.ndarray | None:
    """Adaptive - frozen within ``n`` rollouts, paired per seed and task."""
    adaptive, frozen = scores(runs, "adaptive", n), scores(runs, "frozen", n)
    return None if adaptive is None or frozen is None or adaptive.shape != frozen.shape else adaptive - frozen


def gain_holds(runs: Sequence[ConditionRows]) -> bool:
    """Adaptive - frozen within 3 at least :data:`GAIN_BAR`, its interval's lower bound above 0 (2 seeds or more)."""
    diff = gain(runs)
    if diff is None or len(diff) < 2:
        return False
    mean, low, _ = estimate(diff)
    return mean >= GAIN_BAR and low > 0


def condition_table(groups: dict[Group, list[Run]], condition: str, n: int) -> list[str]:
    out = [
        f"Success within {n} rollouts, `{condition}`:",
        "",
        "| | " + " | ".join(env.removesuffix("-v0") for env in FAMILIES) + " |",
        "| --- | " + " | ".join("---" for _ in FAMILIES) + " |",
    ]
    for label, method, part in LINES:
        cells = [cell(scores(runs_under(groups, env, method, condition), part, n)) for env in FAMILIES]
        out.append(f"| {label} | " + " | ".join(NOT_RUN if c == "-" else c for c in cells) + " |")
    for method in ("peril", "metail"):
        cells = []
        for env in FAMILIES:
            runs = runs_under(groups, env, method, condition)
            cells.append(NOT_RUN if not runs else cell(gain(runs, n), signed=True))
        out.append(f"| {LABELS[method]} adapting - frozen (paired) | " + " | ".join(cells) + " |")
    return [*out, ""]


def verdicts(groups: dict[Group, list[Run]]) -> list[str]:
    """The issue's bars, checked: one sentence per condition, then the paper's claim."""
    out, held = [], {}
    for condition in CONDITIONS:
        per_family = {env: runs_under(groups, env, "peril", condition) for env in FAMILIES}
        ran = [env for env, runs in per_family.items() if runs]
        passing = [env.removesuffix("-v0") for env in ran if gain_holds(per_family[env])]
        needed = FAMILIES_NEEDED[condition]
        ok = len(passing) >= needed
        text = (
            f"- `{condition}`: PERIL adapting - frozen within 3 rollouts is >= +{GAIN_BAR * 100:.0f} points with its "
            f"interval above 0 on {len(passing)} of the {len(ran)} families run ({', '.join(passing) or 'none'}; the bar "
            f"is {needed} of {len(FAMILIES)})"
        )
        if condition == "altered":
            reaching = []
            for env in WITHIN_10_FAMILIES:
                values = scores(per_family[env], "adaptive", 10)
                rate = None if values is None else float(values.mean())
                reaching.append((env, rate))
                ok = ok and rate is not None and rate >= WITHIN_10_BAR
            text += "; within 10 rollouts " + ", ".join(
                f"{env.removesuffix('-v0')} {NOT_RUN if rate is None else f'{rate * 100:.0f}%'}" for env, rate in reaching
            )
            text += f" (the bar is {WITHIN_10_BAR * 100:.0f}% on each)"
        held[condition] = ok and len(ran) == len(FAMILIES)
        out.append(text + (": holds." if held[condition] else ": does not hold."))
    claim = all(held.values())
    out.append(
        '- The paper\'s claim "PERIL updates its belief from its own rollouts" '
        + ("holds on these runs." if claim else "does not hold on these runs: it needs both bars above on every family.")
    )
    return [*out, ""]


def beyond_section(groups: dict[Group, list[Run]]) -> list[str]:
    out = [
        "## Beyond the demonstrations",
        "",
        "The meta-test conditions where the demonstrations do not show the task as it is (`sb3_peril/"
        'meta_test_conditions.py`, README "Meta-test conditions"): `altered`, demonstrations of the task moved after '
        "the fact; `truncated`, demonstrations cut before their first rewarded row. A Key2D rollout counts as solved "
        f"only when its success holds for {HOLD_STEPS} consecutive steps (its handle can be swept past alpha), for every "
        "method alike; another family's at its first success. Cells: mean over seeds and test tasks with its 95% "
        "stratified-bootstrap interval (rliable).",
        "",
    ]
    if not any(runs_under(groups, env, "peril", c) for env in FAMILIES for c in CONDITIONS):
        return [*out, f"No run under these conditions yet: {NOT_RUN}.", ""]
    out += verdicts(groups)
    for condition in CONDITIONS:
        out += [f"### `{condition}`", ""]
        for n in (3, 10):
            out += condition_table(groups, condition, n)
        out += [f"![success against the rollout, {condition}]({FIGURES}/beyond_{condition}.png)", ""]
    return out


def per_rollout(runs: Sequence[ConditionRows], part: str) -> np.ndarray | None:
    """``[rollouts, 3]``: the mean success at each rollout index and its interval, over seeds x tasks."""
    values = [r.rows[part]["per_task_success_per_rollout"] for r in runs if part in r.rows]
    if not values or len(values) < len(runs):
        return None
    matrix = np.asarray(values, dtype=np.float64)  # [seeds, tasks, rollouts]
    return np.array([estimate(matrix[:, :, j]) for j in range(matrix.shape[2])])


def write_beyond_figures(groups: dict[Group, list[Run]], folder: Path) -> list[Path]:
    """``beyond_<condition>.png`` for each condition with runs: success against the rollout index per family,
    PERIL adapting, frozen and oracle (band: the 95% interval, drawn with 2 seeds or more)."""
    from .figures import _pyplot, _save

    written = []
    for condition in CONDITIONS:
        per_family = {env: runs_under(groups, env, "peril", condition) for env in FAMILIES}
        if not any(per_family.values()):
            continue
        plt = _pyplot()
        fig, axes = plt.subplots(1, len(FAMILIES), figsize=(3.6 * len(FAMILIES), 3.3), squeeze=False)
        for ax, (env, runs) in zip(axes.flat, per_family.items()):
            for i, (label, part) in enumerate((("adapting", "adaptive"), ("frozen", "frozen"), ("oracle", "oracle"))):
                line = per_rollout(runs, part) if runs else None
                if line is None:
                    continue
                x = np.arange(1, len(line) + 1)
                ax.plot(x, line[:, 0], color=f"C{i}", marker="o", markersize=3, label=f"{label} ({len(runs)} seeds)")
                if not np.isnan(line[:, 1]).any():
                    ax.fill_between(x, line[:, 1], line[:, 2], color=f"C{i}", alpha=0.2)
            ax.set_title(f"{env.removesuffix('-v0')}, {condition}")
            ax.set_xlabel("rollout")
            ax.set_ylim(-0.02, 1.02)
            ax.grid(alpha=0.3)
            if runs:
                ax.legend(fontsize=7)
            else:
                ax.text(0.5, 0.5, NOT_RUN, ha="center", va="center", transform=ax.transAxes)
        axes.flat[0].set_ylabel("success rate")
        written.append(_save(plt, fig, folder / f"beyond_{condition}.png"))
    return written
