"""Environment steps per second through ``gymnasium.make``, each PERIL env against gymnasium's ``Reacher-v5``, and
each Meta-World adapter (``ML1-<name>-v3``) against the raw Meta-World env it wraps.

Random actions (drawn beforehand), reset at the end of each episode; the envs are measured in turns, ``--rounds``
times, and the median of the rounds is reported with its ratio to ``Reacher-v5``'s median, so that a loaded machine
slows the reference as much as the envs. Writes what it prints to ``benchmarks/results/bench_envs.txt`` (with the
command, machine, date, the load average before and after, and ``--note``, e.g. what else was running).

The Meta-World part runs where metaworld is installed (the extra ``sb3-peril[metaworld]``): the adapter through
``gymnasium.make`` and the raw env (``metaworld.ML1(name).train_classes[name]()`` with one of its training tasks set)
take the same actions in turns, resetting at the 500-step horizon; the goal is the adapter at >= 90% of the raw
env's rate.

Usage: ``python benchmarks/bench_envs.py [--steps 20000] [--ml1-steps 4000] [--rounds 3] [--note "..."]``
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import numpy as np
from bench_log import BenchLog

import peril_envs
from peril_envs.metaworld import INSTALL_HINT, ML1_ENVS, ml1_env_id

#: the goals of the environments issues, as ratios to Reacher-v5: every 2D family at least as fast, Reach3D twice
GOALS = {env_id: (2.0 if env_id == "Reach3D-v0" else 1.0) for env_id in peril_envs.ENV_IDS}
REFERENCE = "Reacher-v5"
#: the goal of a Meta-World adapter, as a ratio to the raw Meta-World env
ML1_GOAL = 0.9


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


def ml1_steps_per_second(env_name: str, steps: int, seed: int = 0) -> tuple[float, float]:
    """Random-action steps per second of the adapter (``gymnasium.make("ML1-<name>-v3")``) and of the raw Meta-World
    env, on the same training task and actions."""
    import metaworld

    adapter = gym.make(ml1_env_id(env_name))
    task = adapter.unwrapped.sample_tasks(1, rng=np.random.default_rng(seed))[0]  # type: ignore[attr-defined]
    adapter.unwrapped.set_task(task)  # type: ignore[attr-defined]
    benchmark = metaworld.ML1(env_name, seed=seed)
    raw = benchmark.train_classes[env_name]()
    raw.set_task(benchmark.train_tasks[0])
    adapter.action_space.seed(seed)
    actions = [adapter.action_space.sample() for _ in range(steps)]
    rates = []
    for env in (adapter, raw):
        env.reset(seed=seed) if env is adapter else env.reset()
        start = time.perf_counter()
        for action in actions:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        rates.append(steps / (time.perf_counter() - start))
        env.close()
    return rates[0], rates[1]


def ml1_report(steps: int, rounds: int, say: Callable[[str], None]) -> list[str]:
    """The Meta-World adapters against their raw envs (nothing where metaworld is absent); the ids missing the goal."""
    try:
        import metaworld  # noqa: F401
    except ImportError:
        say(f"Meta-World adapters: not measured (metaworld is not installed: {INSTALL_HINT})")
        return []
    rates: dict[str, list[tuple[float, float]]] = {name: [] for name in ML1_ENVS}
    for round_index in range(rounds):
        for name in ML1_ENVS:
            rates[name].append(ml1_steps_per_second(name, steps, seed=round_index))
        say(
            f"ML1 round {round_index + 1}: "
            + ", ".join(f"{n} {a:,.0f} (raw {r:,.0f})" for n, (a, r) in ((n, v[-1]) for n, v in rates.items()))
        )
    say(f"{'ML1 env':16s} {'adapter steps/s':>16s} {'raw steps/s':>12s} {'ratio':>6s} {'goal':>6s}")
    failed = []
    for name, pairs in rates.items():
        adapter, raw = statistics.median(a for a, _ in pairs), statistics.median(r for _, r in pairs)
        ok = adapter / raw >= ML1_GOAL
        failed += [] if ok else [f"ML1-{name}"]
        say(f"{name:16s} {adapter:16,.0f} {raw:12,.0f} {adapter / raw:6.2f} {'>=' if ok else '<'}{ML1_GOAL:.1f}")
    return failed


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000, help="steps per env and round (default: %(default)s)")
    parser.add_argument("--ml1-steps", type=int, default=4_000, help="steps per ML1 env and round (default: %(default)s)")
    parser.add_argument("--rounds", type=int, default=3, help="rounds of turns over the envs (default: %(default)s)")
    parser.add_argument("--output", type=Path, default=Path(__file__).parent / "results" / "bench_envs.txt")
    parser.add_argument("--note", default="", help="a line about the conditions (written to the results)")
    args = parser.parse_args()

    log = BenchLog(args.note)
    say = log.say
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
    failed += ml1_report(args.ml1_steps, args.rounds, say)
    say("all goals met" if not failed else f"goals missed: {', '.join(failed)}")
    log.write(args.output)
    return 0


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    raise SystemExit(main())
