"""The section "Zero-shot along the run, on validation tasks" of ``benchmarks/RESULTS.md``: whether a cpu-budget run
keeps what pre-training taught through the RL phase.

It reads the runs of ``benchmarks/results/learning_validation/curves/``, each made by

    python benchmarks/bench_learning.py --threads 1 --split validation --env <id> --variant peril --seed <s> \
        --curve-trials 10 [--set ...]

(validation tasks, never the test split; zero-shot after pre-training and after each epoch, 10 trials per task). A
run's largest fall is how far its zero-shot drops below its value after pre-training at any later epoch; a family
holds the bar when no run of it falls by more than :data:`MAX_FALL` points. A run counts only at today's recipe: each
option it set (``--set``, the ``+name=value`` of its variant) must be what the variant's preset gives its family now
(:func:`sb3_peril.peril.presets.get_preset`); any other run is listed apart and judged nowhere.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import peril_envs
from sb3_peril.peril.presets import get_preset
from sb3_peril.peril.task_setup import task_family_of

from .runs import tag_settings

RESULTS = Path(__file__).resolve().parents[1] / "results"
CURVES = Path("learning_validation") / "curves"
#: the most zero-shot may fall below its value after pre-training, in points, for a family to hold
MAX_FALL = 10
#: the fewest trials per task a curve point needs to be judged (2 trials leave a point's standard error ~11 points)
MIN_CURVE_TRIALS = 10


@dataclass(frozen=True)
class CurveRun:
    """One validation run's zero-shot curve (percent, after pre-training first) and what it was run with."""

    env: str
    variant: str
    overrides: dict[str, Any]
    seed: int
    zero_shot: tuple[int, ...]
    commit: str

    @property
    def fall(self) -> int:
        """Points by which zero-shot drops below its value after pre-training at the worst later epoch (0 if never)."""
        return max(0, self.zero_shot[0] - min(self.zero_shot[1:])) if len(self.zero_shot) > 1 else 0


def parse_variant(tagged: str) -> tuple[str, dict[str, Any]]:
    """``"peril+w_bc=4.0"`` -> ``("peril", {"w_bc": 4.0})``, as ``bench_learning.py --set`` tags a variant."""
    variant, plus, tag = tagged.partition("+")
    return variant, tag_settings(plus + tag)


def _tag(overrides: dict[str, Any]) -> str:
    return "".join(f" {name}={value}" for name, value in sorted(overrides.items()))


def load_curve_runs(folder: Path) -> list[CurveRun]:
    """The runs of ``folder`` whose curves have at least :data:`MIN_CURVE_TRIALS` trials per task, by env and seed."""
    runs = []
    for path in sorted(folder.glob("*.json")):
        record = json.loads(path.read_text())
        if record.get("split") != "validation" or int(record.get("curve_trials") or 0) < MIN_CURVE_TRIALS:
            continue
        variant, overrides = parse_variant(str(record["variant"]))
        curve = tuple(round(100 * float(point["zero_shot_rate"])) for point in record["curve"])
        runs.append(CurveRun(record["env"], variant, overrides, int(record["seed"]), curve, str(record.get("commit", ""))))
    return sorted(runs, key=lambda run: (run.env, run.variant, run.seed))


def at_todays_recipe(run: CurveRun) -> bool:
    """Whether every option ``run`` set is the value its variant's preset gives its family today."""
    preset = get_preset(run.variant, task_family_of(run.env))
    return all(name in preset and preset[name] == value for name, value in run.overrides.items())


def validation_curves_section(results: Path = RESULTS) -> list[str]:
    """The section's markdown lines."""
    runs = load_curve_runs(results / CURVES)
    current = [run for run in runs if at_todays_recipe(run)]
    out = [
        "## Zero-shot along the run, on validation tasks",
        "",
        f"Zero-shot success (%) on the validation tasks after pre-training (first value), then after each RL epoch, "
        f"{MIN_CURVE_TRIALS} trials per task, at today's recipe (`benchmarks/report/validation_curves.py`, runs of "
        f"`benchmarks/results/{CURVES.as_posix()}/`). A family holds when no run of it falls more than {MAX_FALL} "
        "points below its value after pre-training at any epoch.",
        "",
        "| env | variant | seed | zero-shot along the run | largest fall | commit |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for run in current:
        name = run.variant + _tag(run.overrides)
        curve = " ".join(map(str, run.zero_shot))
        out.append(f"| {run.env} | {name} | {run.seed} | {curve} | {run.fall} | `{run.commit[:10]}` |")
    out.append("")
    families = sorted({run.env for run in current})
    for env in families:
        falls = [run.fall for run in current if run.env == env]
        verdict = "holds" if max(falls) <= MAX_FALL else "fails"
        out.append(f"- {env}: {verdict} ({len(falls)} run{'s' if len(falls) > 1 else ''}, largest fall {max(falls)}).")
    unmeasured = [env for env in peril_envs.ENV_IDS if env not in families]
    if unmeasured:
        out.append("- Not measured at today's recipe: " + ", ".join(unmeasured) + ".")
    stale = [run for run in runs if not at_todays_recipe(run)]
    if stale:
        names = ", ".join(f"{run.env} {run.variant}{_tag(run.overrides)} seed {run.seed}" for run in stale)
        out.append(f"- Not at today's recipe, not judged: {names}.")
    return [*out, ""]
