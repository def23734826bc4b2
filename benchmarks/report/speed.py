"""The speed section of ``benchmarks/RESULTS.md``: numbers read from the committed benchmark outputs (the lines
``bench_envs.py``, ``bench_train.py`` and ``bench_memory.py`` printed, parsed here rather than retyped) and the
wall-clock split of the sweep's runs (their JSONs' ``wall_s``)."""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .runs import LABELS, Group, Run

ENV_ROW = re.compile(r"^(\S+-v\d+)\s+([\d,]+)\s+([\d.]+)")
TRAIN_LINES = (
    ("PERIL gradient step", re.compile(r"^PERIL gradient step \(([^)]*)\): (.*)$")),
    ("SB3 SAC gradient step", re.compile(r"^SB3 SAC gradient step \(([^)]*)\): (.*)$")),
    ("ratio PERIL / SAC", re.compile(r"^ratio PERIL / SAC(): (.*)$")),
    ("raw env steps/s", re.compile(r"^raw (\S+) through gym.make, random actions: (.*)$")),
)
#: lines only newer bench_train outputs print (shown when present)
MATRIX_PRODUCTS = re.compile(r"^matrix products \(([^)]*)\): (.*)$")
PRECISION = re.compile(r"^encoder precision: (.*)$")
COLLECTION = re.compile(r"^collection, (n_envs=\d+) \(([^)]*)\): (.*)$")
MEMORY = re.compile(r"^(\S+-v\d+): (\d+) tasks x ([\d,]+) replay rows, (.*), total ([\d,]+) bytes \(([\d.]+) MiB\); (.*)$")
WALL_PARTS = ("collection", "updates", "evaluation", "other")


def provenance(lines: Sequence[str]) -> str:
    """The ``command``, ``date``, ``machine`` and ``note`` lines of a benchmark output, as one sentence."""
    fields = {k: v for k, _, v in (line.partition(": ") for line in lines if ": " in line)}
    parts = [f"`{fields['command']}`" if "command" in fields else "command not recorded"]
    parts += [f"{key} {fields[key]}" for key in ("date", "machine", "note") if key in fields]
    return "; ".join(parts)


def _read(path: Path) -> list[str] | None:
    return path.read_text().splitlines() if path.is_file() else None


def env_section(path: Path) -> list[str]:
    """Env steps per second against Reacher-v5 (``bench_envs.txt``)."""
    lines = _read(path)
    if lines is None:
        return [f"Env steps per second: not measured yet (no `{path.name}`).", ""]
    rows = [m.groups() for m in map(ENV_ROW.match, lines) if m]
    out = [f"Env steps per second through `gymnasium.make`, random actions (`{path.name}`: {provenance(lines)}):", ""]
    out += ["| env | steps/s (median of rounds) | ratio to Reacher-v5 |", "| --- | --- | --- |"]
    out += [f"| {env} | {rate} | {ratio} |" for env, rate, ratio in rows]
    return [*out, ""]


def train_section(paths: Sequence[Path]) -> list[str]:
    """PERIL's gradient step against SB3 SAC at equal batch, and collection steps/s (``bench_train*.txt``)."""
    out: list[str] = []
    for path in paths:
        lines = _read(path)
        if lines is None:
            out += [f"Training step and collection: not measured yet (no `{path.name}`).", ""]
            continue
        out += [f"Gradient step and collection (`{path.name}`: {provenance(lines)}):", ""]
        out += ["| what | setting | measured |", "| --- | --- | --- |"]
        out += [f"| PERIL's encoder | precision | {m.group(1)} |" for m in map(PRECISION.match, lines) if m]
        for name, pattern in TRAIN_LINES:
            match = next((m for m in map(pattern.match, lines) if m), None)
            out.append(f"| {name} | {match.group(1) if match else ''} | {match.group(2) if match else 'not found'} |")
        out += [f"| matrix products | {m.group(1)} | {m.group(2)} |" for m in map(MATRIX_PRODUCTS.match, lines) if m]
        out += [f"| collection | {m.group(1)} ({m.group(2)}) | {m.group(3)} |" for m in map(COLLECTION.match, lines) if m]
        out.append("")
    return out


def memory_section(path: Path) -> list[str]:
    """Bytes of a paper-budget run's task buffers per family (``bench_memory.txt``)."""
    lines = _read(path)
    if lines is None:
        return [f"Buffer memory: not measured yet (no `{path.name}`; run `python benchmarks/bench_memory.py`).", ""]
    out = [f"Task buffers of a paper-budget run, allocated without training (`{path.name}`: {provenance(lines)}):", ""]
    out += ["| family | tasks x replay rows | buffers | total | for scale |", "| --- | --- | --- | --- | --- |"]
    for match in map(MEMORY.match, lines):
        if match:
            env, tasks, rows, parts, total, mib, sb3 = match.groups()
            out.append(f"| {env} | {tasks} x {rows} | {parts} | {total} bytes ({mib} MiB) | {sb3} |")
    return [*out, ""]


def wall_section(groups: dict[Group, list[Run]]) -> list[str]:
    """Mean wall-clock split of a run per method (the main runs of every family), from the JSONs' ``wall_s``."""
    by_method: dict[str, list[Run]] = {}
    for (_, method, tag), runs in groups.items():
        if tag == "":
            by_method.setdefault(method, []).extend(runs)
    if not by_method:
        return ["Wall-clock split of a run: no runs yet.", ""]
    out = [
        "Wall-clock of one run (mean over its runs of every family; `other` is the demonstrations, the initial "
        "collection and pre-training; evaluation includes the curve's). The sweep's runs are Ray trials at 1 thread, "
        "two at a time on the 2-core machine and at times beside other work, so these are figures of a loaded machine, "
        "and runs of different sessions were not equally loaded; a quiet-machine comparison is the table below:",
        "",
        "| method | runs | total s | " + " | ".join(f"{p} s (share)" for p in WALL_PARTS) + " |",
        "| --- | --- | --- | " + " | ".join("---" for _ in WALL_PARTS) + " |",
    ]
    order = [m for m in LABELS if m in by_method] + sorted(set(by_method) - set(LABELS))
    for method in order:
        runs = by_method[method]
        total = float(np.mean([r.record["wall_s"]["total"] for r in runs]))
        parts = [float(np.mean([r.record["wall_s"][p] for r in runs])) for p in WALL_PARTS]
        shares = " | ".join(f"{p:.0f} ({100 * p / total:.0f}%)" if total > 0 else f"{p:.0f}" for p in parts)
        out.append(f"| {LABELS.get(method, method)} | {len(runs)} | {total:.0f} | {shares} |")
    return [*out, ""]


def _percent(record: dict, key: str) -> str:
    return f"{100 * record['adaptive'][key]:.0f}%"


def recipe_section(recipe_dir: Path) -> list[str]:
    """A cpu-budget PERIL run of the recipe before the speed work beside today's, one at a time on a quiet machine
    (``speed_recipe/before`` and ``after``, bench_learning JSONs on validation tasks): training wall-clock and the
    protocol's zero-shot and within-3 success."""
    pairs = []
    for after_path in sorted((recipe_dir / "after").glob("*_cpu.json")):
        before_path = recipe_dir / "before" / after_path.name
        if before_path.is_file():
            pairs.append((json.loads(before_path.read_text()), json.loads(after_path.read_text())))
    if not pairs:
        return ["Wall-clock of a run before and after the speed work: not measured yet.", ""]
    before_machine, after_machine = pairs[0][0]["machine"], pairs[0][1]["machine"]
    dates = sorted(record["date"][:16] for pair in pairs for record in pair)
    out = [
        "Wall-clock of one cpu-budget PERIL run (training, without evaluation), the recipe before the speed work "
        f"(commit {pairs[0][0]['commit'][:7]}) beside today's (commit {pairs[0][1]['commit'][:7]}), one run at a time "
        f"on a quiet machine ({before_machine}; {after_machine}), {dates[0]} to {dates[-1]} UTC, seed 0, evaluated on "
        "validation tasks with the protocol "
        "(`benchmarks/results/speed_recipe/`, `python benchmarks/bench_learning.py --threads 2 --split validation "
        "--env <id> --variant peril --seed 0 --out-dir benchmarks/results/speed_recipe/<before|after>`):",
        "",
        "| family | before s | after s | after / before | before zero-shot | after zero-shot | before within 3 | "
        "after within 3 |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for before, after in pairs:
        b, a = float(before["train_wall_s"]), float(after["train_wall_s"])
        out.append(
            f"| {after['env']} | {b:.0f} | {a:.0f} | {a / b:.2f} | {_percent(before, 'zero_shot_rate')} | "
            f"{_percent(after, 'zero_shot_rate')} | {_percent(before, 'success_after_3')} | "
            f"{_percent(after, 'success_after_3')} |"
        )
    b_mean = float(np.mean([float(before["train_wall_s"]) for before, _ in pairs]))
    a_mean = float(np.mean([float(after["train_wall_s"]) for _, after in pairs]))
    means = [
        f"{100 * np.mean([r['adaptive'][key] for r in side]):.0f}%"
        for key in ("zero_shot_rate", "success_after_3")
        for side in ([b for b, _ in pairs], [a for _, a in pairs])
    ]
    out.append(f"| mean | {b_mean:.0f} | {a_mean:.0f} | {a_mean / b_mean:.2f} | {' | '.join(means)} |")
    return [*out, ""]


def speed_section(bench_dir: Path, groups: dict[Group, list[Run]]) -> list[str]:
    """The whole speed section."""
    out = ["## Speed and memory", ""]
    out += env_section(bench_dir / "bench_envs.txt")
    out += train_section(sorted(bench_dir.glob("bench_train*.txt")) or [bench_dir / "bench_train.txt"])
    out += recipe_section(bench_dir / "speed_recipe")
    out += wall_section(groups)
    out += memory_section(bench_dir / "bench_memory.txt")
    return out
