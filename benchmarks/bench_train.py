"""Benchmark: one PERIL gradient step (R=16 tasks x 256) against one SB3 SAC step at batch 4096, and collection speed.

Both models see the same observation/action sizes (Reach2D-v0) and train from buffers filled with random data, so
only the update itself is timed. Collection is timed as PERIL's ``learn`` with no gradient steps (initial collection
plus epochs), in env steps per second, next to the raw env's random-action steps per second.

    python benchmarks/bench_train.py [--steps 30] [--threads 2] [--env Reach2D-v0]

The printed report is also written to ``benchmarks/results/bench_train.txt``.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import time

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3 import SAC

import peril_envs
from sb3_peril import PERIL, Demonstrations
from sb3_peril.peril.task_setup import build_task_buffers


def synthetic_demos(tasks: list, obs_dim: int, action_dim: int, k: int, horizon: int, rng: np.random.Generator) -> list:
    return [
        Demonstrations(
            observations=rng.uniform(-1, 1, (k, horizon, obs_dim)),
            actions=rng.uniform(-1, 1, (k, horizon, action_dim)),
            sparse_rewards=(rng.random((k, horizon)) < 0.2).astype(np.float32),
            next_observations=rng.uniform(-1, 1, (k, horizon, obs_dim)),
            task=task,
        )
        for task in tasks
    ]


def fill_peril(model: PERIL, rng: np.random.Generator, per_task: int) -> None:
    buffers = model.task_buffers = build_task_buffers(model.policy, model, model.buffer_size)
    obs_dim, action_dim, horizon = buffers.obs_dim, buffers.action_dim, buffers.horizon
    for task in range(buffers.n_tasks):
        for _ in range(per_task // horizon):
            buffers.add_trajectory(
                task,
                rng.uniform(-1, 1, (horizon, obs_dim)),
                rng.uniform(-1, 1, (horizon, action_dim)),
                rng.normal(size=horizon),
                (rng.random(horizon) < 0.2).astype(np.float32),
                rng.uniform(-1, 1, (horizon, obs_dim)),
                np.zeros(horizon),
                rng.normal(size=model.latent_dim),
                rng.normal(size=horizon) - 3.0,
            )


def time_steps(fn, steps: int, warmup: int = 3) -> float:
    fn(warmup)
    start = time.perf_counter()
    fn(steps)
    return (time.perf_counter() - start) / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env", default="Reach2D-v0")
    parser.add_argument("--steps", type=int, default=30, help="gradient steps timed per model")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=5, help="interleaved PERIL/SAC timing rounds")
    parser.add_argument("--collect-steps", type=int, default=2400)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results", "bench_train.txt"))
    args = parser.parse_args()
    th.set_num_threads(args.threads)
    rng = np.random.default_rng(0)
    lines = [
        f"command: python {' '.join(sys.argv)}",
        f"date: {datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds')}",
        f"machine: {platform.node()} {platform.processor() or platform.machine()}, {os.cpu_count()} cpus, "
        f"torch {th.__version__} with {th.get_num_threads()} threads, device {args.device}",
    ]

    env = gym.make(args.env)
    obs_dim, action_dim = env.observation_space.shape[0], env.action_space.shape[0]
    train, test = peril_envs.task_split(args.env, 40, 10)
    demos = synthetic_demos(train, obs_dim, action_dim, 3, 60, rng)
    peril = PERIL(args.env, demonstrations=demos, train_tasks=train, test_tasks=test, device=args.device, seed=0)
    fill_peril(peril, rng, per_task=1200)
    from stable_baselines3.common.logger import configure

    peril.set_logger(configure(None, []))

    sac = SAC("MlpPolicy", env, gamma=0.98, ent_coef=0.1, buffer_size=50_000, device=args.device, seed=0)
    sac.set_logger(configure(None, []))
    n = 48_000
    assert sac.replay_buffer is not None
    buffer = sac.replay_buffer
    buffer.observations[:n] = rng.uniform(-1, 1, buffer.observations[:n].shape)
    buffer.next_observations[:n] = rng.uniform(-1, 1, buffer.next_observations[:n].shape)
    buffer.actions[:n] = rng.uniform(-1, 1, buffer.actions[:n].shape)
    buffer.rewards[:n] = rng.normal(size=buffer.rewards[:n].shape)
    buffer.pos = n
    # interleaved rounds, so that a change of load on a shared machine hits both models alike
    rounds = max(args.rounds, 1)
    per_round = max(args.steps // rounds, 1)
    peril.train(3, 256)
    sac.train(3, 4096)
    peril_times, sac_times = [], []
    for _ in range(rounds):
        peril_times.append(time_steps(lambda n: peril.train(n, 256), per_round, warmup=1))
        sac_times.append(time_steps(lambda k: sac.train(k, 4096), per_round, warmup=1))
    ratios = [p / q for p, q in zip(peril_times, sac_times)]
    t_peril, t_sac = float(np.median(peril_times)), float(np.median(sac_times))
    lines += [
        f"PERIL gradient step (R=16 x 256 = 4096 rows, encoder on 16 x {3 * 60 + 64 + 60} context rows, BC 16 x 64): "
        f"{1000 * t_peril:.1f} ms (median)",
        f"SB3 SAC gradient step (batch 4096): {1000 * t_sac:.1f} ms (median)",
        f"ratio PERIL / SAC: {float(np.median(ratios)):.2f}x median of {rounds} interleaved rounds "
        f"(min {min(ratios):.2f}x, max {max(ratios):.2f}x; goal <= 1.6x)",
    ]

    # collection: env steps/s of PERIL's meta-training loop without gradient steps, vs the raw env
    collector = PERIL(
        args.env,
        demonstrations=demos,
        train_tasks=train,
        test_tasks=test,
        device=args.device,
        seed=0,
        gradient_steps=0,
        pretraining_steps=0,
        initial_steps=60,
    )
    collector.set_logger(configure(None, []))
    start = time.perf_counter()
    collector.learn(total_timesteps=args.collect_steps, log_interval=0)
    collect_rate = collector.num_timesteps / (time.perf_counter() - start)
    env.reset(seed=0)
    start = time.perf_counter()
    for _i in range(args.collect_steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    raw_rate = args.collect_steps / (time.perf_counter() - start)
    lines += [
        f"collection ({args.env}, n_envs=1, policy + posterior updates): {collect_rate:,.0f} env steps/s",
        f"raw {args.env} through gym.make, random actions: {raw_rate:,.0f} env steps/s",
    ]
    report = "\n".join(lines)
    print(report)
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as f:
        f.write(report + "\n")


if __name__ == "__main__":
    main()
