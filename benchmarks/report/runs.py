"""The reproduction sweep's runs for ``benchmarks/report``: its JSONs loaded and grouped, the runs the report
expects (and which of them are missing), and ``[seeds x tasks]`` score matrices with their rliable intervals.

A run's group is ``(env, method, tag)``: the tag is what its file name carries between the method and the seed
(``""`` for the main runs, ``+n_demos=1`` for the k study, ``+held_out=Stick2D`` for the out-of-family runs).
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from bench_learning import stratified_interval
from reproduce import FAMILIES, METHODS

import peril_envs  # noqa: F401  (registers the env ids whose family names the family options)
from sb3_peril.peril.presets import PRESETS, get_preset, preset_learning_rate
from sb3_peril.peril.task_setup import task_family_of
from sb3_peril.zoo.configs import budget_kwargs

from .presets import with_task_inference

#: the seeds of the sweep (reproduce.py's default)
SEEDS = (0, 1, 2)
MULTI = "Multi2D-v0"
MULTI_METHODS = ("peril", "peril_a", "metail")
#: the paper's out-of-family study (Figure 6): Multi2D meta-trained without Stick2D, evaluated on Stick2D
HELD_OUT = ("Stick2D",)
#: the k study (Figure 7): PERIL with k demonstrations per task on these families; k = 3 is the main runs
K_ENVS = ("Peg2D-v0", "Reach2D-v0")
K_VALUES = (1, 3, 5)
DEFAULT_K = 3
#: the baselines' labels name their tuned presets (``metail``, ``pearl``, Noisy-BC's defaults); MetaIL's search chose
#: its recipe as written, so ``metail`` is also ``metail_paper``
LABELS = {
    "peril": "PERIL",
    "peril_a": "PERIL-A",
    "metail": "MetaIL",
    "pearl": "PEARL",
    "pearl_paper": "PEARL as written",
    "noisy_bc": "Noisy-BC",
}

#: the tag of the runs made under a meta-test condition other than exact (``reproduce.py --condition altered``)
CONDITION_TAG = "+condition="

Group = tuple[str, str, str]  # (env, method, tag)


@dataclass(frozen=True)
class Run:
    """One run's JSON (``record``) and its file's stem (``name``)."""

    name: str
    record: dict[str, Any]

    @property
    def env(self) -> str:
        return str(self.record["env"])

    @property
    def method(self) -> str:
        return str(self.record["method"])

    @property
    def seed(self) -> int:
        return int(self.record["seed"])

    @property
    def tag(self) -> str:
        """The name's part between the method and ``_s<seed>_<budget>`` (``""`` for a main run)."""
        head = f"{self.env}_{self.method}"
        tail = self.name.rfind(f"_s{self.seed}_")
        return self.name[len(head) : tail] if self.name.startswith(head) and tail >= len(head) else ""

    @property
    def group(self) -> Group:
        return (self.env, self.method, self.tag)

    @property
    def n_demos(self) -> int:
        return int(self.record.get("config", {}).get("n_demos", DEFAULT_K))


def load_runs(folder: Path, budget: str) -> list[Run]:
    """The runs of ``budget`` among the JSONs of ``folder``, by file name."""
    runs = [Run(path.stem, json.loads(path.read_text())) for path in sorted(folder.glob("*.json"))]
    return [run for run in runs if run.record.get("budget") == budget]


def group_runs(runs: Iterable[Run]) -> dict[Group, list[Run]]:
    """The runs by group, each group's runs by seed."""
    groups: dict[Group, list[Run]] = {}
    for run in runs:
        groups.setdefault(run.group, []).append(run)
    return {key: sorted(value, key=lambda r: r.seed) for key, value in sorted(groups.items())}


def k_tag(k: int) -> str:
    """The tag of the k study's runs with ``k`` demonstrations (the main runs for the default k)."""
    return "" if k == DEFAULT_K else f"+n_demos={k}"


def held_out_tag(family: str) -> str:
    return f"+held_out={family}"


def expected_groups() -> list[tuple[Group, str]]:
    """Every group the report expects, with the part of the report that uses it."""
    groups = [((env, method, ""), "Table 1 / Figure 4") for env in FAMILIES for method in METHODS]
    groups += [((MULTI, method, ""), "Multi2D (Figure 5)") for method in MULTI_METHODS]
    groups += [((MULTI, "peril", held_out_tag(f)), "out-of-family (Figure 6)") for f in HELD_OUT]
    groups += [((env, "peril", k_tag(k)), "k study (Figure 7)") for env in K_ENVS for k in K_VALUES if k != DEFAULT_K]
    return groups


def group_name(group: Group) -> str:
    env, method, tag = group
    return f"`{env}` {LABELS.get(method, method)}{f' `{tag}`' if tag else ''}"


def missing_lines(groups: dict[Group, list[Run]]) -> list[str]:
    """One line per expected group short of a seed of :data:`SEEDS`: ``not run yet`` (no seed) or the seeds missing."""
    lines = []
    for group, used_by in expected_groups():
        seeds = {run.seed for run in groups.get(group, [])}
        missing = [s for s in SEEDS if s not in seeds]
        if not missing:
            continue
        state = "not run yet" if not seeds else "partly run"
        lines.append(f"- {group_name(group)} ({used_by}): {state}, seeds {', '.join(map(str, missing))} missing")
    return lines


def unused_lines(groups: dict[Group, list[Run]]) -> list[str]:
    """One line per group of runs that no part of the report uses."""
    known = {group for group, _ in expected_groups()}
    used = [g for g in groups if g in known or g[2].startswith(CONDITION_TAG)]  # those in "Beyond the demonstrations"
    return [f"- {group_name(g)}: {len(runs)} run(s), not used here" for g, runs in groups.items() if g not in used]


#: the tag's names that are the sweep's, not options or budget values (``+held_out=``, ``+condition=``)
SWEEP_TAGS = ("held_out", "condition")


def tag_settings(tag: str) -> dict[str, Any]:
    """The options or budget values a run's tag sets: ``"+n_demos=1"`` -> ``{"n_demos": 1}``."""
    pairs = (part.partition("=") for part in tag.split("+") if part)
    return {name: yaml.safe_load(value) for name, _, value in pairs if name not in SWEEP_TAGS}


def recipe_differences(run: Run) -> dict[str, tuple[Any, Any]] | None:
    """Where the options and budget values ``run`` recorded differ from today's for its method, family and budget
    (the preset with its family options, the budget's file, both with what the run's tag sets): ``{name: (the
    run's, today's)}``; ``None`` when the JSON records no options (runs made before they were recorded). An option
    the run does not record was added after it, and the run had it off (its value in the paper's recipe, as every
    option has when it is added): it differs where today's value is another."""
    options = run.record.get("options")
    if run.method not in PRESETS or not isinstance(options, dict):
        return None
    settings = tag_settings(run.tag)
    preset = with_task_inference(get_preset(run.method, task_family_of(run.env)))
    today = {**preset, **budget_kwargs(run.env, str(run.record["budget"]))}
    today.setdefault("learning_rate", preset_learning_rate(run.method))
    today.update({name: value for name, value in settings.items() if name in today})
    recorded = with_task_inference({**run.record.get("config", {}), **options})
    off = with_task_inference(PRESETS["peril_paper"])
    recorded.update({name: off[name] for name in off if name not in recorded})
    return {name: (value, today[name]) for name, value in sorted(recorded.items()) if name in today and today[name] != value}


def recipe_lines(groups: dict[Group, list[Run]]) -> list[str]:
    """One line per group with runs made at another recipe than today's (their rows are stale until rerun), and one
    per group whose runs do not record their options (the commit they were made at says which recipe)."""
    stale, unrecorded = [], []
    for group, runs in groups.items():
        if group[1] not in PRESETS:
            continue
        found = {run.seed: recipe_differences(run) for run in runs}
        differ = {seed: d for seed, d in found.items() if d}
        if differ:
            names = sorted({f"`{name}` {ours} (today {today})" for d in differ.values() for name, (ours, today) in d.items()})
            seeds = ", ".join(map(str, sorted(differ)))
            stale.append(f"- {group_name(group)}: seeds {seeds} at {'; '.join(names)}")
        missing = [run for run in runs if found[run.seed] is None]
        if missing:
            commits = sorted({str(run.record.get("commit", "unknown"))[:7] for run in missing})
            seeds = ", ".join(str(run.seed) for run in missing)
            unrecorded.append(f"- {group_name(group)}: seeds {seeds} (commit {', '.join(commits)})")
    out = []
    if stale:
        out += ["Runs made at another recipe than today's (their rows stand for that recipe until rerun):", "", *stale, ""]
    if unrecorded:
        out += ["Runs whose JSON does not record its options (made before they were recorded):", "", *unrecorded, ""]
    return out


# ------------------------------------------------------------------------------------- scores
def capped_k(run: Run, part: str = "adaptive") -> np.ndarray:
    """Each test task's K-shot, mean over its trials, with a trial never solved counted as ``n_rollouts``."""
    rows = run.record[part]["k_shots"]
    cap = float(run.record["n_rollouts"])
    return np.array([[cap if k is None else min(float(k), cap) for k in row] for row in rows]).mean(axis=1)


def per_task(run: Run, metric: str, part: str = "adaptive") -> np.ndarray:
    """One value per test task: ``zero_shot``, ``within_3`` (rates over the task's trials) or ``k_capped``."""
    if metric == "k_capped":
        return capped_k(run, part)
    key = {"zero_shot": "per_task_zero_shot", "within_3": "per_task_success_after_3"}[metric]
    return np.asarray(run.record[part][key], dtype=np.float64)


def matrix(runs: Sequence[Run], metric: str, part: str = "adaptive") -> np.ndarray:
    """The ``[runs x tasks]`` matrix of :func:`per_task`."""
    return np.stack([per_task(run, metric, part) for run in runs])


def paired(runs_a: Sequence[Run], runs_b: Sequence[Run], metric: str) -> np.ndarray | None:
    """``a - b`` per task, over the seeds both groups ran (paired by seed and task); ``None`` without a common seed."""
    seeds = sorted({r.seed for r in runs_a} & {r.seed for r in runs_b})
    if not seeds:
        return None
    a = matrix([r for r in runs_a if r.seed in seeds], metric)
    b = matrix([r for r in runs_b if r.seed in seeds], metric)
    return a - b if a.shape == b.shape else None


def estimate(scores: np.ndarray) -> tuple[float, float, float]:
    """Mean and 95% stratified-bootstrap interval (rliable, ``bench_learning``'s helper) of a ``[runs x tasks]``
    matrix; the interval is ``nan`` with one run (no spread over seeds)."""
    if len(scores) < 2:
        return float(scores.mean()), math.nan, math.nan
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)  # arch's notice about RandomState, which rliable passes
        return stratified_interval(scores)


def rounded(value: float, digits: int = 0, sign: str = "+") -> str:
    """``value`` to ``digits`` decimals (with ``sign="+"``, signed); one that rounds to zero is written 0, never -0."""
    return f"{round(value, digits) + 0.0:{sign}.{digits}f}"


def cell(scores: np.ndarray | None, percent: bool = True, signed: bool = False) -> str:
    """``mean [low, high]`` of :func:`estimate` (as percentages, or K-shots to 2 decimals); ``-`` without scores."""
    if scores is None:
        return "-"
    mean, low, high = estimate(scores)
    scale, digits, unit = (100.0, 0, "%") if percent else (1.0, 2, "")
    sign = "+" if signed else ""

    def number(value: float) -> str:
        return rounded(scale * value, digits, sign)

    text = f"{number(mean)}{unit}"
    if math.isnan(low):
        return f"{text} (1 seed)"
    return f"{text} [{number(low)}, {number(high)}]"


def common_seed_matrix(groups: Sequence[Sequence[Run]], metric: str, part: str = "adaptive") -> np.ndarray | None:
    """The groups' matrices side by side (tasks of every group) over the seeds all of them ran; ``None`` if none."""
    seeds = set.intersection(*({r.seed for r in runs} for runs in groups)) if groups else set()
    if not seeds:
        return None
    return np.concatenate([matrix([r for r in runs if r.seed in seeds], metric, part) for runs in groups], axis=1)


def k_stat(runs: Sequence[Run], key: str) -> float:
    """Mean over runs of a stored K statistic (``k_min``, ``k_mean``, ``k_max``); ``inf`` if a run's is (``None``)."""
    values = [run.record["adaptive"][key] for run in runs]
    return math.inf if any(v is None for v in values) else float(np.mean(values))


def k_text(value: float) -> str:
    return "∞" if math.isinf(value) else f"{value:.2f}"
