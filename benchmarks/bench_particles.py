"""The particle belief's two meta-test settings on a saved model, side by side: success of the adaptive row on the
validation tasks for each ``condition:margin:width`` (``SWITCH_MARGIN`` in nats, ``PRIOR_WIDTH`` in bank spacings;
``sb3_peril/peril/particle_belief.py``), with the evaluation protocol's trials (10 tasks x 5 trials x 10 rollouts).

    python benchmarks/bench_particles.py --env Reach2D-v0 --model <run>.zip exact:3:2 altered:3:2 altered:0:1

The model is a ``bench_learning.py --split validation`` run's saved model, trained with ``w_reward`` > 0. Settings are
chosen on validation tasks only; the printed lines are the results (one per setting).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import gymnasium as gym
import torch as th
from bench_learning import EVAL_SEED, meta_test_tasks

import peril_envs  # noqa: F401  (registers the env ids)
from sb3_peril import PERIL
from sb3_peril.peril import particle_belief


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env", required=True)
    parser.add_argument("--model", type=Path, required=True)
    parser.add_argument("settings", nargs="+", help="condition:margin:width, e.g. altered:3:2")
    parser.add_argument("--n-trials", type=int, default=5)
    parser.add_argument("--n-rollouts", type=int, default=10)
    args = parser.parse_args()
    th.set_num_threads(1)
    env = gym.make(args.env)
    model = PERIL.load(args.model, env=env, device="cpu")
    tasks, demos = meta_test_tasks(env, args.env, len(model.train_tasks), len(model.test_tasks), model.n_demos, "validation")
    print(f"{args.model.name}, validation tasks, {args.n_trials} trials x {args.n_rollouts} rollouts per task", flush=True)
    for setting in args.settings:
        condition, margin, width = setting.split(":")
        particle_belief.SWITCH_MARGIN, particle_belief.PRIOR_WIDTH = float(margin), float(width)
        start = time.perf_counter()
        summary = model.evaluate_tasks(
            tasks,
            None if condition == "altered" else demos,
            args.n_rollouts,
            seed=EVAL_SEED,
            n_trials=args.n_trials,
            condition=condition,
            belief="particles",
        )
        print(
            f"{args.env} {condition} margin {margin} width {width}: zero-shot {summary['zero_shot_rate']:.2f}, within 3 "
            f"{summary['success_after_3']:.2f}, within {args.n_rollouts} {1 - summary['unsolved_rate']:.2f} "
            f"({time.perf_counter() - start:.0f} s)",
            flush=True,
        )


if __name__ == "__main__":
    main()
