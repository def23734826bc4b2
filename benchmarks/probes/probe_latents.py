"""What a saved model's task belief encodes: how well each field of the task (the goal's coordinates, Key2D's angle
alpha) is read back from the posterior mean of its demonstrations, by a linear probe.

For ``--n-tasks`` validation tasks (drawn as ``bench_learning.py --split validation`` draws them, never the test
split), each with ``k`` demonstrations, the posterior mean ``z`` of the demonstrations; then, per task field, the
cross-validated R^2 of a ridge regression from ``z`` to the field (5 folds; 1 is a perfect read, 0 no better than the
mean). Issue 19 asks why PERIL-A loses Key2D: its auxiliary loss trains ``z`` to predict the task descriptor, which
is the goal position alone (the paper's A.3), not alpha.

    python benchmarks/probes/probe_latents.py <model.zip> [<model.zip> ...] --env Key2D-v0 [--n-tasks 60]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/, where bench_learning (the protocol) is

import gymnasium as gym
import numpy as np
import torch as th
from bench_learning import VALIDATION_DEMO_SEED, VALIDATION_SEED
from sklearn.linear_model import RidgeCV
from sklearn.model_selection import cross_val_score

import peril_envs  # noqa: F401  (registers the ids)
from sb3_peril import PERIL, generate_demonstrations
from sb3_peril.task_interface import task_to_dict


def task_fields(tasks: list[Any]) -> dict[str, np.ndarray]:
    """The numeric fields of ``tasks`` that vary (``goal_0``, ``goal_1``, ..., ``alpha``), one value per task."""
    rows = [task_to_dict(task) for task in tasks]
    fields: dict[str, np.ndarray] = {}
    for name in rows[0]:
        values = [row[name] for row in rows]
        if isinstance(values[0], list):
            for i in range(len(values[0])):
                fields[f"{name}_{i}"] = np.array([v[i] for v in values], dtype=np.float64)
        elif isinstance(values[0], (int, float)):
            fields[name] = np.array(values, dtype=np.float64)
    return {name: v for name, v in fields.items() if np.ptp(v) > 0}


def posterior_means(model: PERIL, env: gym.Env, tasks: list[Any], k: int) -> np.ndarray:
    """The posterior mean of each task's ``k`` demonstrations, ``[n_tasks, |z|]``."""
    demos = generate_demonstrations(env, tasks, k, seed=VALIDATION_DEMO_SEED)
    with th.no_grad():
        return np.stack([model.policy.posterior(model.policy.as_context(d))[0].cpu().numpy() for d in demos])


def probe(latents: np.ndarray, fields: dict[str, np.ndarray], folds: int = 5) -> dict[str, float]:
    """Cross-validated R^2 of a ridge regression from ``latents`` to each field."""
    ridge = RidgeCV(alphas=np.logspace(-3, 3, 13))
    return {name: float(np.mean(cross_val_score(ridge, latents, y, cv=folds, scoring="r2"))) for name, y in fields.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("models", nargs="+", type=Path)
    parser.add_argument("--env", default="Key2D-v0")
    parser.add_argument("--n-tasks", type=int, default=60)
    args = parser.parse_args()
    env = gym.make(args.env)
    tasks = env.unwrapped.sample_tasks(args.n_tasks, rng=np.random.default_rng(VALIDATION_SEED))  # type: ignore[attr-defined]
    fields = task_fields(tasks)
    print(f"{args.env}: {args.n_tasks} validation tasks, linear probe R^2 (5-fold) of each task field from z")
    print("| model | variant | " + " | ".join(fields) + " |")
    print("| --- | --- | " + " | ".join("---" for _ in fields) + " |")
    for path in args.models:
        model = PERIL.load(path, env=gym.make(args.env), device="cpu")
        scores = probe(posterior_means(model, env, tasks, model.n_demos), fields)
        print(f"| {path.name} | {model.variant} | " + " | ".join(f"{scores[name]:.2f}" for name in fields) + " |")


if __name__ == "__main__":
    main()
