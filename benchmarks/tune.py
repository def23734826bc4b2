"""Equal tuning of every method: the same number of trials of each method's own search space, on validation tasks
(never the test split) of the same families, with the same seeds, on Ray Tune with ASHA pruning.

Each trial is one run at the budget (``hyperparams/<budget>/peril.yml``) with the options of its configuration over the
method's preset, evaluated on the validation tasks of ``bench_learning.py --split validation`` along the run (every
``--eval-freq`` env steps: ASHA's rungs, compared among the trials of one method on one family) and at its end. Its
JSON, ``benchmarks/results/tuning/<method>/<env>_t<index>_s<seed>_<budget>.json``, is written whole at every rung
(``"finished": false``) and at the end; a trial ASHA stopped is marked ``"pruned": true``. A rerun resumes: a trial
with a finished or pruned JSON is not run again. Configuration 0 of every method is the recipe it had before its search
(:data:`SEARCHED_FROM`: the paper's as written for MetaIL and PEARL, ``NoisyBC``'s untuned settings, PERIL's and
PERIL-A's presets), so that the search can only choose something that did better on the validation tasks; the chosen
configurations are the presets ``metail`` and ``pearl`` and ``NoisyBC``'s defaults. Configurations are drawn once from a
generator seeded by ``--search-seed`` and the method's position in :data:`SPACES`, so they are the same on every
family and every rerun.

    python benchmarks/tune.py --methods peril metail pearl noisy_bc --families Peg2D-v0 Key2D-v0 --trials 8
    python benchmarks/tune.py --select    # per method, the configuration with the best mean validation score

The search spaces (:data:`SPACES`) give every method the generic options whose part it has (:data:`GENERIC`: the
learning rate, ``w_kl``, ``reward_scale``; :data:`DEMO_CONTEXT`: ``task_inference`` for the methods with
demonstrations in the context, the paper's or PERIL's way of training task inference), and keep the
options that only PERIL has (``w_bc``, ``w_mi``, ``demo_augmentation``; ``w_aux`` for PERIL-A) to PERIL. Noisy-BC
searches its own fit (noise, learning rate, steps).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from ray_trials import run_trials

from sb3_peril.noisy_bc import UNTUNED
from sb3_peril.zoo.configs import BUDGETS

BENCHMARKS = Path(__file__).resolve().parent
RESULTS = BENCHMARKS / "results" / "tuning"

#: a dimension of a search space: ``("log", low, high)`` (log-uniform) or ``("choice", values)``
Dimension = tuple[Any, ...]

#: open to every method with an encoder and a critic (all but Noisy-BC)
GENERIC: dict[str, Dimension] = {
    "learning_rate": ("log", 1e-4, 1e-3),
    "w_kl": ("log", 1e-4, 1e-1),
    "reward_scale": ("choice", (1.0, 5.0, 25.0)),
}
#: open to the methods whose context holds demonstrations (not PEARL)
DEMO_CONTEXT: dict[str, Dimension] = {
    "task_inference": ("choice", ("paper", "peril")),
}
#: PERIL's own (its imitation and information losses, demonstration augmentation)
PERIL_OWN: dict[str, Dimension] = {
    "w_bc": ("log", 1.0, 16.0),
    "w_mi": ("choice", (0.0, 0.2)),
    "demo_augmentation": ("choice", (False, True)),
}
#: each method's search space, in a fixed order (a method's position seeds its configurations)
SPACES: dict[str, dict[str, Dimension]] = {
    "peril": {**GENERIC, **DEMO_CONTEXT, **PERIL_OWN},
    "peril_a": {**GENERIC, **DEMO_CONTEXT, **PERIL_OWN, "w_aux": ("log", 1.0, 16.0)},
    "metail": {**GENERIC, **DEMO_CONTEXT},
    "pearl": dict(GENERIC),
    "noisy_bc": {
        "noise_fraction": ("log", 0.02, 0.5),
        "learning_rate": ("log", 1e-4, 3e-3),
        "n_steps": ("choice", (250, 500, 1000, 2000)),
    },
}
METHODS = tuple(SPACES)
#: what each method's configurations are drawn over (configuration 0 as it is): the PERIL variant, or Noisy-BC's
#: settings before its search
SEARCHED_FROM: dict[str, Any] = {
    "peril": "peril",
    "peril_a": "peril_a",
    "metail": "metail_paper",
    "pearl": "pearl_paper",
    "noisy_bc": UNTUNED,
}
#: the score a configuration is chosen by: validation success within 3 rollouts, then zero-shot (ties)
SCORE_KEYS = ("success_after_3", "zero_shot_rate")


def _draw(dimension: Dimension, rng: np.random.Generator) -> Any:
    kind = dimension[0]
    if kind == "log":
        low, high = float(dimension[1]), float(dimension[2])
        return float(f"{math.exp(rng.uniform(math.log(low), math.log(high))):.3g}")
    if kind == "choice":
        values = dimension[1]
        value = values[int(rng.integers(len(values)))]
        return value.item() if isinstance(value, np.generic) else value
    raise ValueError(f"a search dimension is ('log', low, high) or ('choice', values), got {dimension!r}")


def configurations(method: str, n: int, search_seed: int = 0) -> list[dict[str, Any]]:
    """The ``n`` configurations of ``method``'s search: the preset (``{}``) first, then ``n - 1`` drawn from its space.

    :raises ValueError: for an unknown method, naming the accepted ones, or ``n`` < 1.
    """
    if method not in SPACES:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if int(n) != n or n < 1:
        raise ValueError(f"the number of trials must be a positive integer, got {n!r}")
    rng = np.random.default_rng(np.random.SeedSequence([int(search_seed), METHODS.index(method)]))
    space = SPACES[method]
    return [{}] + [{name: _draw(dimension, rng) for name, dimension in space.items()} for _ in range(int(n) - 1)]


def trial_path(out_dir: Path, method: str, env_id: str, index: int, seed: int, budget: str) -> Path:
    return out_dir / method / f"{env_id}_t{index}_s{seed}_{budget}.json"


def planned_trials(args: argparse.Namespace) -> list[dict[str, Any]]:
    """Every trial of the search, as the config its Ray trial receives."""
    return [
        {
            "env_id": env_id,
            "method": method,
            "index": index,
            "seed": seed,
            "budget": args.budget,
            "overrides": overrides,
            "eval_freq": args.eval_freq,
            "n_trials": args.n_trials,
            "n_rollouts": args.n_rollouts,
            "n_timesteps": args.n_timesteps,
            "budget_overrides": {k: yaml.safe_load(v) for k, v in (pair.split("=", 1) for pair in args.set)},
            "path": str(trial_path(args.out_dir, method, env_id, index, seed, args.budget)),
            "command": "python " + " ".join(sys.argv),
        }
        for method in args.methods
        for env_id in args.families
        for index, overrides in enumerate(configurations(method, args.trials, args.search_seed))
        for seed in args.seeds
    ]


def is_done(path: Path) -> bool:
    """Whether the trial at ``path`` needs no rerun: its JSON is finished or was pruned by ASHA."""
    if not path.is_file():
        return False
    record = json.loads(path.read_text())
    return bool(record.get("finished") or record.get("pruned"))


def run_tuning_trial(config: dict[str, Any], report: Callable[[dict[str, Any]], None]) -> dict[str, Any]:
    """One trial (``config`` from :func:`planned_trials`): train at the budget with the trial's options, evaluate on
    the validation tasks every ``eval_freq`` env steps and at the end, ``report`` each evaluation (with ``rung``, the
    evaluations so far) and write the JSON at each; return the final record."""
    import gymnasium as gym
    from bench_learning import EVAL_SEED, budget_config, meta_test_tasks, provenance, write_json
    from sweep_run import MetaTestCurve

    from sb3_peril import PERIL, NoisyBC
    from sb3_peril.peril.options import OPTION_NAMES

    env_id, method, seed = config["env_id"], config["method"], int(config["seed"])
    settings = budget_config(env_id, method if method != "noisy_bc" else "peril", config["budget"])
    settings.update(config.get("budget_overrides", {}))
    total = int(settings.pop("n_timesteps") if config["n_timesteps"] is None else config["n_timesteps"])
    settings.pop("n_timesteps", None)
    env = gym.make(env_id)
    tasks, demos = meta_test_tasks(
        env, env_id, settings["n_train_tasks"], settings["n_test_tasks"], settings["n_demos"], "validation"
    )
    n_trials, n_rollouts = int(config["n_trials"]), int(config["n_rollouts"])
    path = Path(config["path"])
    record: dict[str, Any] = {
        "env": env_id,
        "method": method,
        "index": int(config["index"]),
        "seed": seed,
        "budget": config["budget"],
        "split": "validation",
        "overrides": config["overrides"],
        "n_trials": n_trials,
        "n_rollouts": n_rollouts,
        **provenance(config["command"]),
        "curve": [],
        "finished": False,
    }
    start = time.perf_counter()

    def rung(point: dict[str, Any]) -> None:
        record["curve"].append({"timesteps": float(point["timesteps"]), **{key: float(point[key]) for key in SCORE_KEYS}})
        record["wall_s"] = time.perf_counter() - start
        write_json(path, record)
        report({**record["curve"][-1], "rung": len(record["curve"])})

    if method == "noisy_bc":
        model: Any = NoisyBC(env, n_demos=settings["n_demos"], seed=seed, **{**SEARCHED_FROM[method], **config["overrides"]})
        summary = model.evaluate_tasks(tasks, demos, n_rollouts, seed=EVAL_SEED, n_trials=n_trials)
        timesteps = 0
    else:
        overrides = dict(config["overrides"])
        if overrides.get("task_inference") == "paper":
            overrides.setdefault("condition_share", 0.0)  # the training conditions need mixed contexts (a family's preset)
        model = PERIL(env_id, variant=SEARCHED_FROM[method], seed=seed, device="cpu", **{**settings, **overrides})
        record["options"] = {name: getattr(model, name) for name in OPTION_NAMES}

        def evaluate() -> dict[str, Any]:
            return model.evaluate_tasks(tasks, demos, n_rollouts, seed=EVAL_SEED, n_trials=n_trials)

        model.learn(total_timesteps=total, callback=MetaTestCurve(int(config["eval_freq"]), total, evaluate, rung))
        summary, timesteps = evaluate(), int(model.num_timesteps)
    record["final"] = {key: float(summary[key]) for key in SCORE_KEYS}
    record["finished"] = True
    rung({**summary, "timesteps": timesteps})
    return record


def _ray_trial(trial_config: dict[str, Any]) -> None:
    import torch as th
    from ray import tune

    th.set_num_threads(1)
    sys.path.insert(0, str(BENCHMARKS))
    run_tuning_trial(trial_config["run"], tune.report)


def search(trials: list[dict[str, Any]], max_concurrent: int, storage: Path, grace_rungs: int) -> list[dict[str, Any]]:
    """Run ``trials`` (one method on one family) as Ray Tune trials, one CPU each, ASHA comparing them rung by rung
    on validation success within 3 rollouts; return the configs of the trials ASHA stopped."""
    from ray.tune.schedulers import ASHAScheduler

    scheduler = ASHAScheduler(time_attr="rung", metric="success_after_3", mode="max", grace_period=grace_rungs)
    outcome = run_trials(_ray_trial, trials, "tune", storage, max_concurrent, scheduler=scheduler)
    if outcome.failed:
        raise SystemExit(f"{len(outcome.failed)} trial(s) of the search failed; the first error: {outcome.failed[0][1]}")
    return [run for run in outcome.finished if not json.loads(Path(run["path"]).read_text())["finished"]]


def mark_pruned(configs: Sequence[dict[str, Any]]) -> None:
    """Mark the JSONs of the trials ASHA stopped (``"pruned": true``), so that a rerun does not run them again."""
    from bench_learning import write_json

    for config in configs:
        path = Path(config["path"])
        write_json(path, {**json.loads(path.read_text()), "pruned": True})


def choices(out_dir: Path) -> dict[str, Any]:
    """Per method, each configuration's mean final validation score over its finished trials (families x seeds) and
    the configuration chosen: the best mean within 3 rollouts (then zero-shot) among those finished on every family and
    seed of the method's search; pruned trials score their last rung."""
    chosen: dict[str, Any] = {}
    for method_dir in sorted(p for p in out_dir.iterdir() if p.is_dir() and p.name in SPACES):
        by_index: dict[int, list[dict[str, Any]]] = {}
        for path in sorted(method_dir.glob("*.json")):
            record = json.loads(path.read_text())
            by_index.setdefault(int(record["index"]), []).append(record)
        cells = {(r["env"], r["seed"]) for records in by_index.values() for r in records}
        table = []
        for index, records in sorted(by_index.items()):
            complete = {(r["env"], r["seed"]) for r in records if r.get("finished")} == cells
            last = [
                r["final"] if r.get("finished") else (r["curve"][-1] if r["curve"] else dict.fromkeys(SCORE_KEYS, 0.0))
                for r in records
            ]
            score = {key: float(np.mean([point[key] for point in last])) for key in SCORE_KEYS}
            table.append(
                {"index": index, "overrides": records[0]["overrides"], "complete": complete, "trials": len(records), **score}
            )
        finished = [row for row in table if row["complete"]]
        best = max(finished, key=lambda row: tuple(row[key] for key in SCORE_KEYS)) if finished else None
        chosen[method_dir.name] = {"configurations": table, "chosen": best}
    return chosen


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    parser.add_argument("--families", nargs="+", default=["Peg2D-v0", "Key2D-v0"])
    parser.add_argument("--trials", type=int, default=8, help="configurations per method (the same for every method)")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0])
    parser.add_argument("--search-seed", type=int, default=0, help="seeds the configurations drawn")
    parser.add_argument("--budget", default="cpu", choices=BUDGETS)
    parser.add_argument(
        "--eval-freq", type=int, default=7_680, help="env steps between ASHA rungs (4 epochs of the cpu budget)"
    )
    parser.add_argument("--grace-rungs", type=int, default=1, help="rungs every trial runs before ASHA may stop it")
    parser.add_argument("--n-trials", type=int, default=2, help="adaptation trials per validation task")
    parser.add_argument("--n-rollouts", type=int, default=3)
    parser.add_argument("--n-timesteps", type=int, default=None, help="override the budget's n_timesteps (smoke runs)")
    parser.add_argument("--set", nargs="*", default=[], help="budget overrides for every trial, name=value (smoke runs)")
    parser.add_argument("--out-dir", type=Path, default=RESULTS)
    parser.add_argument("--max-concurrent", type=int, default=0, help="most trials at once (0: one per CPU)")
    parser.add_argument("--select", action="store_true", help="only write the choice of every method (choices.json)")
    parser.add_argument("--dry-run", action="store_true", help="list the trials that would run")
    args = parser.parse_args()
    if not args.select:
        trials = planned_trials(args)
        todo = [t for t in trials if not is_done(Path(t["path"]))]
        print(f"{len(trials)} trials, {len(trials) - len(todo)} done or pruned, {len(todo)} to run")
        for method in args.methods:
            for env_id in args.families:
                group = [t for t in todo if t["method"] == method and t["env_id"] == env_id]
                if args.dry_run:
                    print("\n".join(f"  {Path(t['path']).stem} {t['overrides']}" for t in group))
                elif group:
                    mark_pruned(search(group, args.max_concurrent, args.out_dir / "ray", args.grace_rungs))
        if args.dry_run:
            return
    if args.out_dir.is_dir():
        out = args.out_dir / "choices.json"
        out.write_text(json.dumps(choices(args.out_dir), indent=1))
        print(f"choices written to {out}")


if __name__ == "__main__":
    main()
