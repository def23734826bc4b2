"""PERIL on Reach2D-v0 within a CPU budget: meta-train, then meta-test on the 10 held-out tasks.

Reports the zero-shot rate, the success within 3 rollouts (K < 3, the acceptance goal is >= 80%), the K-shot
statistics and the wall-clock of training, for a configuration sized for 2 CPU cores.

    python benchmarks/bench_reach2d.py [--epochs 40] [--variant peril] [--threads 1] [--hidden 128]

The printed report is also written to ``benchmarks/results/bench_reach2d_<variant>.txt``.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import time

import torch as th

from sb3_peril import PERIL

#: a CPU budget: 40 train tasks, 16 collected per epoch, 240 + 120 steps each, 300 gradient steps per epoch (R=16 x 64),
#: 128-unit networks; 40 epochs took 1089 s on 1 thread (zero-shot 0.8, success within 3 rollouts 0.9)
CPU_BUDGET = {
    "n_train_tasks": 40,
    "n_test_tasks": 10,
    "tasks_per_epoch": 16,
    "meta_batch_size": 16,
    "steps_prior": 240,
    "steps_posterior": 120,
    "initial_steps": 120,
    "pretraining_steps": 1000,
    "gradient_steps": 300,
    "batch_size": 64,
    "reward_scale": 1.0,
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--epochs", type=int, default=40)
    parser.add_argument("--variant", default="peril")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--gradient-steps", type=int, default=CPU_BUDGET["gradient_steps"])
    parser.add_argument("--batch-size", type=int, default=CPU_BUDGET["batch_size"])
    parser.add_argument("--hidden", type=int, default=128, help="width of the actor/critic/encoder hidden layers")
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    th.set_num_threads(args.threads)
    config = {**CPU_BUDGET, "gradient_steps": args.gradient_steps, "batch_size": args.batch_size}
    h = args.hidden
    config["policy_kwargs"] = {"net_arch": [h, h], "encoder_arch": [h, h], "encoder_feature_dim": min(64, h // 2)}
    model = PERIL("Reach2D-v0", variant=args.variant, n_epochs=args.epochs, seed=args.seed, **config)  # type: ignore[arg-type]
    untrained = model.evaluate_tasks(n_rollouts=3)
    start = time.perf_counter()
    model.learn()
    wall = time.perf_counter() - start
    metrics = model.evaluate_tasks(n_rollouts=10)
    lines = [
        f"command: python {' '.join(sys.argv)}",
        f"date: {datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds')}",
        f"machine: {platform.node()}, {os.cpu_count()} cpus, torch {th.__version__} with {th.get_num_threads()} threads",
        f"config: variant={args.variant} epochs={args.epochs} {config}",
        f"training: {model.num_timesteps} env steps, {model._n_updates} gradient steps, {wall:.0f} s wall-clock",
        f"untrained: zero-shot {untrained['zero_shot_rate']:.2f}, "
        f"success within 3 rollouts {untrained['success_after_3']:.2f}",
        f"trained: zero-shot {metrics['zero_shot_rate']:.2f}, success within 3 rollouts {metrics['success_after_3']:.2f}, "
        f"K-min {metrics['k_min']}, K-mean {metrics['k_mean']}, K-max {metrics['k_max']}",
        f"success rate per rollout: {[round(x, 2) for x in metrics['success_rate_per_rollout']]}",
    ]
    report = "\n".join(lines)
    print(report)
    out = args.out or os.path.join(os.path.dirname(__file__), "results", f"bench_reach2d_{args.variant}.txt")
    os.makedirs(os.path.dirname(out), exist_ok=True)
    with open(out, "w") as f:
        f.write(report + "\n")


if __name__ == "__main__":
    main()
