"""Task inference after pre-training alone: how well the encoder reads a task from new demonstrations.

Builds PERIL at a budget (default ``cpu``) with any option overridden, runs the initial collection and the
pre-training only (no RL), then, on *validation* tasks (drawn with their own seed, never the test split), reports
the zero-shot rate (one rollout per task from the demonstrations' posterior) and how far apart the posterior means of
different tasks are, in posterior standard deviations. It is the ablation behind the task-inference options of
``sb3_peril/peril/presets.py``.

    python benchmarks/bench_pretraining.py --env Peg2D-v0 --set task_inference=paper
    python benchmarks/bench_pretraining.py --env Reach3D-v0 --set n_train_tasks=40

Each run writes what it printed to a new file, ``--out`` or by default
``benchmarks/results/pretraining/<env>_<variant>[+overrides]_s<seed>_<budget>.txt``; an existing file is refused
unless ``--force``, and the committed ``benchmarks/results/pretraining.txt`` (the runs before this rule) is never
written.
"""

from __future__ import annotations

import argparse
import datetime
import itertools
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
import yaml
from bench_learning import VALIDATION_DEMO_SEED, VALIDATION_SEED, budget_config

from sb3_peril import PERIL
from sb3_peril.demonstrations import generate_demonstrations
from sb3_peril.peril.collection import action_dist_params
from sb3_peril.zoo import BUDGETS

RESULTS = Path(__file__).resolve().parent / "results"


def parse_overrides(pairs: list[str]) -> dict[str, Any]:
    """``name=value`` pairs, each value read as YAML (``false``, ``40``, ``1e-3``, ``mse``)."""
    overrides = {}
    for pair in pairs:
        if "=" not in pair:
            raise SystemExit(f"--set takes name=value pairs, got {pair!r}")
        name, value = pair.split("=", 1)
        overrides[name] = yaml.safe_load(value)
    return overrides


def default_output(env_id: str, variant: str, overrides: dict[str, Any], seed: int, budget: str) -> Path:
    """The result file of a run without ``--out``: one file per env, variant, overrides, seed and budget.

    :param env_id: the env id, e.g. ``"Peg2D-v0"``
    :param variant: the PERIL variant
    :param overrides: the ``--set`` overrides, in the file name as ``+name=value``
    :param seed: the training seed
    :param budget: the budget's name
    :return: the path under ``benchmarks/results/pretraining/``
    """
    tag = "".join(f"+{k}={v}" for k, v in sorted(overrides.items()))
    return RESULTS / "pretraining" / f"{env_id}_{variant}{tag}_s{seed}_{budget}.txt"


def check_new(path: Path, force: bool) -> None:
    """Refuse an existing result file unless ``force``.

    :param path: the result file
    :param force: allow replacing an existing file
    :raises SystemExit: when ``path`` exists and ``force`` is not set
    """
    if path.exists() and not force:
        raise SystemExit(f"{path} exists: pass --force to replace it, or --out to write elsewhere")


def write_new(path: Path, report: str, force: bool) -> None:
    """Write ``report`` to ``path``, a new file unless ``force`` (then an existing one is replaced, never appended to).

    :param path: the result file
    :param report: the text to write
    :param force: replace an existing file instead of refusing
    :raises SystemExit: when ``path`` exists and ``force`` is not set
    """
    check_new(path, force)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(report + "\n")


def actor_std_on_demonstrations(model: PERIL, demos: list[Any]) -> float:
    """The median std (pre-tanh) of the actor's Gaussian over the states of ``demos`` (one set per task), each task's
    with the posterior mean of its demonstrations: what the stochastic rollouts add to the actor's mean."""
    stds = []
    with th.no_grad():
        for task_demos in demos:
            mean, _ = model.policy.posterior(model.policy.as_context(task_demos))
            valid = np.arange(task_demos.observations.shape[1])[None, :] < task_demos.lengths[:, None]
            obs = th.as_tensor(task_demos.observations[valid], dtype=th.float32)
            _, log_std = action_dist_params(model.policy.actor, model.policy.actor_input(obs, mean.unsqueeze(0)))
            stds.append(log_std.exp().flatten())
    return float(th.cat(stds).median())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env", default="Peg2D-v0")
    parser.add_argument("--variant", default="peril")
    parser.add_argument("--budget", default="cpu", choices=BUDGETS)
    parser.add_argument("--set", nargs="*", default=[], help="option overrides, name=value")
    parser.add_argument("--n-validation", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--out", type=Path, default=None, help="result file (default: results/pretraining/<run>.txt)")
    parser.add_argument("--force", action="store_true", help="replace the result file if it exists")
    args = parser.parse_args()
    out = args.out or default_output(args.env, args.variant, parse_overrides(args.set), args.seed, args.budget)
    check_new(out, args.force)  # refused before the run, not after it
    th.set_num_threads(args.threads)
    config = budget_config(args.env, args.variant, args.budget)
    config.pop("n_timesteps")
    config.update(parse_overrides(args.set))
    model = PERIL(args.env, variant=args.variant, seed=args.seed, device="cpu", **config)
    start = time.perf_counter()
    model.learn(total_timesteps=model.initial_steps * len(model.train_tasks))  # initial collection + pre-training
    wall = time.perf_counter() - start
    env = model.make_single_env()
    tasks = env.unwrapped.sample_tasks(args.n_validation, rng=np.random.default_rng(VALIDATION_SEED))  # type: ignore[attr-defined]
    demos = generate_demonstrations(env, tasks, model.n_demos, seed=VALIDATION_DEMO_SEED)
    metrics = model.evaluate_tasks(tasks, demos, n_rollouts=1, seed=VALIDATION_SEED)
    # the same rollouts on the actor's mean: pre-training's mse L_bc does not train the actor's std
    mean_metrics = model.evaluate_tasks(tasks, demos, n_rollouts=1, seed=VALIDATION_SEED, deterministic=True)
    actor_std = actor_std_on_demonstrations(model, demos)
    means, stds = model.policy.demonstration_posteriors(demos)
    separations = [
        float(np.linalg.norm(means[i] - means[j]) / max(stds[i].max(), stds[j].max()))
        for i, j in itertools.combinations(range(len(tasks)), 2)
    ]
    lines = [
        f"command: python {' '.join(sys.argv)}",
        f"date: {datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds')}; machine: {platform.node()}, "
        f"{os.cpu_count()} cpus, torch {th.__version__} with {th.get_num_threads()} threads",
        f"{args.env} {args.variant} {parse_overrides(args.set)}: {model.pretraining_steps} pre-training steps over "
        f"{len(model.train_tasks)} training tasks, {wall:.0f} s; validation zero-shot {metrics['zero_shot_rate']:.2f} "
        f"({len(tasks)} tasks; {mean_metrics['zero_shot_rate']:.2f} acting on the actor's mean); posterior means apart "
        f"by {np.min(separations):.1f} (min) / {np.median(separations):.1f} (median) posterior stds, mean posterior std "
        f"{np.mean(stds):.4f}; the actor's std on the demonstrations' states (pre-tanh, median) {actor_std:.3f}",
        "",
    ]
    report = "\n".join(lines)
    print(report)
    write_new(out, report, args.force)
    print(f"written to {out}")


if __name__ == "__main__":
    main()
