"""Benchmark outputs: a run writes new result files where it is told (``--out``, ``--out-dir``) and never edits the
committed results under ``benchmarks/results/`` as a side effect."""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
BENCHMARKS = REPO / "benchmarks"
RESULTS = BENCHMARKS / "results"
sys.path.insert(0, str(BENCHMARKS))

import bench_learning  # noqa: E402
import bench_pretraining  # noqa: E402

#: options that make a run take seconds
TINY = ["n_train_tasks=6", "n_test_tasks=2", "meta_batch_size=2", "tasks_per_epoch=2", "pretraining_steps=2"]
TINY += ["gradient_steps=2", "steps_prior=20", "steps_posterior=20", "initial_steps=20"]


def results_snapshot() -> dict[Path, str]:
    """The digest of every file under ``benchmarks/results/`` (the committed results and anything beside them)."""
    return {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(RESULTS.rglob("*")) if p.is_file()}


def run_main(monkeypatch: pytest.MonkeyPatch, module: object, argv: list[str]) -> None:
    """Run a benchmark's ``main()`` with ``argv`` as its command line."""
    monkeypatch.setattr(sys, "argv", [f"{module.__name__}.py", *argv])  # type: ignore[attr-defined]
    module.main()  # type: ignore[attr-defined]


def test_summary_goes_inside_a_given_out_dir_and_beside_the_default_folders(tmp_path: Path) -> None:
    assert bench_learning.summary_path(tmp_path / "runs", "cpu", "validation", "altered") == (
        tmp_path / "runs" / "learning_validation_cpu_altered.md"
    )
    assert bench_learning.summary_path(RESULTS / "learning", "cpu", "test") == RESULTS / "learning_cpu.md"
    assert bench_learning.summary_path(RESULTS / "learning_validation", "paper", "validation") == (
        RESULTS / "learning_validation_paper.md"
    )
    # a subfolder of a default folder is not the default: its summary stays in it
    assert bench_learning.summary_path(RESULTS / "learning_validation" / "l_info", "cpu", "validation") == (
        RESULTS / "learning_validation" / "l_info" / "learning_validation_cpu.md"
    )


def test_bench_learning_with_out_dir_writes_only_inside_it(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    before = results_snapshot()
    out_dir = tmp_path / "runs"
    argv = ["--env", "Reach2D-v0", "--n-timesteps", "200", "--n-trials", "1", "--n-rollouts", "1", "--curve-trials", "0"]
    run_main(monkeypatch, bench_learning, [*argv, "--out-dir", str(out_dir), "--set", *TINY])
    assert results_snapshot() == before
    assert [p.name for p in tmp_path.iterdir()] == ["runs"]
    assert (out_dir / "learning_cpu.md").read_text().startswith("# Learning results, budget `cpu`")
    assert len(list(out_dir.glob("Reach2D-v0_peril+*_s0_cpu.json"))) == 1


def test_bench_pretraining_writes_a_new_file_and_refuses_to_overwrite_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    before = results_snapshot()
    out = tmp_path / "sub" / "pretraining.txt"
    argv = ["--env", "Reach2D-v0", "--n-validation", "2", "--out", str(out), "--set", *TINY]
    run_main(monkeypatch, bench_pretraining, argv)
    assert results_snapshot() == before  # the committed pretraining.txt above all
    text = out.read_text()
    assert text.startswith("command: python ") and "2 pre-training steps over 6 training tasks" in text
    with pytest.raises(SystemExit, match="exists: pass --force"):
        run_main(monkeypatch, bench_pretraining, argv)
    assert out.read_text() == text
    run_main(monkeypatch, bench_pretraining, [*argv, "--force"])
    assert out.read_text().count("command: ") == 1  # replaced, not appended to


def test_bench_pretraining_default_output_is_a_file_of_its_own() -> None:
    path = bench_pretraining.default_output("Peg2D-v0", "peril", {"w_bc": 2.0, "n_train_tasks": 40}, 1, "cpu")
    assert path == RESULTS / "pretraining" / "Peg2D-v0_peril+n_train_tasks=40+w_bc=2.0_s1_cpu.txt"
    assert path != RESULTS / "pretraining.txt"
