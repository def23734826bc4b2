"""The evaluation protocol's wall-clock: trials one at a time (``evaluate_tasks(..., n_envs=1)``) against trials side by
side (the default ``n_envs``, :data:`sb3_peril.peril.evaluation.PARALLEL_TRIALS`), on the same model, tasks and
demonstrations.

For each env: a PERIL model of the variant at the budget (not trained: the cost of a rollout step does not depend on
the weights, and an untrained policy runs every episode to its horizon), the budget's test tasks with their
demonstrations (made once, outside the timing), then ``--rounds`` rounds, each timing both ways in turns, so that a
change in the machine's load slows both. Reports the median seconds of each and their ratio, and per env step of the
trials. The posterior belief (``belief="posterior"``), as the frozen ablation and every preset but Reach2D's use it.
Writes what it prints to ``--output`` with the command, machine, date, load average and ``--note``.

Usage: ``python benchmarks/bench_evaluation.py [--env Reach2D-v0 Peg2D-v0] [--budget cpu] [--n-trials 5]
[--n-rollouts 10] [--rounds 3] [--threads 1] [--output ...] [--note "..."]``
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import gymnasium as gym
import torch as th
from bench_learning import budget_config, meta_test_tasks
from bench_log import BenchLog

from sb3_peril import PERIL
from sb3_peril.peril.evaluation import PARALLEL_TRIALS
from sb3_peril.zoo import BUDGETS


def time_evaluation(env_id: str, variant: str, budget: str, n_trials: int, n_rollouts: int, rounds: int) -> dict[str, float]:
    """Median seconds of the protocol's evaluation one trial at a time (``"alone"``) and side by side (``"side"``), and
    the env steps each ran (``"steps"``)."""
    config = budget_config(env_id, variant, budget)
    config.pop("n_timesteps", None)
    model = PERIL(env_id, variant=variant, seed=0, device="cpu", **config)
    env = gym.make(env_id)
    tasks, demos = meta_test_tasks(env, env_id, config["n_train_tasks"], config["n_test_tasks"], config["n_demos"])
    seconds: dict[int, list[float]] = {1: [], PARALLEL_TRIALS: []}
    steps = 0
    for _ in range(rounds):
        for n_envs in seconds:
            start = time.perf_counter()
            summary = model.evaluate_tasks(
                tasks, demos, n_rollouts, seed=0, n_trials=n_trials, belief="posterior", n_envs=n_envs
            )
            seconds[n_envs].append(time.perf_counter() - start)
            steps = int(sum(r.lengths.sum() for r in summary["results"]))
    return {"alone": statistics.median(seconds[1]), "side": statistics.median(seconds[PARALLEL_TRIALS]), "steps": steps}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", nargs="+", default=["Reach2D-v0"], help="env ids (default: %(default)s)")
    parser.add_argument("--variant", default="peril")
    parser.add_argument("--budget", default="cpu", choices=BUDGETS)
    parser.add_argument("--n-trials", type=int, default=5, help="trials per test task (default: the protocol's 5)")
    parser.add_argument("--n-rollouts", type=int, default=10, help="rollouts per trial (default: the protocol's 10)")
    parser.add_argument("--rounds", type=int, default=3, help="rounds of both ways in turns (default: %(default)s)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default: %(default)s, as the sweep's runs)")
    parser.add_argument("--output", type=Path, default=Path(__file__).parent / "results" / "bench_evaluation.txt")
    parser.add_argument("--note", default="", help="a line about the conditions (written to the results)")
    args = parser.parse_args()
    th.set_num_threads(args.threads)

    log = BenchLog(args.note, f"torch {th.__version__} with {th.get_num_threads()} threads")
    say = log.say
    header = ["env steps", "alone s", "side s", "alone ms/step", "side ms/step", "ratio"]
    say(f"{'env':18s} " + " ".join(f"{h:>{w}s}" for h, w in zip(header, (10, 8, 8, 14, 13, 6))))
    for env_id in args.env:
        t = time_evaluation(env_id, args.variant, args.budget, args.n_trials, args.n_rollouts, args.rounds)
        per_step = 1000.0 / max(t["steps"], 1)
        say(
            f"{env_id:18s} {t['steps']:10,.0f} {t['alone']:8.1f} {t['side']:8.1f} {t['alone'] * per_step:14.3f} "
            f"{t['side'] * per_step:13.3f} {t['side'] / t['alone']:6.2f}"
        )
    say(f"(side: up to {PARALLEL_TRIALS} trials side by side; ratio: side / alone, median of {args.rounds} rounds)")
    log.write(args.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
