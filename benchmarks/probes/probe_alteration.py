"""How the ``altered`` meta-test condition's difficulty grows with the size of its move, on a saved model.

README "Meta-test conditions" sizes each family's move so that the frozen posterior solves at most 40% of the trials
within 3 rollouts (there is nothing for adaptation to show otherwise). For each ``--distances`` value (metres; the
env must take ``alteration_distance``, as ``Reach3D-v0`` does) this measures the evaluation protocol's ``altered``
rows on validation tasks (drawn as ``bench_learning.py --split validation`` draws them, never the test split): the
adaptive row with ``--belief`` (default: the model's option), frozen, frozen with the posterior's std widened 10x, and
the oracle (demonstrations of the true task); each as zero-shot / within 3 / within ``--n-rollouts`` rollouts, one
printed line per distance.

    python benchmarks/probes/probe_alteration.py --env Reach3D-v0 --model <run>.zip --distances 0.022 0.03 0.035 0.05
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/, where bench_learning (the protocol) is

import gymnasium as gym
import torch as th
from bench_learning import meta_test_tasks, protocol

import peril_envs  # noqa: F401  (registers the env ids)
from sb3_peril import PERIL
from sb3_peril.peril.particle_belief import BELIEFS

#: the protocol's rows under ``altered``, in the printed order
ROWS = ("adaptive", "frozen", "frozen_wide", "oracle")


def rates(row: dict[str, Any]) -> str:
    """``row``'s zero-shot / within 3 rollouts / within all its rollouts success, in %."""
    return f"{100 * row['zero_shot_rate']:.0f}/{100 * row['success_after_3']:.0f}/{100 * (1 - row['unsolved_rate']):.0f}"


def probe(
    env_id: str, model_path: Path, distance: float, belief: str | None, n_trials: int, n_rollouts: int
) -> dict[str, dict[str, Any]]:
    """The protocol's ``altered`` rows of the model at ``model_path`` on ``env_id``'s validation tasks, the goal moved
    by ``distance``."""
    env = gym.make(env_id, alteration_distance=distance)
    model = PERIL.load(model_path, env=env, device="cpu")
    tasks, demos = meta_test_tasks(env, env_id, len(model.train_tasks), len(model.test_tasks), model.n_demos, "validation")
    rows, _ = protocol(model, tasks, demos, n_rollouts, n_trials, "altered", belief)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env", default="Reach3D-v0")
    parser.add_argument("--model", type=Path, required=True, help="a bench_learning.py --split validation run's model")
    parser.add_argument("--distances", type=float, nargs="+", required=True, help="the goal's move, metres")
    parser.add_argument("--belief", choices=BELIEFS, default=None, help="the adaptive row's (default: the model's)")
    parser.add_argument("--n-trials", type=int, default=5)
    parser.add_argument("--n-rollouts", type=int, default=10)
    args = parser.parse_args()
    th.set_num_threads(1)
    belief = args.belief or "the model's"
    print(
        f"{args.model.name}, {args.env} validation tasks, altered, {args.n_trials} trials x {args.n_rollouts} rollouts "
        f"per task, adaptive belief {belief}; zero-shot / within 3 / within {args.n_rollouts} (%)",
        flush=True,
    )
    for distance in args.distances:
        start = time.perf_counter()
        rows = probe(args.env, args.model, distance, args.belief, args.n_trials, args.n_rollouts)
        cells = "  ".join(f"{name} {rates(rows[name])}" for name in ROWS)
        print(f"move {distance:g}: {cells}  ({time.perf_counter() - start:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
