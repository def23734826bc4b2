"""Memory of a paper-budget run's task buffers, per family: the replay (``B_i``), encoder (``X_i``) and demonstration
(``D_i``) buffers of every training task, as :func:`sb3_peril.peril.task_setup.build_task_buffers` allocates them.

Each family's model is built with the paper budget of ``hyperparams/peril.yml`` (via ``bench_learning.budget_config``)
and its :class:`~sb3_peril.peril.task_buffers.TaskBuffers` allocated without training: ``numpy.zeros`` reserves the
arrays without touching them, so the bytes counted (the arrays' ``nbytes``) are what a run fills as it collects, not
what this script makes resident. For scale, the SB3 ``ReplayBuffer`` of the same ``buffer_size`` transitions is
counted too. Writes what it prints to ``benchmarks/results/bench_memory.txt`` (command, machine, date).

Usage: ``python benchmarks/bench_memory.py [--families Reach2D-v0 ...] [--budget paper]``
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import shlex
import sys
from pathlib import Path

import numpy as np
import torch as th
from bench_learning import budget_config
from stable_baselines3.common.buffers import ReplayBuffer

import peril_envs
from sb3_peril import PERIL
from sb3_peril.peril.task_buffers import TaskBuffers
from sb3_peril.peril.task_setup import build_task_buffers
from sb3_peril.zoo import BUDGETS

#: the buffers an array of :class:`TaskBuffers` belongs to, by its name's prefix (the rest is the replay buffer)
PARTS = (("enc_", "encoder X"), ("demo_", "demonstrations D"), ("descriptors", "descriptors b"))
MIB = 2**20


def buffer_bytes(buffers: TaskBuffers) -> dict[str, int]:
    """Bytes of every numpy array of ``buffers``, summed per buffer (``replay B``, ``encoder X``, ...)."""
    totals = {"replay B": 0, **{name: 0 for _, name in PARTS}}
    for attribute, value in sorted(vars(buffers).items()):
        if isinstance(value, np.ndarray):
            part = next((name for prefix, name in PARTS if attribute.startswith(prefix)), "replay B")
            totals[part] += int(value.nbytes)
    return totals


def family_line(env_id: str, budget: str) -> str:
    """The line of one family: its tasks, the replay rows per task and the bytes of each buffer."""
    settings = budget_config(env_id, "peril", budget)
    settings.pop("n_timesteps", None)
    model = PERIL(env_id, variant="peril", seed=0, device="cpu", **settings)
    buffers = build_task_buffers(model.policy, model, model.buffer_size)
    parts = buffer_bytes(buffers)
    total = sum(parts.values())
    assert model.env is not None
    sb3 = ReplayBuffer(model.buffer_size, model.observation_space, model.action_space, device="cpu")
    sb3_bytes = sum(int(v.nbytes) for v in vars(sb3).values() if isinstance(v, np.ndarray))
    cells = ", ".join(f"{name} {value:,} bytes" for name, value in parts.items())
    return (
        f"{env_id}: {buffers.n_tasks} tasks x {buffers.replay_capacity:,} replay rows, {cells}, "
        f"total {total:,} bytes ({total / MIB:.1f} MiB); SB3 ReplayBuffer of {model.buffer_size:,} transitions "
        f"{sb3_bytes:,} bytes ({sb3_bytes / MIB:.1f} MiB)"
    )


def main() -> int:
    """Write ``bench_memory.txt``; the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--families", nargs="+", default=list(peril_envs.ENV_IDS))
    parser.add_argument("--budget", default="paper", choices=BUDGETS)
    parser.add_argument("--output", type=Path, default=Path(__file__).parent / "results" / "bench_memory.txt")
    args = parser.parse_args()
    th.set_num_threads(1)
    lines = [
        f"command: python {shlex.join(sys.argv)}",
        f"date: {datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds')}",
        f"machine: {platform.machine()}, {os.cpu_count()} cpus, {platform.platform()}, Python {platform.python_version()}",
        f"budget: {args.budget} (hyperparams{'' if args.budget == 'paper' else '/' + args.budget}/peril.yml)",
    ]
    for line in lines:
        print(line, flush=True)
    for env_id in args.families:
        lines.append(family_line(env_id, args.budget))
        print(lines[-1], flush=True)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
