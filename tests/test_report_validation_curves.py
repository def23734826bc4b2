"""``benchmarks/report/validation_curves.py``: a family holds only when no run of today's recipe falls more than
10 points below its zero-shot after pre-training; runs of another recipe or of coarse curves are judged nowhere."""

from __future__ import annotations

import json
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "benchmarks"))

from report import validation_curves as curves  # noqa: E402


def write_run(results: Path, env: str, variant: str, seed: int, zero_shot: list[int], trials: int = 10) -> None:
    folder = results / curves.CURVES
    folder.mkdir(parents=True, exist_ok=True)
    record = {
        "env": env,
        "variant": variant,
        "seed": seed,
        "split": "validation",
        "curve_trials": trials,
        "commit": "0123456789abcdef",
        "curve": [{"epoch": i, "zero_shot_rate": z / 100} for i, z in enumerate(zero_shot)],
    }
    (folder / f"{env}_{variant}_s{seed}_cpu.json").write_text(json.dumps(record))


def verdicts(results: Path) -> dict[str, str]:
    lines = [line for line in curves.validation_curves_section(results) if line.startswith("- ") and ": " in line]
    return {line[2:].split(": ")[0]: line.split(": ", 1)[1] for line in lines}


def test_a_fall_of_ten_points_holds_and_one_of_eleven_fails(tmp_path: Path) -> None:
    warm = "peril+critic_warmup_updates=200"  # Peg2D's family option today
    write_run(tmp_path, "Peg2D-v0", warm, 0, [80, 70, 90])
    write_run(tmp_path, "Reach3D-v0", "peril", 0, [50, 60, 70])
    got = verdicts(tmp_path)
    assert got["Peg2D-v0"].startswith("holds") and "largest fall 10" in got["Peg2D-v0"]
    assert got["Reach3D-v0"].startswith("holds") and "largest fall 0" in got["Reach3D-v0"]
    write_run(tmp_path, "Peg2D-v0", warm, 1, [81, 95, 70, 99])  # the worst seed decides
    got = verdicts(tmp_path)
    assert got["Peg2D-v0"].startswith("fails") and "2 runs, largest fall 11" in got["Peg2D-v0"]
    assert "Reach2D-v0" in got["Not measured at today's recipe"] and "Peg2D-v0" not in got["Not measured at today's recipe"]


def test_runs_of_another_recipe_or_coarse_curves_are_not_judged(tmp_path: Path) -> None:
    write_run(tmp_path, "Peg2D-v0", "peril+critic_encoder_weight=0.0", 0, [81, 20, 90])  # not the preset's value
    write_run(tmp_path, "Reach2D-v0", "peril+critic_warmup_updates=200", 0, [90, 10, 90])  # Peg2D's option, not Reach2D's
    write_run(tmp_path, "Stick2D-v0", "peril+critic_warmup_updates=200", 0, [90, 10, 90], trials=2)  # coarse
    write_run(tmp_path, "Stick2D-v0", "peril+critic_warmup_updates=200", 1, [40, 35, 90])
    got = verdicts(tmp_path)
    assert set(got) == {"Stick2D-v0", "Not at today's recipe, not judged", "Not measured at today's recipe"}
    assert got["Stick2D-v0"] == "holds (1 run, largest fall 5)."
    stale = got["Not at today's recipe, not judged"]
    assert "Peg2D-v0 peril critic_encoder_weight=0.0 seed 0" in stale and "Reach2D-v0" in stale
    table = [line for line in curves.validation_curves_section(tmp_path) if line.startswith("| Stick2D-v0")]
    assert table == ["| Stick2D-v0 | peril critic_warmup_updates=200 | 1 | 40 35 90 | 5 | `0123456789` |"]


def test_the_variant_tag_parses_as_bench_learning_writes_it() -> None:
    assert curves.parse_variant("peril") == ("peril", {})
    assert curves.parse_variant("peril_a+condition_share=0.5+encoder_type=pooled") == (
        "peril_a",
        {"condition_share": 0.5, "encoder_type": "pooled"},
    )
