"""Learning results with the evaluation protocol: meta-train a family x variant x seed at a named budget, then
meta-test on the held-out test tasks.

The protocol: every test task gets ``--n-trials`` independent adaptation trials (each from its own start pose, every
rollout of a trial from that same pose) of ``--n-rollouts`` rollouts, from the same demonstrations and start poses for
every variant and seed; the same trials are run again with the posterior frozen at the demonstrations ("frozen"), so
that what exploring adds is measured. ``noisy_bc`` fits Noisy-BC on the same demonstrations instead.

    python benchmarks/bench_learning.py --env Peg2D-v0 --variant peril noisy_bc --seed 0 1 2 --budget cpu
    python benchmarks/bench_learning.py --env Reach3D-v0 --variant peril --set w_bc=4.0 --seed 0   # an option changed
    python benchmarks/bench_learning.py --summary   # aggregate the JSONs into benchmarks/results/learning_<budget>.md

Each run writes ``benchmarks/results/learning/<env>_<variant>_s<seed>_<budget>.json`` (config, commit, machine, date,
wall-clock, the protocol's numbers and every trial's K-shot, and the run's curve), and its model to
``learning/models/`` (not committed);
an existing JSON is skipped unless ``--force``. The summary goes to
``benchmarks/results/learning[_validation]_<budget>[_<condition>].md`` for the default folders and inside the folder
of ``--out-dir`` when one is given: a run never writes outside its folder (:func:`summary_path`). The
summary gives, per family and variant over seeds, 95% stratified-bootstrap intervals from ``rliable`` over a
``[seeds x tasks]`` score matrix (each task's mean over its trials).

The curve (``"curve"`` in the JSON; ``--curve-trials 0`` turns it off): zero-shot and success within 3 rollouts on the
run's evaluation tasks after pre-training and after every epoch's update, against env steps and the training
wall-clock so far (without the curve's own evaluations, which ``curve_wall_s`` sums), each point from
``--curve-trials`` trials of 3 rollouts per task (cheaper than the final protocol, from the same demonstrations and
start poses).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
import yaml
from stable_baselines3.common.callbacks import BaseCallback

import peril_envs
from peril_envs.key2d import HOLD_STEPS
from sb3_peril import PERIL, PRESETS, NoisyBC
from sb3_peril.demonstrations import generate_demonstrations
from sb3_peril.meta_test_conditions import CONDITIONS
from sb3_peril.peril.particle_belief import BELIEFS
from sb3_peril.peril.presets import ADAPTATION_ACTIONS
from sb3_peril.zoo import BUDGETS, default_config

RESULTS = Path(__file__).resolve().parent / "results"
#: seed of the test tasks' demonstrations and of the trials' start poses: the same for every variant and seed
EVAL_SEED = 0
#: demonstrations of the test tasks come from the expert with this seed (distinct from any training seed)
TEST_DEMO_SEED = 104_729
#: seeds of the validation tasks and of their demonstrations (distinct from the test split and the training demos):
#: options are chosen on these (``--split validation``), never on the test tasks
VALIDATION_SEED, VALIDATION_DEMO_SEED = 999, 4242
SPLITS = ("test", "validation")
#: rollouts a trial of the protocol
DEFAULT_N_ROLLOUTS = 10
VARIANTS = ("peril", "peril_a", "peril_paper", "metail", "metail_paper", "pearl", "pearl_paper", "noisy_bc")


def budget_config(env_id: str, variant: str, budget: str) -> dict[str, Any]:
    """The family's entry of the budget's hyperparameter file (shared by every variant)."""
    with open(default_config(variant if variant in PRESETS else "peril", budget)) as f:
        config = dict(yaml.safe_load(f)[env_id])
    config.pop("policy", None)
    return config


def meta_test_tasks(
    env: gym.Env, env_id: str, n_train: int, n_test: int, k: int, split: str = "test"
) -> tuple[list[Any], list[Any]]:
    """The tasks a run is evaluated on and their ``k`` demonstrations: the test split of ``task_split``, or as many
    validation tasks drawn with their own seed (``split="validation"``)."""
    if split == "test":
        _, tasks = peril_envs.task_split(env_id, n_train, n_test)
        return tasks, generate_demonstrations(env, tasks, k, seed=TEST_DEMO_SEED)
    tasks = env.unwrapped.sample_tasks(n_test, rng=np.random.default_rng(VALIDATION_SEED))  # type: ignore[attr-defined]
    return tasks, generate_demonstrations(env, tasks, k, seed=VALIDATION_DEMO_SEED)


class EpochCurve(BaseCallback):
    """The curve of a run: ``evaluate()`` after pre-training (at the first epoch's collection, before its update) and
    after every epoch's update (at the next collection; :meth:`add_point` after the last), each point with its
    epoch, env steps and the training wall-clock since ``start`` without the curve's own evaluations (``seconds``)."""

    def __init__(self, evaluate: Any, start: float) -> None:
        super().__init__()
        self.evaluate, self.start, self.seconds = evaluate, start, 0.0
        self.points: list[dict[str, float]] = []

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        if getattr(self.model, "_initial_collection_done", False):  # not the initial collection, before pre-training
            self.add_point()

    def add_point(self) -> None:
        began = time.perf_counter()
        summary = self.evaluate()
        model: Any = self.model
        self.points.append(
            {
                "epoch": int(model.n_epochs_done),
                "timesteps": int(model.num_timesteps),
                "train_wall_s": round(began - self.start - self.seconds, 2),
                "zero_shot_rate": float(summary["zero_shot_rate"]),
                "success_after_3": float(summary["success_after_3"]),
            }
        )
        self.seconds += time.perf_counter() - began


def _commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=RESULTS.parent, check=True)
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "sb3_peril", "hyperparams", "peril_envs"],
            capture_output=True,
            text=True,
            cwd=RESULTS.parent.parent,  # the repository root, where the paths are
            check=True,
        ).stdout.strip()
        return out.stdout.strip() + ("+dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def provenance(command: str) -> dict[str, str]:
    """What made a result file: ``command``, the commit (``+dirty`` with uncommitted library changes), the date and the
    machine (host, CPUs, torch and its threads)."""
    return {
        "command": command,
        "commit": _commit(),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "machine": f"{platform.node()}, {os.cpu_count()} cpus, torch {th.__version__} with {th.get_num_threads()} threads",
    }


def write_json(path: Path, record: dict[str, Any]) -> None:
    """Write ``record`` to ``path`` whole (a temporary file renamed over it), so that a killed run leaves no half file
    for a resumed one to trust."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(record, indent=1))
    tmp.replace(path)


def _strip(summary: dict[str, Any], n_tasks: int, n_trials: int) -> dict[str, Any]:
    """The summary without its result objects, with each task's success within 3 rollouts (mean over trials)."""
    out = {k: v for k, v in summary.items() if k != "results"}
    k = np.asarray(summary["k_shots"], dtype=np.float64).reshape(n_tasks, n_trials)
    out["k_shots"] = [[None if np.isinf(x) else x for x in row] for row in k.tolist()]
    out["per_task_zero_shot"] = (k == 0).mean(axis=1).tolist()
    out["per_task_success_after_3"] = (k < 3).mean(axis=1).tolist()
    successes = np.stack([r.successes for r in summary["results"]]).reshape(n_tasks, n_trials, -1)
    out["per_task_success_per_rollout"] = successes.mean(axis=1).tolist()  # [task, rollout]
    for key in ("k_min", "k_mean", "k_max"):
        out[key] = None if np.isinf(out[key]) else out[key]
    return out


def run_one(
    env_id: str,
    variant: str,
    seed: int,
    budget: str,
    n_trials: int,
    n_rollouts: int,
    n_timesteps: int | None,
    save_dir: Path | None = None,
    overrides: dict[str, Any] | None = None,
    split: str = "test",
    curve_trials: int = 2,
    condition: str = "exact",
) -> dict[str, Any]:
    config = budget_config(env_id, variant if variant != "noisy_bc" else "peril", budget)
    config.update(overrides or {})
    total = int(config.pop("n_timesteps") if n_timesteps is None else n_timesteps)
    config.pop("n_timesteps", None)
    n_train, n_test, k = config["n_train_tasks"], config["n_test_tasks"], config["n_demos"]
    env = gym.make(env_id)
    test_tasks, test_demos = meta_test_tasks(env, env_id, n_train, n_test, k, split)
    record: dict[str, Any] = {
        "env": env_id,
        "variant": variant + _tag(overrides or {}),
        "seed": seed,
        "budget": budget,
        "split": split,
        "n_trials": n_trials,
        "n_rollouts": n_rollouts,
        **provenance("python " + " ".join(sys.argv)),
    }
    start = time.perf_counter()
    if variant == "noisy_bc":
        model: Any = NoisyBC(env, n_demos=k, seed=seed)
        record["config"] = {"n_demos": k, "noise_fraction": model.noise_fraction, "n_steps": model.n_steps}
        record["train_wall_s"] = 0.0
    else:
        model = PERIL(env_id, variant=variant, seed=seed, device="cpu", **config)
        record["config"] = {**config, "n_timesteps": total}
        curve = EpochCurve(
            lambda: model.evaluate_tasks(test_tasks, test_demos, 3, seed=EVAL_SEED, n_trials=curve_trials), start
        )
        model.learn(total_timesteps=total, callback=curve if curve_trials > 0 else None)
        if curve_trials > 0:
            curve.add_point()
        record["train_wall_s"] = time.perf_counter() - start - curve.seconds
        record["curve_wall_s"], record["curve"] = curve.seconds, curve.points
        record["curve_trials"] = curve_trials
        record["pretraining_steps_done"] = int(model.pretraining_steps_done)
        if save_dir is not None:
            save_dir.mkdir(parents=True, exist_ok=True)
            model.save(save_dir / f"{env_id}_{variant}{_tag(overrides or {})}_s{seed}_{budget}.zip")
        record["num_timesteps"] = int(model.num_timesteps)
        start = time.perf_counter()
    record["condition"] = condition
    record.update(protocol(model, test_tasks, test_demos, n_rollouts, n_trials, condition)[0])
    record["eval_wall_s"] = time.perf_counter() - start
    return record


#: the factor on the posterior's std of the "frozen, std x10" row of the altered and truncated conditions
WIDE_STD = 10.0


def protocol(
    model: Any,
    tasks: list[Any],
    demos: list[Any],
    n_rollouts: int,
    n_trials: int,
    condition: str,
    belief: str | None = None,
    deterministic: bool | None = None,
) -> tuple[dict[str, dict[str, Any]], dict[str, Any]]:
    """The rows of the evaluation protocol under ``condition`` (``demos``: the tasks' own demonstrations):
    ``adaptive`` (with ``belief``: ``"particles"`` for the particle belief, ``sb3_peril.peril.particle_belief``;
    ``None``: the model's option ``adaptation_belief``) and
    ``frozen`` (Noisy-BC's frozen is itself); under ``altered`` and ``truncated`` also ``frozen_wide`` (frozen, the
    posterior's std times ``WIDE_STD``: inference against jitter) and ``oracle`` (demonstrations of the true task,
    judged by the same rule); each as the JSON stores it, and ``adaptive``'s summary as
    :meth:`~sb3_peril.PERIL.evaluate_tasks` returns it. A PERIL model's rows act on the actor's mean with
    ``deterministic`` (``None``: its option ``adaptation_actions``); Noisy-BC's rollouts keep their own noise."""
    given = None if condition == "altered" else demos
    bc = isinstance(model, NoisyBC)
    acting = {} if bc else {"deterministic": deterministic}
    extra = {} if bc else {**acting, "belief": belief}
    rows = {
        "adaptive": model.evaluate_tasks(
            tasks, given, n_rollouts, seed=EVAL_SEED, n_trials=n_trials, condition=condition, **extra
        )
    }
    rows["frozen"] = (
        rows["adaptive"]
        if bc
        else model.evaluate_tasks(
            tasks, given, n_rollouts, seed=EVAL_SEED, n_trials=n_trials, frozen=True, condition=condition, **acting
        )
    )
    if condition in ("altered", "truncated"):
        if not bc:
            rows["frozen_wide"] = model.evaluate_tasks(
                tasks,
                given,
                n_rollouts,
                seed=EVAL_SEED,
                n_trials=n_trials,
                frozen=True,
                condition=condition,
                std_scale=WIDE_STD,
                **acting,
            )
        rows["oracle"] = model.evaluate_tasks(
            tasks, demos, n_rollouts, seed=EVAL_SEED, n_trials=n_trials, condition="oracle", **acting
        )
    return {name: _strip(summary, len(tasks), n_trials) for name, summary in rows.items()}, rows["adaptive"]


def reevaluate(
    record: dict[str, Any],
    model_path: Path,
    condition: str = "exact",
    belief: str | None = None,
    actions: str | None = None,
    split: str | None = None,
    n_rollouts: int | None = None,
) -> dict[str, Any]:
    """``record`` with its protocol numbers measured again on the run's saved model under ``condition``, adapting with
    ``belief`` and acting with ``actions`` (``"sample"``, ``"mean"``; ``None``: the model's option
    ``adaptation_actions``), on the tasks of ``split`` (``None``: the record's), with ``n_rollouts`` rollouts a trial
    (``None``: the record's), training fields kept."""
    env_id, n_trials = record["env"], record["n_trials"]
    n_rollouts = record["n_rollouts"] if n_rollouts is None else n_rollouts
    config = record["config"]
    env = gym.make(env_id)
    split = record.get("split", "test") if split is None else split
    tasks, demos = meta_test_tasks(env, env_id, config["n_train_tasks"], config["n_test_tasks"], config["n_demos"], split)
    model = PERIL.load(model_path, env=env, device="cpu")
    start = time.perf_counter()
    deterministic = None if actions is None else actions == "mean"
    rows, adaptive = protocol(model, tasks, demos, n_rollouts, n_trials, condition, belief, deterministic)
    kept = {k: v for k, v in record.items() if k not in ("adaptive", "frozen", "frozen_wide", "oracle")}
    out = dict(kept, **rows, condition=condition, belief=adaptive["belief"], eval_wall_s=time.perf_counter() - start)
    out["n_rollouts"] = n_rollouts
    out["actions"], out["split"] = adaptive["actions"], split
    out["evaluated"] = {
        "command": "python " + " ".join(sys.argv),
        "commit": _commit(),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }
    return out


def _tag(overrides: dict[str, Any]) -> str:
    """The name suffix of a run with option overrides, e.g. ``+w_bc=4.0`` (a list's values joined by commas)."""

    def text(value: Any) -> str:
        return ",".join(str(v) for v in value) if isinstance(value, (list, tuple)) else str(value)

    return "".join(f"+{k}={text(v)}" for k, v in sorted(overrides.items()))


def result_path(out_dir: Path, env_id: str, variant: str, seed: int, budget: str, condition: str = "exact") -> Path:
    """``<env>_<variant>_s<seed>_<budget>.json``, with ``_<condition>`` before the suffix for a condition other than
    ``exact``."""
    return out_dir / f"{env_id}_{variant}_s{seed}_{budget}{_condition_suffix(condition)}.json"


def _condition_suffix(condition: str) -> str:
    return "" if condition == "exact" else f"_{condition}"


# ------------------------------------------------------------------------------------------------ summary
def stratified_interval(scores: np.ndarray) -> tuple[float, float, float]:
    """Mean and 95% stratified-bootstrap interval (rliable) of a ``[runs x tasks]`` score matrix."""
    from rliable import library as rly
    from rliable import metrics

    np.random.seed(0)  # rliable's bootstrap also draws from numpy's global generator
    point, interval = rly.get_interval_estimates(
        {"x": scores},
        lambda x: np.array([metrics.aggregate_mean(x)]),
        reps=2000,
        random_state=np.random.RandomState(0),  # the same report from the same JSONs
    )
    return float(point["x"][0]), float(interval["x"][0, 0]), float(interval["x"][1, 0])


def _fmt(scores: np.ndarray) -> str:
    """Mean and interval of a ``[runs x tasks]`` matrix; one run has no interval over seeds."""
    if len(scores) < 2:
        return f"{100 * scores.mean():.0f}% (1 seed)"
    mean, low, high = stratified_interval(scores)
    return f"{100 * mean:.0f}% [{100 * low:.0f}, {100 * high:.0f}]"


def _rollout_drop(runs: list[dict[str, Any]]) -> str:
    """The mean success rate of the later rollouts against the first (paired per task), with its interval; ``-`` for
    runs measured before per-rollout rates were stored."""
    if not all("per_task_success_per_rollout" in r["adaptive"] for r in runs):
        return "-"
    rates = np.array([r["adaptive"]["per_task_success_per_rollout"] for r in runs])  # [runs, tasks, rollouts]
    return _fmt(rates[:, :, 1:].mean(axis=2) - rates[:, :, 0])


def _condition_columns(runs: list[dict[str, Any]]) -> list[str]:
    """Success within 3 rollouts of the ``frozen_wide`` and ``oracle`` rows, and within 10 adapting and frozen."""

    def within(row: str, n: int) -> str:
        if not all(row in r for r in runs):
            return "-"
        k = np.array([[[np.inf if x is None else x for x in trials] for trials in r[row]["k_shots"]] for r in runs])
        return _fmt((k < n).mean(axis=2))

    return [within("frozen_wide", 3), within("oracle", 3), within("adaptive", 10), within("frozen", 10)]


def record_variant(record: dict[str, Any]) -> str:
    """The variant of a run's JSON: ``variant`` in this script's, ``method`` in a ``reproduce.py`` run's."""
    return str(record["variant"] if "variant" in record else record["method"])


def train_seconds(record: dict[str, Any]) -> float:
    """The training wall-clock of a run's JSON: ``train_wall_s`` in this script's; a ``reproduce.py`` run's whole
    wall-clock less its evaluations."""
    if "train_wall_s" in record:
        return float(record["train_wall_s"])
    return float(record["wall_s"]["total"] - record["wall_s"]["evaluation"])


def summarize(out_dir: Path, budget: str, split: str = "test", condition: str = "exact") -> str:
    suffix = _condition_suffix(condition)
    records = [json.loads(p.read_text()) for p in sorted(out_dir.glob(f"*_{budget}{suffix}.json"))]
    if not records:
        return f"no results in {out_dir} for budget {budget}, condition {condition}"
    title = "" if condition == "exact" else f", condition `{condition}`"
    lines = [
        f"# Learning results, budget `{budget}`{title} (generated by `python benchmarks/bench_learning.py --summary`)",
        "",
        ("Held-out test tasks" if split == "test" else f"Validation tasks (seed {VALIDATION_SEED}, not the test split)")
        + " of each family; per run, every test task gets n_trials adaptation trials of n_rollouts "
        "rollouts (same demonstrations and start poses for every variant and seed). Intervals: 95% stratified "
        "bootstrap (rliable) over the [seeds x tasks] matrix of per-task rates. K-mean (capped) counts a trial never "
        "solved within the rollouts as n_rollouts; 'unsolved' is the fraction of such trials. 'frozen' repeats the "
        "trials with the posterior kept at the demonstrations, with the same action noise rollout by rollout (runs "
        "with per-rollout rates; older ones drew it from torch's global generator); 'within 3 - frozen' is their "
        "paired difference. 'later rollouts - first' "
        "is the mean success rate of rollouts 2 to n_rollouts against the first, paired per task."
        + (
            ""
            if condition == "exact"
            else f" Condition `{condition}` (sb3_peril/meta_test_conditions.py): a Key2D rollout is solved when its "
            f"success holds for {HOLD_STEPS} consecutive steps (its handle can be swept past alpha), another family's at its "
            f"first success; 'frozen, std x{WIDE_STD:.0f}' draws the frozen posterior's latents with its "
            "std widened; 'oracle' has demonstrations of the true task, judged by the same rule."
        ),
        "",
    ]
    by_env: dict[str, dict[str, list[dict[str, Any]]]] = {}
    for r in records:
        by_env.setdefault(r["env"], {}).setdefault(record_variant(r), []).append(r)
    for env_id, variants in by_env.items():
        lines += [
            f"## {env_id}",
            "",
            "| variant | seeds | zero-shot | within 3 | frozen within 3 | within 3 - frozen | "
            + (
                ""
                if condition == "exact"
                else f"frozen, std x{WIDE_STD:.0f}, within 3 | oracle within 3 | within 10 | frozen within 10 | "
            )
            + "K-mean (capped) | unsolved | success per rollout | later rollouts - first | train s/run |",
            "| --- | --- | --- | --- | --- | --- | "
            + ("" if condition == "exact" else "--- | --- | --- | --- | ")
            + "--- | --- | --- | --- | --- |",
        ]
        for variant in [*[v for v in VARIANTS if v in variants], *sorted(set(variants) - set(VARIANTS))]:
            runs = variants.get(variant)
            if not runs:
                continue
            zs = np.array([r["adaptive"]["per_task_zero_shot"] for r in runs])
            s3 = np.array([r["adaptive"]["per_task_success_after_3"] for r in runs])
            f3 = np.array([r["frozen"]["per_task_success_after_3"] for r in runs])
            k_capped = np.mean([r["adaptive"]["k_mean_capped"] for r in runs])
            unsolved = np.mean([r["adaptive"]["unsolved_rate"] for r in runs])
            per_rollout = np.mean([r["adaptive"]["success_rate_per_rollout"] for r in runs], axis=0)
            seeds = ",".join(str(r["seed"]) for r in runs)
            train_s = np.mean([train_seconds(r) for r in runs])
            extra = "" if condition == "exact" else " | ".join(_condition_columns(runs)) + " | "
            lines.append(
                f"| {variant} | {seeds} | {_fmt(zs)} | {_fmt(s3)} | {_fmt(f3)} | {_fmt(s3 - f3)} | {extra}"
                f"{k_capped:.2f} | {100 * unsolved:.0f}% | {' '.join(f'{x:.2f}' for x in per_rollout)} | "
                f"{_rollout_drop(runs)} | {train_s:.0f} |"
            )
        lines.append("")
    machines = sorted({r["machine"] for r in records})
    dates = sorted(r["date"] for r in records)
    lines += [f"Runs from {dates[0]} to {dates[-1]} on {'; '.join(machines)}.", ""]
    lines += ["Commands:", ""] + [f"- `{c}`" for c in sorted({r["command"] for r in records})] + [""]
    return "\n".join(lines)


def _results_name(split: str) -> str:
    return "learning" if split == "test" else "learning_validation"


def default_out_dir(split: str) -> Path:
    """The folder of a split's run JSONs without ``--out-dir``: ``results/learning/`` or ``results/learning_validation/``.

    :param split: ``"test"`` or ``"validation"``
    :return: the folder
    """
    return RESULTS / _results_name(split)


def summary_path(out_dir: Path, budget: str, split: str, condition: str = "exact") -> Path:
    """Where the summary of ``out_dir``'s JSONs goes: ``results/learning[_validation]_<budget>[_<condition>].md`` for the
    default folder (the summaries the README quotes), else inside ``out_dir`` itself, so that a run with ``--out-dir``
    writes nothing outside it.

    :param out_dir: the folder of the run JSONs
    :param budget: the budget's name
    :param split: ``"test"`` or ``"validation"``
    :param condition: the meta-test condition
    :return: the summary's path
    """
    name = f"{_results_name(split)}_{budget}{_condition_suffix(condition)}.md"
    default = default_out_dir(split)
    return default.parent / name if out_dir.resolve() == default.resolve() else out_dir / name


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--env", nargs="+", default=None, help="families (default Reach2D-v0; with --reevaluate: only these, default all)"
    )
    parser.add_argument("--variant", nargs="+", default=["peril"], choices=VARIANTS)
    parser.add_argument("--seed", nargs="+", type=int, default=[0])
    parser.add_argument("--budget", default="cpu", choices=BUDGETS)
    parser.add_argument("--n-trials", type=int, default=5)
    parser.add_argument(
        "--n-rollouts",
        type=int,
        default=None,
        help=f"rollouts a trial (default {DEFAULT_N_ROLLOUTS}; with --reevaluate the run's own, and the name of a JSON "
        "measured with fewer or more ends in _<n>_rollouts)",
    )
    parser.add_argument("--n-timesteps", type=int, default=None, help="override the budget's n_timesteps (smoke runs)")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument(
        "--curve-trials", type=int, default=2, help="trials per task of each curve point (3 rollouts each); 0: no curve"
    )
    parser.add_argument(
        "--split",
        default=None,
        choices=SPLITS,
        help="meta-test tasks: the test split (default), or validation tasks; with --reevaluate default the run's own, "
        "and the name of a JSON measured on another split ends in _<split>",
    )
    parser.add_argument(
        "--condition",
        default="exact",
        choices=[c for c in CONDITIONS if c != "oracle"],
        help="what the demonstrations show at meta-test (sb3_peril/meta_test_conditions.py); recorded in the JSON",
    )
    parser.add_argument(
        "--out-dir", type=Path, default=None, help="default: results/learning[_validation]; when given, the summary goes in it"
    )
    parser.add_argument(
        "--belief",
        default=None,
        choices=BELIEFS,
        help="the adaptive row's belief with --reevaluate (default: the model's option adaptation_belief): the encoder's "
        "posterior, or the particle belief (needs a model trained with w_reward > 0); the name of a JSON measured with "
        "--belief particles ends in _particles",
    )
    parser.add_argument(
        "--actions",
        default=None,
        choices=ADAPTATION_ACTIONS,
        help="how the PERIL rows act with --reevaluate (default: the model's option adaptation_actions): drawn from the "
        "actor's Gaussian, or its mean; the name of a JSON measured with --actions ends in _mean or _sample",
    )
    parser.add_argument("--force", action="store_true", help="rerun runs whose JSON exists")
    parser.add_argument("--set", nargs="*", default=[], help="PERIL option overrides, name=value (YAML values)")
    parser.add_argument("--summary", action="store_true", help="only aggregate the JSONs into the summary (see summary_path)")
    parser.add_argument(
        "--reevaluate", action="store_true", help="measure the protocol again on every run's saved model (no training)"
    )
    args = parser.parse_args()
    asked_split, args.split = args.split, args.split or "test"
    if args.out_dir is None:
        args.out_dir = default_out_dir(args.split)
    th.set_num_threads(args.threads)
    overrides = {k: yaml.safe_load(v) for k, v in (pair.split("=", 1) for pair in args.set)}
    if args.reevaluate:
        for path in sorted(args.out_dir.glob(f"*_{args.budget}.json")):
            if args.env is not None and not path.name.startswith(tuple(f"{env_id}_" for env_id in args.env)):
                continue
            record = json.loads(path.read_text())
            model_path = args.out_dir / "models" / path.with_suffix(".zip").name
            variant = record_variant(record)
            if variant == "noisy_bc" or not model_path.is_file():
                print(f"{path.name}: {'Noisy-BC' if variant == 'noisy_bc' else 'no saved model'}, kept", flush=True)
                continue
            suffix = _condition_suffix(args.condition) + ("_particles" if args.belief == "particles" else "")
            suffix += f"_{args.actions}" if args.actions else ""
            split = asked_split or record.get("split", "test")
            suffix += f"_{split}" if split != record.get("split", "test") else ""
            rollouts = record["n_rollouts"] if args.n_rollouts is None else args.n_rollouts
            suffix += f"_{rollouts}_rollouts" if rollouts != record["n_rollouts"] else ""
            out = path.with_name(path.stem + suffix + ".json")
            measured = reevaluate(record, model_path, args.condition, args.belief, args.actions, split, rollouts)
            out.write_text(json.dumps(measured, indent=1))
            print(f"{out.name}: evaluated {'again' if out == path else 'under ' + args.condition}", flush=True)
    elif not args.summary:
        args.out_dir.mkdir(parents=True, exist_ok=True)
        for env_id in args.env or ["Reach2D-v0"]:
            for variant in args.variant:
                for seed in args.seed:
                    path = result_path(args.out_dir, env_id, variant + _tag(overrides), seed, args.budget, args.condition)
                    if path.exists() and not args.force:
                        print(f"{path.name}: exists, skipped", flush=True)
                        continue
                    record = run_one(
                        env_id,
                        variant,
                        seed,
                        args.budget,
                        args.n_trials,
                        DEFAULT_N_ROLLOUTS if args.n_rollouts is None else args.n_rollouts,
                        args.n_timesteps,
                        args.out_dir / "models",
                        overrides,
                        args.split,
                        args.curve_trials,
                        args.condition,
                    )
                    write_json(path, record)
                    a, f = record["adaptive"], record["frozen"]
                    print(
                        f"{env_id} {variant} seed {seed}: train {record['train_wall_s']:.0f} s, zero-shot "
                        f"{a['zero_shot_rate']:.2f}, within 3 {a['success_after_3']:.2f} (frozen {f['success_after_3']:.2f}), "
                        f"K-mean capped {a['k_mean_capped']:.2f}, per rollout "
                        f"{[round(x, 2) for x in a['success_rate_per_rollout']]}",
                        flush=True,
                    )
    report = summarize(args.out_dir, args.budget, args.split, args.condition)
    print(report)
    path = summary_path(args.out_dir, args.budget, args.split, args.condition)
    path.write_text(report)
    print(f"summary written to {path}")


if __name__ == "__main__":
    main()
