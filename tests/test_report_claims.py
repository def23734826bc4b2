"""``benchmarks/report/claims.py``: every verdict needs an interval that excludes the alternative. For each claim a
synthetic sweep makes it hold, and one where the point means still agree with the paper but the intervals do not
makes it fail (the old rules, point means, would have said it holds)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
from report.claims import (
    ahead_claim,
    auxiliary_claim,
    exploration_claim,
    held_out_claims,
    k_claims,
    multi_claims,
    order_claim,
    pearl_claim,
    zero_shot_claim,
)
from report.runs import FAMILIES, K_ENVS, MULTI, Group, Run, group_runs, held_out_tag, k_tag

N_TASKS, N_TRIALS, N_ROLLOUTS, SEEDS = 10, 5, 10, (0, 1, 2)


#: per seed (rows) and task, differences whose mean is +2 points but whose interval holds 0: the stratified bootstrap
#: resamples the seeds of each task, so the seeds must disagree
CLOSE = np.zeros((len(SEEDS), N_TASKS))
CLOSE[0, :6], CLOSE[1, :5], CLOSE[2, :2] = 0.2, -0.2, 0.2


def part(zero: np.ndarray, within_3: np.ndarray) -> dict[str, Any]:
    """Rows whose tasks have these zero-shot and within-3 rates (multiples of 1/5): the first trials solved at once,
    the next at rollout 2, the others at rollout 6."""
    k_shots = []
    for z, w in zip(zero, within_3):
        n_zero, n_within = round(z * N_TRIALS), round(max(w, z) * N_TRIALS)
        k_shots.append([0] * n_zero + [2] * (n_within - n_zero) + [6] * (N_TRIALS - n_within))
    k = np.asarray(k_shots, dtype=float)
    return {
        "k_shots": k_shots,
        "per_task_zero_shot": (k == 0).mean(1).tolist(),
        "per_task_success_after_3": (k < 3).mean(1).tolist(),
        "zero_shot_rate": float((k == 0).mean()),
        "success_after_3": float((k < 3).mean()),
    }


Levels = dict[tuple[str, str], tuple[Any, Any]]


def make(levels: Levels, tag: str = "") -> list[Run]:
    """Runs of every seed for ``(env, method): (zero-shot, within 3)``, each a rate or a per-task array."""
    runs = []
    for (env, method), (zero, within_3) in levels.items():
        z, w = np.broadcast_to(zero, (len(SEEDS), N_TASKS)), np.broadcast_to(within_3, (len(SEEDS), N_TASKS))
        for seed in SEEDS:
            record = {"env": env, "method": method, "seed": seed, "budget": "cpu", "n_rollouts": N_ROLLOUTS}
            record.update(adaptive=part(z[seed], w[seed]), frozen=part(z[seed], w[seed]))
            runs.append(Run(f"{env}_{method}{tag}_s{seed}_cpu", record))
    return runs


def groups_of(levels: Levels) -> dict[Group, list[Run]]:
    return group_runs(make(levels))


def every(method: str, zero: Any, within_3: Any) -> Levels:
    return {(env, method): (zero, within_3) for env in FAMILIES}


def test_ahead_needs_the_interval_above_zero() -> None:
    clear = groups_of({**every("peril", 0.8, 0.9), **every("metail", 0.2, 0.3)})
    assert ": holds. " in ahead_claim(clear, "metail")
    close = ahead_claim(groups_of({**every("peril", 0.2, 0.4 + CLOSE), **every("metail", 0.2, 0.4)}), "metail")
    assert "(ahead in the mean on 5)" in close and ": does not hold. " in close


def test_pearl_weakest_needs_every_other_method_clearly_ahead() -> None:
    clear = groups_of({**every("peril", 0.8, 0.9), **every("metail", 0.2, 0.4), **every("pearl", 0.0, 0.05)})
    assert ": holds: " in pearl_claim(clear)
    close = groups_of({**every("peril", 0.8, 0.9), **every("metail", 0.2, 0.4 + CLOSE), **every("pearl", 0.2, 0.4)})
    assert ": does not hold: " in pearl_claim(close)  # PEARL lowest in the mean everywhere, not clearly


def test_the_auxiliary_claim_is_judged_family_by_family() -> None:
    exploration = ("Peg2D-v0", "Reach2D-v0", "Reach3D-v0")
    helps = {(e, "peril_a"): (0.4, 0.9 if e in exploration else 0.6) for e in FAMILIES}
    assert ": holds. " in auxiliary_claim(groups_of({**every("peril", 0.4, 0.6), **helps}))
    # the means still favour exploration (Reach3D +40 against Key2D -40 and 0 elsewhere), but only one family helps
    hides = {(e, "peril_a"): (0.0, {"Reach3D-v0": 0.9, "Key2D-v0": 0.1}.get(e, 0.5)) for e in FAMILIES}
    text = auxiliary_claim(groups_of({**every("peril", 0.0, 0.5), **hides}))
    assert ": holds in part. " in text and "worse than PERIL, interval below 0, on Key2D-v0" in text


def test_the_order_needs_each_step_separated() -> None:
    levels = {"peril_a": (0.9, 0.95), "peril": (0.7, 0.85), "metail": (0.2, 0.5), "noisy_bc": (0.1, 0.3), "pearl": (0.0, 0.1)}
    apart = {k: v for m, (z, w) in levels.items() for k, v in every(m, z, w).items()}
    assert ": holds (4 of the 4 steps" in order_claim(groups_of(apart))
    # PERIL-A just ahead of PERIL in the mean, not clearly
    touching = {**apart, **every("peril", 0.5, 0.8), **every("peril_a", 0.5, 0.8 + CLOSE)}  # the means' order is kept
    assert ": does not hold (3 of the 4 steps" in order_claim(groups_of(touching))


def test_zero_shot_needs_half_the_trials_and_the_interval_above_noisy_bc() -> None:
    assert ": holds. " in zero_shot_claim(groups_of({**every("peril", 0.8, 0.9), **every("noisy_bc", 0.2, 0.3)}))
    low = zero_shot_claim(groups_of({**every("peril", 0.3, 0.9), **every("noisy_bc", 0.05, 0.3)}))
    assert ": does not hold. " in low  # above 0 (the old rule) and above Noisy-BC, but under 50%
    close = zero_shot_claim(groups_of({**every("peril", 0.6 + CLOSE, 1.0), **every("noisy_bc", 0.6, 0.6)}))
    assert ": does not hold. " in close  # 62% and ahead of Noisy-BC in the mean on every family, not clearly


def test_multi2d_and_held_out_need_the_interval() -> None:
    def claims(peril: Any, other: float) -> tuple[str, str]:
        runs = make({(MULTI, "peril"): (0.0, peril), (MULTI, "metail"): (0.0, other)})
        runs += make({(MULTI, "peril"): (0.0, peril)}, tag=held_out_tag("Stick2D"))
        runs += make({("Stick2D-v0", "peril"): (0.9, 0.9), ("Stick2D-v0", "noisy_bc"): (0.0, other)})
        groups = group_runs(runs)
        ahead = next(line for line in multi_claims(groups) if "ahead of MetaIL on Multi2D" in line)
        return ahead, held_out_claims(groups)[0]

    ahead, held = claims(0.8, 0.2)
    assert ": holds. " in ahead and ": holds. " in held
    ahead, held = claims(0.4 + CLOSE, 0.4)
    assert ": does not hold. " in ahead and ": does not hold. " in held


def test_the_auxiliary_claim_on_multi2d_needs_the_interval() -> None:
    def verdict(peril_a: Any) -> str:
        groups = groups_of({(MULTI, "peril"): (0.0, 0.6), (MULTI, "peril_a"): (0.0, peril_a)})
        return next(line for line in multi_claims(groups) if "adds little on Multi2D" in line)

    assert ": holds. " in verdict(0.6 + CLOSE)  # within noise of PERIL: adds little
    assert ": does not hold. " in verdict(0.9)  # clearly ahead: it adds a lot
    assert ": holds, and more: " in verdict(0.2)  # clearly behind


def test_the_exploration_claim_needs_adaptive_clearly_above_frozen() -> None:
    def verdict(adaptive: Any, frozen: Any) -> str:
        runs = make(every("peril", 0.0, adaptive))
        for run in runs:
            run.record["frozen"] = part(np.zeros(N_TASKS), np.broadcast_to(frozen, (len(SEEDS), N_TASKS))[run.seed])
        return exploration_claim(group_runs(runs))

    assert ": holds at our budget. " in verdict(0.8, 0.4)
    assert ": holds in the mean only at our budget. " in verdict(0.4 + CLOSE, 0.4)  # +2 points, interval holds 0
    assert ": does not hold at our budget. " in verdict(0.4, 0.6)
    assert ": cannot be seen here: " in verdict(1.0, 1.0)  # the demonstrations alone solve every trial


def test_the_k_claim_needs_the_same_final_level_and_a_better_curve() -> None:
    def verdict(final_high: Any, curve_gain: float) -> str:
        runs = []
        for k, final, along in ((1, 0.6, 0.5), (5, final_high, 0.5 + curve_gain)):
            made = make({(env, "peril"): (0.0, final) for env in K_ENVS}, tag=k_tag(k))
            for run in made:
                run.record["curve"] = [{"success_after_3": along}, {"success_after_3": along}]
            runs += made
        return k_claims(group_runs(runs))[0]

    assert ": holds: the same final level, better along the curve. " in verdict(0.6 + CLOSE, 0.1)
    assert ": does not hold: not the same final level, " in verdict(0.9, 0.1)  # k = 5 ends clearly higher
    assert ": does not hold: the same final level, not better along the curve. " in verdict(0.6, -0.1)


def test_the_budget_sentence_names_a_family_with_its_own_entropy_temperature() -> None:
    from report.claims import temperature_sentence

    levels = {("Peg2D-v0", "peril"): (0.5, 0.8), ("Reach2D-v0", "peril"): (0.5, 0.8), ("Key2D-v0", "peril"): (0.5, 0.8)}
    runs = make({**levels, ("Key2D-v0", "metail"): (0.1, 0.2)})
    for run in runs:
        run.record["config"] = {"ent_coef": 0.03 if run.record["env"] == "Key2D-v0" else 0.1}
    assert temperature_sentence(runs) == (
        " SAC's entropy temperature is 0.1 for every method of a family except Key2D-v0 0.03 (the budget's file)."
    )
    for run in runs:
        run.record["config"]["ent_coef"] = 0.1
    assert temperature_sentence(runs) == ""


def test_the_probe_sentence_reads_alpha_per_variant(tmp_path: Path) -> None:
    from report.claims import probe_sentence

    folder = tmp_path / "results" / "learning_validation" / "peril_a_key2d"
    folder.mkdir(parents=True)
    rows = ["| model | variant | goal_0 | alpha |", "| --- | --- | --- | --- |"]
    rows += ["| a.zip | peril | 0.9 | 0.95 |", "| b.zip | peril | 0.8 | 0.90 |", "| c.zip | peril_a | 0.99 | -0.02 |"]
    (folder / "probe.txt").write_text("command: ...\n" + "\n".join(rows) + "\n")
    text = probe_sentence(folder / "probe.txt")
    assert "PERIL's latent with R^2 0.90 to 0.95 and from PERIL-A's with -0.02 to -0.02" in text
    assert probe_sentence(folder / "absent.txt") == ""
