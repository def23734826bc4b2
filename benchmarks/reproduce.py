"""The paper's reproduction sweep: families x methods x seeds at a named budget, on Ray Tune, one JSON per run.

Each run meta-trains a method (PERIL, PERIL-A, MetaIL, PEARL, or fits Noisy-BC) on a family with the budget's
hyperparameters, evaluates on the held-out test tasks with the evaluation protocol of ``bench_learning.py`` every
``--eval-freq`` environment steps (the curve of the paper's Figure 4) and at the end (adapting and frozen), and
writes ``<out-dir>/<env>_<method>_s<seed>_<budget>.json``: the config, the git commit, the machine, the wall-clock
split into collection, updates and evaluation, the curve, and the per-trial K-shots.

Runs are Ray Tune trials (``ray_trials.py``), one CPU each by default with torch at 1 thread (on a 2-core machine
two 1-thread runs side by side give 1.3x the throughput of one 2-thread run), ``--cpus-per-trial`` and
``--gpus-per-trial`` otherwise (a trial given a GPU trains on cuda): a local Ray by default, ``--address`` for a
running cluster (``docs/cluster.md``). A trial hands its record and model back to the driver through Ray, and the
driver writes them: the record in the trial's reported result, the model as a Ray Tune checkpoint in ``--storage``
(a local path, a mount the nodes share, or a cloud URI). A trial whose worker died is run again, up to
``--max-failures`` times, and the runs that failed on every try are named at the end (exit status 1, the finished
runs kept). The sweep resumes: a run whose JSON exists on the driver is skipped, and a JSON is written whole (to a
temporary name, then renamed), so a sweep killed or started again later loses nothing already written.
``--dry-run`` lists what would run and an estimate of its wall-clock.

    pip install -e ".[sweep]"
    python benchmarks/reproduce.py --dry-run
    python benchmarks/reproduce.py --families Reach2D-v0 Peg2D-v0 --methods peril metail --seeds 0 1 2
    python benchmarks/reproduce.py --families Multi2D-v0 --methods peril --held-out Stick2D   # out-of-family
    python benchmarks/reproduce.py --families Peg2D-v0 --methods peril --set n_demos=1        # the k study
    python benchmarks/reproduce.py --families Reach2D-v0 --methods peril --condition altered  # meta-test condition
    python benchmarks/reproduce.py --families Peg2D-v0 --methods peril --condition exact altered truncated

``--condition`` (``exact``, ``altered``, ``truncated``: ``sb3_peril/meta_test_conditions.py``) sets what the test
tasks' demonstrations show, along the curve and at the end; it is recorded in the JSON and tags the file name. More
than one (``--condition exact altered truncated``) evaluates the final model under each of the others too, in the
JSON's ``conditions``: one training serves every condition's table.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from ray_trials import run_trials

from sb3_peril.zoo.configs import BUDGETS

BENCHMARKS = Path(__file__).resolve().parent
RESULTS = BENCHMARKS / "results" / "reproduce"
FAMILIES = ("Reach2D-v0", "Peg2D-v0", "Stick2D-v0", "Key2D-v0", "Reach3D-v0")
#: the methods of Table 1 (the baselines as tuned) and PEARL's recipe as written (MetaIL's tuning chose its recipe as
#: written: ``metail`` and ``metail_paper`` are the same preset, run once)
METHODS = ("peril", "peril_a", "metail", "pearl", "pearl_paper", "noisy_bc")
HELD_OUT_FAMILIES = ("Reach2D", "Peg2D", "Stick2D", "Key2D")
#: rough seconds of one cpu-budget run (30,240 env steps) at 1 thread (measured: benchmarks/results/learning_cpu.md),
#: and of a Noisy-BC fit, for --dry-run when no run of the method has finished yet; the estimate is linear in the
#: planned env steps, so it is rough for budgets of other shapes
DEFAULT_TRAIN_SECONDS_PER_STEP = 480.0 / 30_240
DEFAULT_NOISY_BC_SECONDS = 60.0


def run_name(env_id: str, method: str, seed: int, budget: str, tag: str = "") -> str:
    return f"{env_id}_{method}{tag}_s{seed}_{budget}"


def planned_runs(args: argparse.Namespace) -> list[dict[str, Any]]:
    """Every run of the sweep, as the config its trial receives."""
    overrides = {k: yaml.safe_load(v) for k, v in (pair.split("=", 1) for pair in args.set)}
    tag = "".join(f"+{k}={v}" for k, v in sorted(overrides.items()))
    tag += f"+held_out={args.held_out}" if args.held_out else ""
    condition, *extra_conditions = args.condition
    tag += "" if condition == "exact" else f"+condition={condition}"

    def config(env_id: str, method: str, seed: int) -> dict[str, Any]:
        name = run_name(env_id, method, seed, args.budget, tag)
        return {
            "env_id": env_id,
            "method": method,
            "seed": seed,
            "budget": args.budget,
            "eval_freq": args.eval_freq,
            "n_trials": args.n_trials,
            "n_rollouts": args.n_rollouts,
            "n_timesteps": args.n_timesteps,
            "overrides": overrides,
            "held_out": args.held_out,
            "condition": condition,
            "extra_conditions": extra_conditions,
            "path": str(args.out_dir / f"{name}.json"),
            "model_path": None if method == "noisy_bc" else str(args.out_dir / "models" / f"{name}.zip"),
            "command": "python " + " ".join(sys.argv),
        }

    return [config(env_id, method, seed) for env_id in args.families for method in args.methods for seed in args.seeds]


def planned_timesteps(run: dict[str, Any]) -> int | None:
    """The environment steps ``run`` collects (``None`` for Noisy-BC, which collects none)."""
    if run["method"] == "noisy_bc":
        return None
    if run["n_timesteps"] is not None:
        return int(run["n_timesteps"])
    from bench_learning import budget_config  # imports torch and SB3: only when estimating

    return int({**budget_config(run["env_id"], run["method"], run["budget"]), **run["overrides"]}["n_timesteps"])


def estimate_seconds(runs: Sequence[dict[str, Any]], out_dir: Path, slots: int) -> float:
    """Wall-clock estimate of ``runs`` on ``slots`` parallel trials: the planned environment steps at the seconds per
    step of the finished runs of the same method (any budget), or, for Noisy-BC, their mean seconds."""
    per_step: dict[str, list[float]] = {}
    for path in out_dir.glob("*.json"):
        record = json.loads(path.read_text())
        steps = record.get("num_timesteps") or 0
        total = float(record["wall_s"]["total"])
        per_step.setdefault(record["method"], []).append(total / steps if steps else total)
    total = 0.0
    for run in runs:
        steps = planned_timesteps(run)
        rates = per_step.get(run["method"])
        if steps is None:
            total += float(np.mean(rates)) if rates else DEFAULT_NOISY_BC_SECONDS
        else:
            total += steps * (float(np.mean(rates)) if rates else DEFAULT_TRAIN_SECONDS_PER_STEP)
    return total / max(slots, 1)


#: a test's fault: ``<run>`` or ``<run>:<marker file>`` entries, comma-separated; the trial of each named run kills
#: its worker process as it starts, on every try, or, with a marker file, only on the try that creates it
KILL_TRIAL = "REPRODUCE_KILL_TRIAL"


def kill_if_asked(name: str) -> None:
    """Exit the trial's process at once (as a preempted node would) when ``REPRODUCE_KILL_TRIAL`` names run ``name``."""
    for entry in filter(None, os.environ.get(KILL_TRIAL, "").split(",")):
        run, _, marker = entry.partition(":")
        if run != name:
            continue
        if marker:
            try:
                Path(marker).open("x").close()
            except FileExistsError:
                continue  # killed once already
        os._exit(17)


def run_trial(trial_config: dict[str, Any]) -> None:
    """One run (``trial_config["run"]``, from :func:`planned_runs`), in a Ray Tune trial on any node: meta-train (or
    fit Noisy-BC) on the device Ray gave it, evaluate along the way and at the end, and report the record (and the
    model, as a checkpoint in the run's storage) back to the driver, which writes them (:func:`keep_result`)."""
    config = trial_config["run"]
    kill_if_asked(Path(config["path"]).stem)
    import tempfile

    import ray
    import torch as th
    from ray import tune

    sys.path.insert(0, str(BENCHMARKS))
    from ray_trials import torch_threads, trial_device
    from sweep_run import measure_run  # imported in the trial's process

    th.set_num_threads(torch_threads(ray.get_runtime_context().get_assigned_resources()))
    with tempfile.TemporaryDirectory() as folder:
        model = Path(folder) / "model.zip" if config["model_path"] else None
        device = trial_device(ray.get_gpu_ids())
        record = measure_run({**config, "model_path": str(model) if model else None, "device": device})
        checkpoint = tune.Checkpoint.from_directory(folder) if model else None
        tune.report({"record": json.dumps(record), "total_s": record["wall_s"]["total"]}, checkpoint=checkpoint)


def keep_result(run: dict[str, Any], result: dict[str, Any], checkpoint: Any) -> None:
    """On the driver, as a trial finishes: its model from the checkpoint to ``run["model_path"]``, then its record to
    ``run["path"]`` (last, so that a run whose JSON exists has its model too)."""
    import shutil

    from bench_learning import write_json

    if run["model_path"]:
        target = Path(run["model_path"])
        target.parent.mkdir(parents=True, exist_ok=True)
        with checkpoint.as_directory() as folder:
            shutil.copyfile(Path(folder) / "model.zip", target.with_suffix(".tmp"))
        target.with_suffix(".tmp").replace(target)
    write_json(Path(run["path"]), json.loads(result["record"]))


def sweep(todo: list[dict[str, Any]], args: argparse.Namespace) -> None:
    """Run ``todo`` on Ray; raise ``SystemExit`` naming the runs that failed on every try (the others are kept)."""
    resources = {"cpu": args.cpus_per_trial, "gpu": args.gpus_per_trial}
    storage = args.storage or args.out_dir / "ray"
    outcome = run_trials(
        run_trial,
        todo,
        "reproduce",
        storage,
        args.max_concurrent,
        args.address,
        resources=resources,
        max_failures=args.max_failures,
        on_complete=keep_result,
    )
    if outcome.failed:
        lines = [f"  {Path(run['path']).stem}: {error}" for run, error in outcome.failed]
        raise SystemExit(
            f"{len(outcome.failed)} of {len(todo)} runs failed on all {args.max_failures + 1} tries "
            f"({len(outcome.finished)} finished and kept):\n" + "\n".join(lines)
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--families", nargs="+", default=list(FAMILIES))
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--budget", default="cpu", choices=BUDGETS)
    parser.add_argument("--eval-freq", type=int, default=10_000, help="environment steps between evaluations")
    parser.add_argument("--n-trials", type=int, default=5)
    parser.add_argument("--n-rollouts", type=int, default=10)
    parser.add_argument("--n-timesteps", type=int, default=None, help="override the budget's n_timesteps (smoke runs)")
    parser.add_argument("--set", nargs="*", default=[], help="PERIL option or budget overrides, name=value (YAML values)")
    parser.add_argument(
        "--held-out",
        default=None,
        choices=HELD_OUT_FAMILIES,
        help="out-of-family study (with --families Multi2D-v0): meta-train without this family, evaluate on its test tasks",
    )
    parser.add_argument(
        "--condition",
        nargs="+",
        default=["exact"],
        choices=("exact", "altered", "truncated"),
        help="what the test tasks' demonstrations show (sb3_peril/meta_test_conditions.py): the first along the curve "
        "and in the run's rows and file name, every other one on the final model, in the JSON's 'conditions'",
    )
    parser.add_argument("--out-dir", type=Path, default=RESULTS)
    parser.add_argument("--address", default=None, help="a running Ray cluster (default: a local Ray)")
    parser.add_argument("--max-concurrent", type=int, default=0, help="most trials at once (0: as the resources allow)")
    parser.add_argument("--cpus-per-trial", type=float, default=1.0, help="CPUs each trial asks Ray for (torch's threads)")
    parser.add_argument(
        "--gpus-per-trial", type=float, default=0.0, help="GPUs each trial asks Ray for (fractions share one); >0: cuda"
    )
    parser.add_argument("--max-failures", type=int, default=2, help="retries of a trial whose worker died or that failed")
    parser.add_argument(
        "--storage",
        default=None,
        help="Ray Tune's storage for the models on their way (default <out-dir>/ray; a cluster "
        "of several machines needs a shared mount or a cloud URI)",
    )
    parser.add_argument("--dry-run", action="store_true", help="list what would run and the estimated wall-clock")
    args = parser.parse_args()
    if args.eval_freq < 1:
        raise SystemExit(f"--eval-freq must be a positive number of environment steps, got {args.eval_freq}")
    if args.held_out and args.families != ["Multi2D-v0"]:
        raise SystemExit(f"--held-out needs --families Multi2D-v0, got --families {' '.join(args.families)}")
    runs = planned_runs(args)
    todo = [run for run in runs if not Path(run["path"]).exists()]
    slots = args.max_concurrent or max(1, int((os.cpu_count() or 1) // max(args.cpus_per_trial, 1e-3)))
    hours = estimate_seconds(todo, args.out_dir, slots) / 3600
    print(f"{len(runs)} runs, {len(runs) - len(todo)} done, {len(todo)} to run (about {hours:.1f} h on {slots} slots)")
    if args.dry_run:
        for run in todo:
            print(f"  {Path(run['path']).stem}")
        return
    if todo:
        start = time.perf_counter()
        sweep(todo, args)
        print(f"ran {len(todo)} runs in {math.ceil(time.perf_counter() - start)} s")


if __name__ == "__main__":
    main()
