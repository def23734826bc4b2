"""Environment steps per second through ``gymnasium.make``, each PERIL env against gymnasium's ``Reacher-v5``.

Random actions (drawn beforehand), reset at the end of each episode; the envs are measured in turns, ``--rounds``
times, and the median of the rounds is reported with its ratio to ``Reacher-v5``'s median, so that a loaded machine
slows the reference as much as the envs. Writes what it prints to ``benchmarks/results/bench_envs.txt`` (with the
command, machine, date, the load average before and after, and ``--note``, e.g. what else was running).

Usage: ``python benchmarks/bench_envs.py [--steps 20000] [--rounds 3] [--note "..."]``
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import shlex
import statistics
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import peril_envs

#: the goals of the environments issues, as ratios to Reacher-v5: every 2D family at least as fast, Reach3D twice
GOALS = {env_id: (2.0 if env_id == "Reach3D-v0" else 1.0) for env_id in peril_envs.ENV_IDS}
REFERENCE = "Reacher-v5"


def steps_per_second(env_id: str, steps: int, seed: int = 0) -> float:
    """Random-action env steps per second of ``gymnasium.make(env_id)`` over ``steps`` steps."""
    env = gym.make(env_id)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(steps)]
    env.reset(seed=seed)
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    elapsed = time.perf_counter() - start
    env.close()
    return steps / elapsed


def _load() -> str:
    try:
        return ", ".join(f"{value:.2f}" for value in os.getloadavg())
    except OSError:  # pragma: no cover - not on every platform
        return "unknown"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000, help="steps per env and round (default: %(default)s)")
    parser.add_argument("--rounds", type=int, default=3, help="rounds of turns over the envs (default: %(default)s)")
    parser.add_argument("--output", type=Path, default=Path(__file__).parent / "results" / "bench_envs.txt")
    parser.add_argument("--note", default="", help="a line about the conditions (written to the results)")
    args = parser.parse_args()

    lines: list[str] = []

    def say(line: str) -> None:
        print(line, flush=True)
        lines.append(line)

    say(f"command: python {shlex.join(sys.argv)}")
    say(f"date: {datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds')}")
    say(f"machine: {platform.machine()}, {os.cpu_count()} cpus, {platform.platform()}, Python {platform.python_version()}")
    if args.note:
        say(f"note: {args.note}")
    say(f"load average (1, 5, 15 min) before: {_load()}")
    ids = [REFERENCE, *peril_envs.ENV_IDS]
    rates: dict[str, list[float]] = {env_id: [] for env_id in ids}
    for round_index in range(args.rounds):
        for env_id in ids:
            rates[env_id].append(steps_per_second(env_id, args.steps, seed=round_index))
        say(f"round {round_index + 1}: " + ", ".join(f"{env_id} {rates[env_id][-1]:,.0f}" for env_id in ids))
    reference = statistics.median(rates[REFERENCE])
    say(f"{'env':12s} {'steps/s (median)':>17s} {'ratio to ' + REFERENCE:>20s} {'goal':>6s}")
    say(f"{REFERENCE:12s} {reference:17,.0f} {1.0:20.2f}")
    failed = []
    for env_id in peril_envs.ENV_IDS:
        rate = statistics.median(rates[env_id])
        ratio = rate / reference
        ok = ratio >= GOALS[env_id]
        failed += [] if ok else [env_id]
        say(f"{env_id:12s} {rate:17,.0f} {ratio:20.2f} {'>=' if ok else '<'}{GOALS[env_id]:.1f}")
    say("all goals met" if not failed else f"goals missed: {', '.join(failed)}")
    say(f"load average (1, 5, 15 min) after: {_load()}")
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    raise SystemExit(main())
