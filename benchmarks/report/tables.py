"""The tables of ``benchmarks/RESULTS.md``: Table 1 (mean over families and per family), the frozen-posterior
ablation, Multi2D (Figure 5), out-of-family (Figure 6) and the k study (Figure 7).

Every interval is a 95% stratified bootstrap (rliable) over the ``[seeds x tasks]`` matrix of per-task values (each
task's mean over its trials); over families the matrices of the families stand side by side (every family's tasks,
over the seeds all of them ran), so that each family weighs as much as its test tasks.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .latents import family_rates, first_with_latents, mean_clustering
from .runs import (
    DEFAULT_K,
    FAMILIES,
    HELD_OUT,
    K_ENVS,
    K_VALUES,
    LABELS,
    METHODS,
    MULTI,
    MULTI_METHODS,
    Group,
    Run,
    cell,
    common_seed_matrix,
    held_out_tag,
    k_stat,
    k_tag,
    k_text,
    paired,
)

#: the paper's Table 1 (K-Min, K-Mean, K-Max over all task families)
PAPER_TABLE1 = {
    "pearl": ("7.2", "∞", "∞"),
    "metail": ("1.6", "5.1", "10.2"),
    "peril": ("0", "1.0", "2.7"),
    "peril_a": ("0", "0.9", "3.1"),
    "noisy_bc": ("1.8", "8.4", "12.3"),
}
PAPER_TABLE1["pearl_paper"] = PAPER_TABLE1["pearl"]
FIGURES = "results/figures"
OURS = "K-Min | K-Mean (capped) | K-Mean | K-Max | unsolved | zero-shot | within 3 | seeds"
NOT_RUN = "not run yet"


def seeds_text(runs: Sequence[Run]) -> str:
    return ",".join(str(run.seed) for run in runs)


def ours_cells(per_family: Sequence[Sequence[Run]]) -> str:
    """The cells of :data:`OURS` over the families' runs (one list of runs per family)."""
    k_min = float(np.mean([k_stat(runs, "k_min") for runs in per_family]))
    k_mean = float(np.mean([k_stat(runs, "k_mean") for runs in per_family]))
    k_max = float(np.mean([k_stat(runs, "k_max") for runs in per_family]))
    unsolved = float(np.mean([np.mean([r.record["adaptive"]["unsolved_rate"] for r in runs]) for runs in per_family]))
    seeds = sorted(set.intersection(*({r.seed for r in runs} for runs in per_family)))
    cells = [
        k_text(k_min),
        cell(common_seed_matrix(per_family, "k_capped"), percent=False),
        k_text(k_mean),
        k_text(k_max),
        f"{100 * unsolved:.0f}%",
        cell(common_seed_matrix(per_family, "zero_shot")),
        cell(common_seed_matrix(per_family, "within_3")),
        ",".join(map(str, seeds)),
    ]
    return " | ".join(cells)


def missing_row(label: str, reason: str, n_cells: int) -> str:
    """A table row whose first of ``n_cells`` cells after ``label`` says why the rest are empty."""
    return f"| {label} | {reason} |" + " - |" * (n_cells - 1)


def rate_cells(runs: Sequence[Run]) -> str:
    """The cells ``seeds | zero-shot | within 3 | K-Mean (capped)`` of one group's runs."""
    return (
        f"{seeds_text(runs)} | {cell(common_seed_matrix([runs], 'zero_shot'))} | "
        f"{cell(common_seed_matrix([runs], 'within_3'))} | {cell(common_seed_matrix([runs], 'k_capped'), False)}"
    )


def table1_section(groups: dict[Group, list[Run]]) -> list[str]:
    """Table 1 over the five families beside the paper's, then one table per family."""
    out = [
        "## Table 1: adaptation to the test tasks",
        "",
        "K is the rollout of a trial that first succeeds (0: zero-shot, from the demonstrations alone). K-Min, K-Mean "
        "and K-Max are each run's minimum, mean and maximum over its trials (every test task x n_trials), averaged over "
        "seeds and then over families. A trial never solved in its n_rollouts rollouts makes K-Mean and K-Max ∞ (as "
        "the paper counts PEARL); K-Mean (capped) counts it as K = n_rollouts, and 'unsolved' is the share of such "
        "trials. Zero-shot: K = 0; within 3: K < 3 (solved in the first 3 rollouts, Figure 4's measure). Intervals: "
        "95% stratified bootstrap (rliable) over [seeds x tasks] of the per-task means over trials. The paper's "
        "columns are marked; every other column is ours. The baselines are as their tuning searches chose them "
        "(`benchmarks/tune.py`, the same number of trials for every method on validation tasks of Peg2D and Key2D: "
        "`benchmarks/results/tuning/`): MetaIL's search chose its recipe as written, so its row is also the recipe as "
        "written; PEARL as written is the paper's recipe beside the tuned one.",
        "",
        "### Mean over the five families",
        "",
        f"| method | paper K-Min | paper K-Mean | paper K-Max | {OURS} |",
        "| --- | --- | --- | --- | " + " | ".join("---" for _ in OURS.split(" | ")) + " |",
    ]
    for method in METHODS:
        per_family = [groups.get((env, method, ""), []) for env in FAMILIES]
        paper = " | ".join(PAPER_TABLE1[method])
        absent = [env for env, runs in zip(FAMILIES, per_family) if not runs]
        if absent:
            out.append(missing_row(f"{LABELS[method]} | {paper}", f"{NOT_RUN} on {', '.join(absent)}", len(OURS.split("|"))))
        else:
            out.append(f"| {LABELS[method]} | {paper} | {ours_cells(per_family)} |")
    out.append("")
    for env in FAMILIES:
        out += [f"### {env}", "", f"| method | {OURS} |", "| --- | " + " | ".join("---" for _ in OURS.split(" | ")) + " |"]
        for method in METHODS:
            runs = groups.get((env, method, ""), [])
            row = ours_cells([runs]) if runs else None
            out.append(f"| {LABELS[method]} | {row} |" if row else missing_row(LABELS[method], NOT_RUN, len(OURS.split("|"))))
        out.append("")
    return out


def frozen_section(groups: dict[Group, list[Run]]) -> list[str]:
    """Success within 3 rollouts adapting against the posterior frozen at the demonstrations (paired per task)."""
    methods = [m for m in METHODS if m != "noisy_bc"]
    out = [
        "## Frozen-posterior ablation",
        "",
        "The same trials with the posterior kept at the demonstrations (no update from the agent's own rollouts): "
        "success within 3 rollouts, adaptive - frozen, paired per task within each run (Noisy-BC never adapts).",
        "",
        "| family | " + " | ".join(LABELS[m] for m in methods) + " |",
        "| --- | " + " | ".join("---" for _ in methods) + " |",
    ]
    for env in [*FAMILIES, "mean over families"]:
        cells = []
        for method in methods:
            envs = FAMILIES if env == "mean over families" else (env,)
            per_family = [groups.get((e, method, ""), []) for e in envs]
            if not all(per_family):
                cells.append(NOT_RUN)
                continue
            adaptive = common_seed_matrix(per_family, "within_3")
            frozen = common_seed_matrix(per_family, "within_3", part="frozen")
            diff = None if adaptive is None or frozen is None else adaptive - frozen
            cells.append(cell(diff, signed=True))
        out.append(f"| {env} | " + " | ".join(cells) + " |")
    return [*out, ""]


def figure4_section(groups: dict[Group, list[Run]]) -> list[str]:
    has_curves = any(tag == "" and env in FAMILIES for env, _, tag in groups)
    out = ["## Figure 4: learning curves", ""]
    if not has_curves:
        return [*out, f"No curves: every family is {NOT_RUN}.", ""]
    return [
        *out,
        "Test-task success within 3 rollouts against the environment transitions collected in meta-training, per "
        "family: mean over seeds, band min-max over seeds; the last point is the final evaluation. Noisy-BC does not "
        "meta-train: its level is drawn flat.",
        "",
        f"![Figure 4]({FIGURES}/fig4_curves.png)",
        "",
    ]


def multi2d_section(groups: dict[Group, list[Run]]) -> list[str]:
    """Multi2D (Figure 5): one agent on the four 2D families; success per family and the latents' clustering."""
    out = [
        "## Multi2D (Figure 5)",
        "",
        "One agent meta-trained on the tasks of the four 2D families. Clustering of the adaptation latents by family "
        "(trial 0 of every test task, every rollout's z): silhouette (-1 to 1, 0.25 or less: no substantial "
        "structure) and nearest-neighbour family accuracy (the nearest z of another test task from the same family; "
        "chance in brackets), mean over seeds.",
        "",
        "| method | seeds | zero-shot | within 3 | K-Mean (capped) | within 3 by family (mean over seeds) | "
        "silhouette | nearest-neighbour family |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for method in MULTI_METHODS:
        runs = groups.get((MULTI, method, ""), [])
        if not runs:
            out.append(missing_row(LABELS[method], NOT_RUN, 7))
            continue
        rates: dict[str, list[float]] = {}
        for run in runs:
            for family, rate in family_rates(run).items():
                rates.setdefault(family, []).append(rate)
        by_family = ", ".join(f"{f} {100 * np.mean(v):.0f}%" for f, v in sorted(rates.items())) or "no latents"
        c = mean_clustering(runs)
        cluster = f"{c.silhouette:.2f} | {100 * c.nn_accuracy:.0f}% ({100 * c.chance:.0f}%)" if c else "- | -"
        out.append(f"| {LABELS[method]} | {rate_cells(runs)} | {by_family} | {cluster} |")
    out.append("")
    if any((MULTI, m, "") in groups for m in MULTI_METHODS):
        out += [f"![Figure 5, curves]({FIGURES}/fig5_multi2d_curves.png)", ""]
    if any(first_with_latents(groups.get((MULTI, m, ""), [])) is not None for m in MULTI_METHODS):
        out += [f"![Figure 5, t-SNE of the adaptation latents]({FIGURES}/fig5_multi2d_tsne.png)", ""]
    return out


def held_out_section(groups: dict[Group, list[Run]]) -> list[str]:
    """Out-of-family (Figure 6): PERIL meta-trained on Multi2D without a family, on that family's test tasks."""
    out = [
        "## Out of family (Figure 6)",
        "",
        "PERIL meta-trained on Multi2D without the held-out family, adapting to that family's own test tasks (the same "
        "tasks and demonstrations as its in-family runs), beside PERIL and Noisy-BC trained on the family itself.",
        "",
        "| held out | run | seeds | zero-shot | within 3 | K-Mean (capped) | within 3, held-out - in-family |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for family in HELD_OUT:
        env = f"{family}-v0"
        held = groups.get((MULTI, "peril", held_out_tag(family)), [])
        own = groups.get((env, "peril", ""), [])
        rows = (
            (f"PERIL on Multi2D without {family}", held),
            (f"PERIL on {env}", own),
            (f"Noisy-BC on {env}", groups.get((env, "noisy_bc", ""), [])),
        )
        for i, (name, runs) in enumerate(rows):
            if not runs:
                out.append(missing_row(f"{family} | {name}", NOT_RUN, 5))
                continue
            diff = cell(paired(held, own, "within_3"), signed=True) if i == 0 and own else "-"
            out.append(f"| {family} | {name} | {rate_cells(runs)} | {diff} |")
    out.append("")
    if any(first_with_latents(groups.get((MULTI, "peril", held_out_tag(f)), [])) is not None for f in HELD_OUT):
        out += [f"![Figure 6, t-SNE of the out-of-family latents]({FIGURES}/fig6_out_of_family_tsne.png)", ""]
    return out


def curve_mean(runs: Sequence[Run]) -> str:
    """Mean over runs of each run's success within 3 averaged along its curve (a sample-efficiency measure)."""
    values = [np.mean([p["success_after_3"] for p in r.record["curve"]]) for r in runs if r.record.get("curve")]
    if not values:
        return "-"
    return f"{100 * np.mean(values):.0f}% (seeds {100 * min(values):.0f}-{100 * max(values):.0f}%)"


def k_section(groups: dict[Group, list[Run]]) -> list[str]:
    """The k study (Figure 7): PERIL with k demonstrations per task."""
    out = [
        "## Number of demonstrations k (Figure 7)",
        "",
        f"PERIL with k demonstrations per task (k = {DEFAULT_K}: the main runs). 'Along the curve': success within 3 "
        "averaged over the curve's evaluations, a measure of sample efficiency; the final columns are the last one.",
        "",
        "| family | k | seeds | zero-shot | within 3 | K-Mean (capped) | within 3 along the curve |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for env in K_ENVS:
        for k in K_VALUES:
            runs = groups.get((env, "peril", k_tag(k)), [])
            if not runs:
                out.append(missing_row(f"{env} | {k}", NOT_RUN, 5))
                continue
            out.append(f"| {env} | {k} | {rate_cells(runs)} | {curve_mean(runs)} |")
    out.append("")
    if any(groups.get((env, "peril", k_tag(k))) for env in K_ENVS for k in K_VALUES):
        out += [f"![Figure 7]({FIGURES}/fig7_k_study.png)", ""]
    return out


#: the bars of a single seed (issue "every family on every seed"): the worst seed's zero-shot and success within 3
WORST_SEED_BARS = (0.5, 0.8)


def seeds_section(groups: dict[Group, list[Run]]) -> list[str]:
    """PERIL and PERIL-A per seed: a user runs one seed, so the worst one is what they get."""
    zs_bar, w3_bar = WORST_SEED_BARS
    out = [
        "## Every family on every seed",
        "",
        "Zero-shot / success within 3 rollouts of each seed (test tasks, %), the mean over seeds and the worst seed "
        f"(the seed with the lowest zero-shot). The bar of one seed: zero-shot >= {zs_bar * 100:.0f}% and within 3 >= "
        f"{w3_bar * 100:.0f}%.",
        "",
        "| method | family | per seed | mean | worst seed | every seed meets the bar |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for method in ("peril", "peril_a"):
        for env in FAMILIES:
            runs = groups.get((env, method, ""), [])
            if not runs:
                out.append(f"| {LABELS[method]} | {env} | {NOT_RUN} | | | |")
                continue
            rates = [
                (run.seed, run.record["adaptive"]["zero_shot_rate"], run.record["adaptive"]["success_after_3"]) for run in runs
            ]
            per_seed = ", ".join(f"s{seed} {zs * 100:.0f}/{w3 * 100:.0f}" for seed, zs, w3 in rates)
            mean = f"{np.mean([r[1] for r in rates]) * 100:.0f}/{np.mean([r[2] for r in rates]) * 100:.0f}"
            seed, zs, w3 = min(rates, key=lambda r: (r[1], r[2]))
            meets = "yes" if zs >= zs_bar and min(r[2] for r in rates) >= w3_bar else "no"
            out.append(f"| {LABELS[method]} | {env} | {per_seed} | {mean} | s{seed} {zs * 100:.0f}/{w3 * 100:.0f} | {meets} |")
    return [*out, ""]
