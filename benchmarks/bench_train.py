"""Benchmark: one PERIL gradient step (R=16 tasks x 256) against one SB3 SAC step at batch 4096, where the PERIL step
spends its time, and collection speed against the raw env.

Both models see the same observation/action sizes (Reach2D-v0) and train from buffers filled with random data (a share
of the tasks shown truncated demonstrations where the family's preset trains under conditions, so that ``L_infer`` is
in the step), so only the update itself is timed, in interleaved rounds (a change of load hits both alike). The
breakdown times the named parts of one PERIL update (:mod:`sb3_peril.peril.losses`, :mod:`sb3_peril.peril.updates`) by
wrapping them. Collection is PERIL's ``learn`` with no gradient steps with ``n_envs`` sub-envs (one batched policy pass
serves them all), in env steps per second, next to the raw env's random-action steps per second through ``gym.make``:
first a run's first collection (the initial collection plus epochs, which also pays the first touch of the freshly
allocated task buffers, about 90 MB at the default ``buffer_size``, and torch's warm-up), then as many steps again in
the steady state of every later epoch. Times are wall-clock and, in brackets, the process's CPU time.

    python benchmarks/bench_train.py [--steps 30] [--threads 2] [--env Reach2D-v0] [--note "..."]

Goals (issue "one house plan"): the PERIL step <= 1.15x SAC's at equal batch; collection >= 50% of the raw env's
speed with n_envs >= 4. The printed report is also written to ``benchmarks/results/bench_train.txt``.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import importlib
import os
import platform
import sys
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.logger import configure

import peril_envs
from sb3_peril import PERIL, Demonstrations
from sb3_peril.meta_test_conditions import CONDITIONS
from sb3_peril.peril import losses
from sb3_peril.peril.context_sampler import ContextSampler
from sb3_peril.peril.precision import PRECISIONS, autocast_dtype
from sb3_peril.peril.presets import ENCODER_TYPES
from sb3_peril.peril.task_setup import build_task_buffers

#: the parts of one PERIL update the breakdown times (module, function name, label)
PARTS = (
    (losses, "_posteriors", "encoder pass over the contexts (+ L_info trajectories)"),
    (losses, "sample_bc_rows", "BC rows drawn"),
    (losses, "_soft_target", "soft target (no grad: actor + target critics)"),
    (losses, "critic_loss", "critic loss (given Q)"),
    (losses, "_frozen_critic_q", "critic on the actor's actions (L_actor)"),
    (losses, "inference_loss", "L_infer (its own rows' encoder pass, frozen actor)"),
    (losses, "reward_loss", "L_reward (the reward decoder, where w_reward > 0)"),
    (importlib.import_module("sb3_peril.peril.peril"), "training_step", "backward pass + optimiser steps"),
)


def synthetic_demos(tasks: list, obs_dim: int, action_dim: int, k: int, horizon: int, rng: np.random.Generator) -> list:
    return [
        Demonstrations(
            observations=rng.uniform(-1, 1, (k, horizon, obs_dim)),
            actions=rng.uniform(-1, 1, (k, horizon, action_dim)),
            # rewarded from a step in the middle on, as an expert that reaches the goal and stays there
            sparse_rewards=(np.arange(horizon)[None, :] >= rng.integers(horizon // 3, 5 * horizon // 6, (k, 1))).astype(
                np.float32
            ),
            next_observations=rng.uniform(-1, 1, (k, horizon, obs_dim)),
            task=task,
        )
        for task in tasks
    ]


def fill_peril(model: PERIL, rng: np.random.Generator, per_task: int) -> None:
    """Random trajectories in every task's buffers, and, where the model trains under conditions
    (``condition_share`` > 0), truncated demonstrations shown to that share of the tasks, as collection would leave
    them: ``L_infer`` then has its contexts, as in a run."""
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
        if rng.random() < model.condition_share:
            buffers.set_shown(
                task, ContextSampler(buffers).truncated_demos(task, model.n_demos, rng), CONDITIONS.index("truncated")
            )


def timed(fn: Callable[[int], Any], steps: int, warmup: int = 1) -> tuple[float, float]:
    """Wall-clock and CPU seconds per step of ``fn(steps)``."""
    fn(warmup)
    wall, cpu = time.perf_counter(), time.process_time()
    fn(steps)
    return (time.perf_counter() - wall) / steps, (time.process_time() - cpu) / steps


@contextlib.contextmanager
def part_timers(totals: dict[str, float]) -> Iterator[None]:
    """Accumulate the CPU time of each of :data:`PARTS` into ``totals`` while active."""
    originals = []
    for module, name, label in PARTS:
        original = getattr(module, name)

        def wrapper(*args: Any, _original: Any = original, _label: str = label, **kwargs: Any) -> Any:
            start = time.process_time()
            try:
                return _original(*args, **kwargs)
            finally:
                totals[_label] += time.process_time() - start

        originals.append((module, name, original))
        setattr(module, name, wrapper)
    try:
        yield
    finally:
        for module, name, original in originals:
            setattr(module, name, original)


def update_report(peril: PERIL, sac: SAC, steps: int, rounds: int) -> list[str]:
    per_round = max(steps // rounds, 1)
    results: dict[str, list[tuple[float, float]]] = {"peril": [], "sac": []}
    for _ in range(rounds):
        results["peril"].append(timed(lambda n: peril.train(n, 256), per_round))
        results["sac"].append(timed(lambda k: sac.train(k, 4096), per_round))
    p_wall, p_cpu = np.median(results["peril"], axis=0)
    s_wall, s_cpu = np.median(results["sac"], axis=0)
    ratios = [p[0] / s[0] for p, s in zip(results["peril"], results["sac"])]
    cpu_ratios = [p[1] / s[1] for p, s in zip(results["peril"], results["sac"])]
    lines = [
        f"PERIL gradient step (R=16 x 256 = 4096 rows, mixed contexts of 3 demos + own trajectories, BC 16 x 64): "
        f"{1000 * p_wall:.1f} ms [{1000 * p_cpu:.1f} ms CPU] (median)",
        f"SB3 SAC gradient step (batch 4096): {1000 * s_wall:.1f} ms [{1000 * s_cpu:.1f} ms CPU] (median)",
        f"ratio PERIL / SAC: {np.median(ratios):.2f}x wall [{np.median(cpu_ratios):.2f}x CPU], median of {rounds} "
        f"interleaved rounds (wall min {min(ratios):.2f}x, max {max(ratios):.2f}x; goal <= 1.15x)",
    ]
    totals: dict[str, float] = defaultdict(float)
    with part_timers(totals):
        _, cpu = timed(lambda n: peril.train(n, 256), per_round)
    lines.append(f"breakdown of the PERIL step (CPU ms per step, {per_round} steps):")
    for _, _, label in PARTS:
        lines.append(f"  {label:58s} {1000 * totals[label] / per_round:7.1f}")
    rest = cpu - sum(totals.values()) / per_round
    lines.append(f"  {'the rest (actor pass, replay/context sampling, logging)':58s} {1000 * rest:7.1f}")
    return lines + matmul_report(peril, sac, per_round)


def matmul_share(train: Callable[[], Any], steps: int) -> tuple[float, float]:
    """Self CPU milliseconds per step of the matrix products (``aten::mm`` / ``addmm`` / ``bmm``) and of every op, under
    ``torch.profiler``, over ``steps`` steps of ``train()``."""
    from torch.profiler import ProfilerActivity, profile

    with profile(activities=[ProfilerActivity.CPU]) as prof:
        train()
    events = prof.key_averages()
    total = sum(event.self_cpu_time_total for event in events)
    matmul = sum(event.self_cpu_time_total for event in events if event.key in ("aten::mm", "aten::addmm", "aten::bmm"))
    return matmul / 1000 / steps, total / 1000 / steps


def matmul_report(peril: PERIL, sac: SAC, steps: int) -> list[str]:
    """How much of each step is matrix products, which only fewer rows or narrower networks make cheaper."""
    p_mm, p_all = matmul_share(lambda: peril.train(steps, 256), steps)
    s_mm, s_all = matmul_share(lambda: sac.train(steps, 4096), steps)
    return [
        f"matrix products (torch.profiler self CPU, {steps} steps): PERIL {p_mm:.1f} of {p_all:.1f} ms per step "
        f"({p_mm / p_all:.0%}), SAC {s_mm:.1f} of {s_all:.1f} ms ({s_mm / s_all:.0%}); PERIL / SAC "
        f"{p_mm / s_mm:.2f}x in matrix products, {(p_all - p_mm) / (s_all - s_mm):.2f}x in everything else"
    ]


def collection_report(env_id: str, demos: list, train: list, test: list, steps: int, device: str) -> list[str]:
    env = gym.make(env_id)
    env.reset(seed=0)
    wall, cpu = time.perf_counter(), time.process_time()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    raw_wall, raw_cpu = steps / (time.perf_counter() - wall), steps / (time.process_time() - cpu)
    lines = [f"raw {env_id} through gym.make, random actions: {raw_wall:,.0f} env steps/s [{raw_cpu:,.0f} per CPU-s]"]
    for n_envs in (1, 4, 8):
        model = PERIL(
            env_id,
            n_envs=n_envs,
            demonstrations=demos,
            train_tasks=train,
            test_tasks=test,
            device=device,
            gradient_steps=0,
            pretraining_steps=0,
            initial_steps=60,
        )
        model.set_logger(configure(None, []))
        # cold: a run's first collection, which also zero-fills the pages of the freshly allocated task buffers on
        # first touch and warms torch up; steady: the same number of steps again, as every later epoch of a run
        for phase, reset in (("first collection of a run, cold buffers", True), ("steady state, after it", False)):
            start_steps = 0 if reset else model.num_timesteps
            wall, cpu = time.perf_counter(), time.process_time()
            model.learn(total_timesteps=steps, log_interval=0, reset_num_timesteps=reset)
            collected = model.num_timesteps - start_steps
            rate_wall = collected / (time.perf_counter() - wall)
            rate_cpu = collected / (time.process_time() - cpu)
            lines.append(
                f"collection, n_envs={n_envs} (DummyVecEnv, one batched policy pass; {phase}): {rate_wall:,.0f} env "
                f"steps/s [{rate_cpu:,.0f} per CPU-s], {rate_wall / raw_wall:.0%} of the raw env [{rate_cpu / raw_cpu:.0%} "
                f"CPU] (goal >= 50% with n_envs >= 4)"
            )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env", default="Reach2D-v0")
    parser.add_argument("--steps", type=int, default=30, help="gradient steps timed per model")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=5, help="interleaved PERIL/SAC timing rounds")
    parser.add_argument("--collect-steps", type=int, default=4800)
    parser.add_argument("--device", default="cpu")
    parser.add_argument(
        "--encoder-precision", default="auto", choices=PRECISIONS, help="PERIL's encoder_precision (auto: PERIL's default)"
    )
    parser.add_argument(
        "--network-precision",
        default="float32",
        choices=PRECISIONS,
        help="PERIL's network_precision, of the actor's and critics' hidden layers (float32: PERIL's default)",
    )
    parser.add_argument(
        "--encoder-type",
        default=None,
        choices=ENCODER_TYPES,
        help="PERIL's encoder_type (default: the preset's for --env's family, with its other family options, e.g. the "
        "pooled encoder and L_infer of Peg2D-v0)",
    )
    parser.add_argument("--note", default="", help="a line for the results file, e.g. what else ran")
    parser.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results", "bench_train.txt"))
    args = parser.parse_args()
    th.set_num_threads(args.threads)
    rng = np.random.default_rng(0)
    lines = [
        f"command: python {' '.join(sys.argv)}",
        f"date: {datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds')}",
        f"machine: {platform.node()} {platform.processor() or platform.machine()}, {os.cpu_count()} cpus, "
        f"torch {th.__version__} with {th.get_num_threads()} threads, device {args.device}; "
        f"load average at start {' '.join(f'{x:.2f}' for x in os.getloadavg())}",
    ]
    if args.note:
        lines.append(f"note: {args.note}")
    env = gym.make(args.env)
    obs_dim, action_dim = env.observation_space.shape[0], env.action_space.shape[0]  # type: ignore[index]
    train, test = peril_envs.task_split(args.env, 40, 10)
    demos = synthetic_demos(train, obs_dim, action_dim, 3, 60, rng)
    peril = PERIL(
        args.env,
        demonstrations=demos,
        train_tasks=train,
        test_tasks=test,
        device=args.device,
        seed=0,
        encoder_precision=args.encoder_precision,
        network_precision=args.network_precision,
        encoder_type=args.encoder_type,
    )

    def resolved(precision: str) -> str:
        return "float32" if autocast_dtype(precision, th.device(args.device)) is None else "bfloat16"

    lines.append(
        f"encoder precision: {args.encoder_precision} ({resolved(args.encoder_precision)} here), actor and critics' "
        f"hidden layers: {args.network_precision} ({resolved(args.network_precision)} here); SAC float32, "
        f"encoder type: {peril.encoder_type}, condition_share {peril.condition_share:g}, w_infer {peril.w_infer:g}, "
        f"w_reward {peril.w_reward:g}"
    )
    fill_peril(peril, rng, per_task=1200)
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
    peril.train(3, 256)
    sac.train(3, 4096)
    lines += update_report(peril, sac, args.steps, max(args.rounds, 1))
    lines += collection_report(args.env, demos, train, test, args.collect_steps, args.device)
    lines.append(f"load average at the end {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    report = "\n".join(lines)
    print(report)
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as f:
        f.write(report + "\n")


if __name__ == "__main__":
    main()
