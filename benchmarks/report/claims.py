"""The plain-words section of ``benchmarks/RESULTS.md``: where our numbers differ from the paper's and why, each
sentence generated from the numbers (the paper's claims checked one by one: holds, holds in part, does not hold, or
cannot be checked yet because its runs are not run yet)."""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from bench_learning import budget_config

from .latents import mean_clustering, silhouette_words
from .runs import (
    DEFAULT_K,
    FAMILIES,
    HELD_OUT,
    K_ENVS,
    K_VALUES,
    LABELS,
    MULTI,
    Group,
    Run,
    cell,
    common_seed_matrix,
    estimate,
    held_out_tag,
    k_tag,
    matrix,
    paired,
    rounded,
)
from .tables import PAPER_TABLE1

#: the families where the paper finds the auxiliary module helps most (4.1: the agent must explore efficiently), and
#: those where a few contact-rich interactions decipher the task and it helps less
EXPLORATION = ("Peg2D-v0", "Reach2D-v0", "Reach3D-v0")
CONTACT = ("Stick2D-v0", "Key2D-v0")
#: the zero-shot rate a family needs for the zero-shot claim (with the interval above Noisy-BC's)
ZERO_SHOT_BAR = 0.5
#: a success rate from which a method has no room left to improve
CEILING = 0.95
#: a difference of success rates under which two final levels count as the same
SAME_LEVEL = 0.05
#: the paper's Table 1 order by K-Mean, best first
PAPER_ORDER = ("peril_a", "peril", "metail", "noisy_bc", "pearl")


def diffs(groups: dict[Group, list[Run]], a: str, b: str, envs: Sequence[str]) -> list[tuple[str, np.ndarray]]:
    """``a - b`` success within 3, paired per seed and task, on each family both ran."""
    out = []
    for env in envs:
        d = paired(groups.get((env, a, ""), []), groups.get((env, b, ""), []), "within_3")
        if d is not None:
            out.append((env, d))
    return out


def above(low: float) -> bool:
    """An interval's lower bound above 0 (with one seed there is no interval, so nothing is above)."""
    return not np.isnan(low) and low > 0


def families(n: int) -> str:
    return f"{n} famil{'y' if n == 1 else 'ies'}"


def verdict(n_yes: int, n_run: int, n_expected: int) -> str:
    if n_run == 0:
        return "cannot be checked yet"
    if n_yes == n_run:
        return "holds" if n_run == n_expected else f"holds so far (on the {n_run} of {families(n_expected)} run)"
    return "does not hold" if n_yes == 0 else f"holds on {n_yes} of {families(n_run)} only"


def diff_list(items: Sequence[tuple[str, np.ndarray]]) -> str:
    return "; ".join(f"{env} {cell(d, signed=True)}" for env, d in items)


def ahead_claim(groups: dict[Group, list[Run]], baseline: str) -> str:
    """PERIL against one baseline, family by family."""
    items = diffs(groups, "peril", baseline, FAMILIES)
    name = f"PERIL ahead of {LABELS[baseline]}"
    if not items:
        absent = _absent(groups, ["peril", baseline])
        return f"- **{name}** (4.1, Table 1): cannot be checked yet: no family has both runs ({absent})."
    means = [estimate(d) for _, d in items]
    ahead, clear = sum(m > 0 for m, _, _ in means), sum(above(lo) for _, lo, _ in means)
    return (
        f"- **{name}** (4.1, Table 1): {verdict(clear, len(items), len(FAMILIES))}. PERIL is ahead of "
        f"{LABELS[baseline]} in success within 3 rollouts with the interval of the difference above 0 on {clear} of "
        f"{families(len(items))} (ahead in the mean on {ahead}): {diff_list(items)}."
    )


def _absent(groups: dict[Group, list[Run]], methods: Sequence[str], envs: Sequence[str] = FAMILIES) -> str:
    """``not run yet: PERIL on A, B; PERIL-A on C`` for the methods' main runs missing on ``envs``."""
    missing = [(m, [e for e in envs if (e, m, "") not in groups]) for m in methods]
    text = "; ".join(f"{LABELS[m]} on {', '.join(es)}" for m, es in missing if es)
    return f"not run yet: {text}" if text else "every run present"


def pearl_claim(groups: dict[Group, list[Run]]) -> str:
    """PEARL (no demonstrations) the weakest method on each family."""
    lowest, run_on = [], 0
    for env in FAMILIES:
        others = [m for m in PAPER_ORDER if m != "pearl" and groups.get((env, m, ""))]
        gaps = [paired(groups.get((env, m, ""), []), groups.get((env, "pearl", ""), []), "within_3") for m in others]
        if not groups.get((env, "pearl", "")) or not others or any(g is None for g in gaps):
            continue
        run_on += 1
        lowest += [env] if all(above(estimate(g)[1]) for g in gaps if g is not None) else []
    head = "- **PEARL, without demonstrations, is the weakest** (4.1)"
    if not run_on:
        return f"{head}: cannot be checked yet (no family has PEARL and another method on a common seed)."
    text = (
        f"every other method run is ahead of PEARL in success within 3 rollouts, with the interval of the difference "
        f"above 0, on {len(lowest)} of {families(run_on)}"
    )
    return f"{head}: {verdict(len(lowest), run_on, len(FAMILIES))}: {text}."


#: the linear probe of Key2D's latents (``benchmarks/probes/probe_latents.py``) behind the cause of PERIL-A's loss there
KEY2D_PROBE = Path(__file__).resolve().parents[1] / "results" / "learning_validation" / "peril_a_key2d" / "probe.txt"


def probe_sentence(path: Path = KEY2D_PROBE) -> str:
    """The cause of PERIL-A's Key2D figures, from the committed probe's table (empty without it): the R^2 range of
    alpha read from each variant's latents."""
    if not path.is_file():
        return ""
    alpha: dict[str, list[float]] = {}
    lines = [line for line in path.read_text().splitlines() if line.startswith("| ") and not line.startswith("| ---")]
    header = [cell.strip() for cell in lines[0].strip("|").split("|")]
    for line in lines[1:]:
        cells = [cell.strip() for cell in line.strip("|").split("|")]
        alpha.setdefault(cells[header.index("variant")], []).append(float(cells[header.index("alpha")]))
    if not {"peril", "peril_a"} <= set(alpha):
        return ""

    def span(values: list[float]) -> str:
        return f"{min(values):.2f} to {max(values):.2f}"

    return (
        f" Why on Key2D (validation tasks, `{path.parent.relative_to(path.parents[2])}/`): a linear probe reads alpha "
        f"from PERIL's latent with R^2 {span(alpha['peril'])} and from PERIL-A's with {span(alpha['peril_a'])}; the "
        "auxiliary loss trains the latent towards the task descriptor, the goal position alone (the paper's A.3), and "
        "the handle's angle is lost."
    )


def auxiliary_claim(groups: dict[Group, list[Run]]) -> str:
    """PERIL-A against PERIL, family by family: ahead (interval above 0) on every exploration family, and not ahead
    on the contact-rich ones."""
    explore, contact = diffs(groups, "peril_a", "peril", EXPLORATION), diffs(groups, "peril_a", "peril", CONTACT)
    head = (
        "- **The auxiliary module (PERIL-A) helps most where the agent must explore (Peg2D, Reach2D, Reach3D), less on "
        "Stick2D and Key2D** (4.1)"
    )
    if not explore or not contact:
        return f"{head}: cannot be checked yet ({_absent(groups, ['peril', 'peril_a'])})."
    helps = [env for env, d in explore if above(estimate(d)[1])]
    not_more = [env for env, d in contact if not above(estimate(d)[1])]
    complete = len(explore) == len(EXPLORATION) and len(contact) == len(CONTACT)
    if len(helps) == len(explore) and len(not_more) == len(contact):
        state = "holds" if complete else "holds so far"
    else:
        state = "does not hold" if not helps else "holds in part"
    worse = [env for env, d in [*explore, *contact] if estimate(d)[2] < 0]
    return (
        f"{head}: {state}. PERIL-A - PERIL, success within 3, interval above 0 on {len(helps)} of the "
        f"{families(len(explore))} of exploration ({diff_list(explore)}) and on {len(contact) - len(not_more)} of the "
        f"{families(len(contact))} of contact ({diff_list(contact)})"
        + (f"; PERIL-A is worse than PERIL, interval below 0, on {', '.join(worse)}." if worse else ".")
        + (probe_sentence() if "Key2D-v0" in worse else "")
    )


def order_claim(groups: dict[Group, list[Run]]) -> str:
    """The paper's methods (the baselines as tuned) ordered by K-Mean (capped) over the families, against the paper's
    order."""
    means = {}
    for method in PAPER_ORDER:
        per_family = [groups.get((env, method, ""), []) for env in FAMILIES]
        scores = common_seed_matrix(per_family, "k_capped") if all(per_family) else None
        if scores is not None:
            means[method] = estimate(scores)[0]
    if len(means) < 2:
        return f"- **Table 1's order** (K-Mean): cannot be checked yet ({_absent(groups, PAPER_ORDER)})."
    ours = sorted(means, key=lambda m: (means[m], m))
    paper = [m for m in PAPER_ORDER if m in means]
    steps = [(a, b, order_gap(groups, a, b)) for a, b in itertools.pairwise(paper)]
    separated = [(a, b) for a, b, gap in steps if gap is not None and above(estimate(gap)[1])]
    same = len(separated) == len(steps)
    text = " < ".join(f"{LABELS[m]} {means[m]:.2f}" for m in ours)
    state = ("holds" if len(means) == len(PAPER_ORDER) else "holds so far") if same else "does not hold"
    state += (
        f" ({len(separated)} of the {len(steps)} steps of the paper's order have an interval of the K-Mean difference "
        "above 0: "
        + "; ".join(f"{LABELS[b]} - {LABELS[a]} {cell(gap, percent=False, signed=True)}" for a, b, gap in steps)
        + ")"
    )
    n_paper = len(PAPER_ORDER)
    scope = "" if len(means) == n_paper else f", among the {len(means)} of {n_paper} methods run on every family"
    against = ", ".join(f"{LABELS[m]} {means[m]:.2f} against {PAPER_TABLE1[m][1]}" for m in ours)
    return (
        f"- **Table 1's order** (K-Mean, lower is better: {' < '.join(LABELS[m] for m in paper)}{scope}): {state}. "
        f"Ours, K-Mean (capped) over the five families: {text}. Against the paper's K-Mean: {against} (ours is capped "
        "at n_rollouts and measured at a smaller budget)."
    )


def order_gap(groups: dict[Group, list[Run]], better: str, worse: str) -> np.ndarray | None:
    """``worse - better`` K-Mean (capped), paired per seed and task, over the five families (on the seeds both ran on
    every family)."""
    per_family = [groups.get((env, m, ""), []) for m in (better, worse) for env in FAMILIES]
    seeds = set.intersection(*({r.seed for r in runs} for runs in per_family)) if all(per_family) else set()
    if not seeds:
        return None
    a = common_seed_matrix([[r for r in groups[(env, better, "")] if r.seed in seeds] for env in FAMILIES], "k_capped")
    b = common_seed_matrix([[r for r in groups[(env, worse, "")] if r.seed in seeds] for env in FAMILIES], "k_capped")
    return None if a is None or b is None else b - a


def zero_shot_claim(groups: dict[Group, list[Run]]) -> str:
    """PERIL's zero-shot rate, family by family: at least :data:`ZERO_SHOT_BAR`, and above Noisy-BC's with the
    interval of the paired difference above 0."""
    head = f"- **PERIL is capable of zero-shot adaptation** (Table 1, K-Min 0; here: >= {100 * ZERO_SHOT_BAR:.0f}% zero-shot"
    head += " on a family, above Noisy-BC with the interval)"
    parts, good = [], []
    for env in FAMILIES:
        peril, bc = groups.get((env, "peril", ""), []), groups.get((env, "noisy_bc", ""), [])
        gap = paired(peril, bc, "zero_shot") if peril and bc else None
        if gap is None:
            continue
        level = estimate(matrix(peril, "zero_shot"))[0]
        good += [env] if level >= ZERO_SHOT_BAR and above(estimate(gap)[1]) else []
        parts.append(f"{env} {100 * level:.0f}%, - Noisy-BC {cell(gap, signed=True)}")
    if not parts:
        return f"{head}: cannot be checked yet ({_absent(groups, ['peril', 'noisy_bc'])})."
    return f"{head}: {verdict(len(good), len(parts), len(FAMILIES))}. Zero-shot: {'; '.join(parts)}."


def exploration_claim(groups: dict[Group, list[Run]]) -> str:
    """What updating the posterior from the agent's own rollouts adds (frozen-posterior ablation)."""
    per_family = [groups.get((env, "peril", ""), []) for env in FAMILIES]
    head = "- **PERIL updates its task belief from its own rollouts** (3.3, posterior sampling during adaptation)"
    if not any(per_family):
        return f"{head}: cannot be checked yet ({_absent(groups, ['peril'])})."
    present = [runs for runs in per_family if runs]
    adaptive, frozen = common_seed_matrix(present, "within_3"), common_seed_matrix(present, "within_3", "frozen")
    if adaptive is None or frozen is None:
        return f"{head}: cannot be checked yet (no seed common to the families run)."
    mean, low, _ = estimate(adaptive - frozen)
    if estimate(frozen)[0] >= CEILING:
        state = "cannot be seen here: the demonstrations alone already solve nearly every trial"
    else:
        state = ("holds" if low > 0 else "holds in the mean only" if mean > 0 else "does not hold") + " at our budget"
    return (
        f"{head}, with demonstrations of the test task: {state}. Adaptive - frozen success within 3 over the "
        f"{families(len(present))} run: {cell(adaptive - frozen, signed=True)} (with the frozen posterior the "
        f"demonstrations alone give {cell(frozen)}). Where the demonstrations are altered or cut short, the section "
        '"Beyond the demonstrations" judges it.'
    )


def multi_claims(groups: dict[Group, list[Run]]) -> list[str]:
    """Multi2D: clustering of PERIL's latents against MetaIL's, and PERIL-A against PERIL."""
    peril, metail = groups.get((MULTI, "peril", ""), []), groups.get((MULTI, "metail", ""), [])
    head = "- **PERIL's adaptation latents cluster by family, MetaIL's do not** (Figure 5)"
    cp, cm = mean_clustering(peril), mean_clustering(metail)
    if cp is None or cm is None:
        missing = [LABELS[m] for m, c in (("peril", cp), ("metail", cm)) if c is None]
        out = [f"{head}: cannot be checked yet (Multi2D runs with latents not run yet for {', '.join(missing)})."]
    else:
        holds = cp.silhouette > cm.silhouette and cp.silhouette > 0.25 and cm.silhouette <= 0.25
        state = "holds" if holds else ("holds in the ordering only" if cp.silhouette > cm.silhouette else "does not hold")
        out = [
            f"{head}: {state}. Silhouette by family: PERIL {cp.silhouette:.2f} ({silhouette_words(cp.silhouette)}), "
            f"MetaIL {cm.silhouette:.2f} ({silhouette_words(cm.silhouette)}); nearest-neighbour family accuracy PERIL "
            f"{100 * cp.nn_accuracy:.0f}%, MetaIL {100 * cm.nn_accuracy:.0f}% (chance {100 * cp.chance:.0f}%)."
        ]
    d = paired(peril, metail, "within_3")
    head = "- **PERIL generalises across the task families, ahead of MetaIL on Multi2D** (Figure 5)"
    if d is None:
        out.append(f"{head}: cannot be checked yet (Multi2D PERIL and MetaIL runs not run yet).")
    else:
        state = "holds" if above(estimate(d)[1]) else "does not hold"
        out.append(f"{head}: {state}. PERIL - MetaIL on Multi2D, success within 3: {cell(d, signed=True)}.")
    d = paired(groups.get((MULTI, "peril_a", ""), []), peril, "within_3")
    head = "- **The auxiliary module adds little on Multi2D** (4.2)"
    if d is None:
        out.append(f"{head}: cannot be checked yet (Multi2D PERIL and PERIL-A runs not run yet).")
    else:
        _, low, high = estimate(d)
        single = diffs(groups, "peril_a", "peril", FAMILIES)
        avg = float(np.mean([estimate(x)[0] for _, x in single])) if single else float("nan")
        # it adds little when the interval of its difference is not above 0 (one seed has no interval); an interval
        # below 0 means it does harm, which is more than the paper says
        state = (
            "cannot be told from one seed"
            if np.isnan(low)
            else "does not hold"
            if low > 0
            else "holds, and more: PERIL-A is worse than PERIL there"
            if high < 0
            else "holds"
        )
        out.append(
            f"{head}: {state}. PERIL-A - PERIL on Multi2D, success within 3: {cell(d, signed=True)}"
            + (f" (against {rounded(100 * avg)} points on average over the single families)." if single else ".")
        )
    return out


def rate(runs: Sequence[Run]) -> float | None:
    """Mean success within 3 of a group's runs; ``None`` without runs."""
    scores = common_seed_matrix([runs], "within_3") if runs else None
    return None if scores is None else estimate(scores)[0]


def held_out_claims(groups: dict[Group, list[Run]]) -> list[str]:
    """PERIL meta-trained without a family against PERIL trained on it, with Noisy-BC as the floor."""
    out = []
    for family in HELD_OUT:
        held, own = groups.get((MULTI, "peril", held_out_tag(family)), []), groups.get((f"{family}-v0", "peril", ""), [])
        head = f"- **PERIL adapts to a family held out of meta-training ({family})** (Figure 6)"
        bc = groups.get((f"{family}-v0", "noisy_bc", ""), [])
        held_rate, floor = rate(held), paired(held, bc, "within_3") if held and bc else None
        if held_rate is None or not own or floor is None:
            out.append(f"{head}: cannot be checked yet (held-out, in-family PERIL or Noisy-BC runs not run yet).")
            continue
        state = "holds" if above(estimate(floor)[1]) else "does not hold"
        out.append(
            f"{head}: {state}. Within 3 on {family}'s test tasks: held out {100 * held_rate:.0f}%, held-out - Noisy-BC "
            f"{cell(floor, signed=True)}, held-out - in-family {cell(paired(held, own, 'within_3'), signed=True)}."
        )
    return out


def along_curve(runs: Sequence[Run]) -> float:
    """Mean over runs of success within 3 averaged along each run's curve."""
    return float(np.mean([np.mean([p["success_after_3"] for p in r.record["curve"]]) for r in runs]))


def k_claims(groups: dict[Group, list[Run]]) -> list[str]:
    """More demonstrations: slightly better sample efficiency, same final level (4.3). The final level counts as the
    same when the interval of its difference holds 0 or the difference is under :data:`SAME_LEVEL`."""
    lo_k, hi_k = min(K_VALUES), max(K_VALUES)
    head = f"- **More demonstrations (k = {lo_k} to {hi_k}) improve sample efficiency slightly, not the final level** (4.3)"
    parts, same_final, faster = [], [], []
    for env in K_ENVS:
        low, high = groups.get((env, "peril", k_tag(lo_k)), []), groups.get((env, "peril", k_tag(hi_k)), [])
        d = paired(high, low, "within_3")
        if d is None:
            continue
        mean, lo, hi = estimate(d)
        same_final.append(lo <= 0 <= hi or abs(mean) < SAME_LEVEL)
        faster.append(along_curve(high) - along_curve(low))
        parts.append(
            f"{env}: final within 3, k={hi_k} - k={lo_k} {cell(d, signed=True)}; "
            f"along the curve {rounded(100 * faster[-1])} points"
        )
    if not parts:
        missing = f"k = {lo_k} and k = {hi_k} runs not run yet; k = {DEFAULT_K} are the main runs"
        return [f"{head}: cannot be checked yet ({missing})."]
    final = "the same final level" if all(same_final) else "not the same final level"
    efficiency = "better along the curve" if all(f > 0 for f in faster) else "not better along the curve"
    state = "holds" if all(same_final) and all(f > 0 for f in faster) else "does not hold"
    scope = "" if len(parts) == len(K_ENVS) else f" so far (on {len(parts)} of {families(len(K_ENVS))})"
    return [f"{head}: {state}{scope}: {final}, {efficiency}. {'; '.join(parts)}."]


def budget_sentence(groups: dict[Group, list[Run]]) -> str:
    """How far the runs' budget is from the paper's (from the runs' configs and hyperparams/peril.yml)."""
    trained = [
        r for (_, method, _), runs in groups.items() if method != "noisy_bc" for r in runs if "num_timesteps" in r.record
    ]
    if not trained:
        return "No meta-trained run yet, so nothing to compare with the paper's budget."
    paper = budget_config(FAMILIES[0], "peril", "paper")
    steps = sorted({int(r.record["num_timesteps"]) for r in trained})
    cfg = trained[0].record["config"]
    updates = sorted({int(r.record["config"]["n_epochs"]) * int(r.record["config"]["gradient_steps"]) for r in trained})
    return (
        f"Every run here is at the `{trained[0].record['budget']}` budget: a run collects "
        f"{' or '.join(f'{s:,}' for s in steps)} environment transitions ({100 * steps[0] / paper['n_timesteps']:.3g}% of "
        f"the paper budget's {paper['n_timesteps']:,}) and makes {' or '.join(f'{u:,}' for u in updates)} updates of "
        f"{cfg['meta_batch_size']} tasks x {cfg['batch_size']} (the paper's: {paper['n_epochs'] * paper['gradient_steps']:,} "
        f"of {paper['meta_batch_size']} x {paper['batch_size']}), on {cfg['n_train_tasks']} training tasks (the paper's "
        f"{paper['n_train_tasks']}). Each test task gets {trained[0].record['n_trials']} trials of "
        f"{trained[0].record['n_rollouts']} rollouts.{temperature_sentence(trained)} The paper's numbers come from its "
        "full budget; differences below are first of all differences of budget, and a claim that does not hold here may "
        "hold at the paper's."
    )


def temperature_sentence(runs: Sequence[Run]) -> str:
    """Where the budget's entropy temperature differs between families (every method of a family has the same), the
    families and their values; empty where it is one value."""
    by_env: dict[str, set[str]] = {}
    for run in runs:
        by_env.setdefault(run.record["env"], set()).add(str(run.record["config"].get("ent_coef")))
    values = sorted({v for vs in by_env.values() for v in vs}, key=lambda v: -sum(v in vs for vs in by_env.values()))
    if len(values) <= 1:
        return ""
    common = values[0]
    others = [f"{env} {'/'.join(sorted(vs))}" for env, vs in sorted(by_env.items()) if vs != {common}]
    return (
        f" SAC's entropy temperature is {common} for every method of a family except {', '.join(others)} (the budget's file)."
    )


def claims_section(groups: dict[Group, list[Run]]) -> list[str]:
    out = ["## Where ours differs from the paper", "", budget_sentence(groups), ""]
    out += [ahead_claim(groups, b) for b in ("metail", "noisy_bc", "pearl")]
    out += [pearl_claim(groups), auxiliary_claim(groups), order_claim(groups), zero_shot_claim(groups)]
    out += [exploration_claim(groups), *multi_claims(groups), *held_out_claims(groups), *k_claims(groups)]
    return [*out, ""]
