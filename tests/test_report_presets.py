"""``benchmarks/report/presets.py``: every preset value that departs from the paper's recipe is either backed by
committed validation runs that set the option, or listed as not validated; a record whose folders hold no such run is
broken, not a validation."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))

from report import presets as report_presets


def test_every_record_of_the_repository_names_runs_that_set_its_option() -> None:
    for (variant, option), folders in report_presets.VALIDATION_RUNS.items():
        assert option in report_presets.departures(variant), (variant, option)  # a record of a value we chose
        assert all((report_presets.RESULTS / folder).is_dir() for folder in folders), folders
        assert report_presets.record_of(variant, option)[0] == "validated", (variant, option)
    section = "\n".join(report_presets.presets_section())
    missing = report_presets.not_validated()
    assert f"Not validated ({len(missing)}): " in section and ("peril", "w_kl") not in missing  # its tuning searched it
    assert "| peril | `encoder_type` (family option) | pooled (product) |" in section
    assert "| pearl | `learning_rate` | 0.000784 (0.0003) |" in section and "| noisy_bc | `n_steps` | 2000 (500) |" in section


def test_departures_are_against_the_paper_and_peril_a_lists_only_its_own() -> None:
    assert report_presets.departures("peril")["w_bc"] == (4.0, 0.5)
    assert report_presets.departures("peril")["encoder_type"] == ("pooled", "product")  # a family option
    assert set(report_presets.departures("peril_a")) == {"w_aux"}
    assert report_presets.departures("metail") == {}  # its search chose the recipe as written
    assert report_presets.departures("pearl") == {"w_kl": (0.00227, 0.1), "learning_rate": (0.000784, 3e-4)}
    assert report_presets.departures("noisy_bc")["noise_fraction"] == (0.0406, 0.2)


def test_a_value_without_runs_that_set_it_is_not_validated(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / "Key2D-v0_peril+w_bc=1.0_s0_cpu.json").write_text("{}")
    (tmp_path / "runs" / "Key2D-v0_peril_s0_cpu.json").write_text(json.dumps({"overrides": {"w_kl": 0.01}}))  # a trial
    monkeypatch.setattr(report_presets, "VALIDATION_RUNS", {("peril", "w_bc"): ("runs",), ("peril", "w_kl"): ("runs",)})
    assert report_presets.record_of("peril", "w_bc", tmp_path)[0] == "validated"
    assert report_presets.record_of("peril", "w_kl", tmp_path)[0] == "validated"
    monkeypatch.setattr(report_presets, "VALIDATION_RUNS", {("peril", "w_bc"): ("runs",), ("peril", "w_mi"): ("runs",)})
    assert report_presets.record_of("peril", "w_mi", tmp_path)[0] == "broken record"  # no run there sets w_mi
    missing = report_presets.not_validated(tmp_path)
    assert ("peril", "w_mi") in missing and ("peril", "w_kl") in missing and ("peril", "w_bc") not in missing
    assert "**broken record**" in "\n".join(report_presets.presets_section(tmp_path))
