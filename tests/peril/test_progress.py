"""Progress output of ``PERIL.learn``: every phase says what it does and how far it is (verbose=1), names itself on
SB3's progress bar (progress_bar=True), and verbose=0 prints nothing."""

from __future__ import annotations

import re
from typing import Any

import pytest
import stable_baselines3.common.callbacks as sb3_callbacks
from point_tasks import tiny_peril
from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback, ProgressBarCallback

import sb3_peril.progress as progress_module
from sb3_peril.progress import PhaseProgress, progress_bar_of

#: the lines each phase prints at its start and end on the tiny config (6 tasks x 6 demonstrations, 6 x 20 initial
#: steps, 2 pre-training steps, one epoch of 2 tasks x 40 steps and 2 gradient steps), in order
PHASE_LINES = [
    r"Demonstrations: 6 per task on 6 training tasks, rolled by the expert",
    r"Demonstrations: 6 tasks done in \d+\.\d s",
    r"Initial collection: 20 steps on each of 6 training tasks",
    r"Initial collection: 120 steps done in \d+\.\d s",
    r"Pre-training: 2 steps on the demonstrations of 6 training tasks",
    r"Pre-training: 2 steps done in \d+\.\d s, mean L_bc \d+\.\d{4}, L_KL \d+\.\d{4}",
    r"Epoch 1/1: collected 80 steps on 2 tasks in \d+\.\d s; 2 gradient steps follow",
    r"Epoch 1/1: 2 gradient steps done in \d+\.\d s",
]


def line_index(lines: list[str], pattern: str) -> int:
    """The index of the first line that matches ``pattern`` in full."""
    matches = [i for i, line in enumerate(lines) if re.fullmatch(pattern, line)]
    assert matches, f"no line matches {pattern!r} in:\n" + "\n".join(lines)
    return matches[0]


def test_every_phase_says_what_it_does_with_verbose_1(capsys: pytest.CaptureFixture[str]) -> None:
    tiny_peril(verbose=1).learn()
    lines = capsys.readouterr().out.splitlines()
    indices = [line_index(lines, pattern) for pattern in PHASE_LINES]
    assert indices == sorted(indices)  # in the order the phases run
    assert lines.index("| time/                |          |") > indices[-1]  # SB3's table of the epoch follows


def test_verbose_0_prints_nothing(capsys: pytest.CaptureFixture[str]) -> None:
    tiny_peril(verbose=0).learn()
    assert capsys.readouterr().out == ""


def test_long_phases_report_how_far_they_are(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(progress_module, "REPORT_INTERVAL", 0.0)  # as if every step took longer than the interval
    tiny_peril(verbose=1).learn()
    lines = capsys.readouterr().out.splitlines()
    for pattern in (
        r"Demonstrations: 3/6 tasks \(\d+ s\)",
        r"Initial collection: 60/120 steps \(\d+ s\)",
        r"Pre-training: 1/2 steps, L_bc \d+\.\d{4}, L_KL \d+\.\d{4} \(\d+ s\)",
        r"Epoch 1/1: 40/80 steps collected \(\d+ s\)",
        r"Epoch 1/1: 1/2 gradient steps \(\d+ s\)",
    ):
        line_index(lines, pattern)


class RecordingBar:
    """A stand-in for SB3's tqdm bar that records its descriptions and steps."""

    instances: list[RecordingBar] = []

    def __init__(self, total: int) -> None:
        self.total, self.n, self.descriptions = total, 0, []
        RecordingBar.instances.append(self)

    def update(self, n: int) -> None:
        self.n += n

    def set_description(self, description: str, refresh: bool = True) -> None:
        self.descriptions.append(description)

    def refresh(self) -> None:
        pass

    def close(self) -> None:
        pass


def test_the_progress_bar_covers_every_phase(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(sb3_callbacks, "tqdm", RecordingBar)
    monkeypatch.setattr(progress_module, "BAR_INTERVAL", 0.0)
    RecordingBar.instances.clear()
    model = tiny_peril(verbose=0).learn(progress_bar=True)
    (bar,) = RecordingBar.instances
    assert bar.n == bar.total == model.num_timesteps == 200  # the env steps, as SB3 counts them
    shown = bar.descriptions
    for description in (
        "Demonstrations 6/6 tasks",
        "Initial collection 120/120 steps",
        "Pre-training 2/2 steps",  # pre-training moves the bar's description on, though it takes no env step
        "Epoch 1/1 80/80 steps collected",
        "Epoch 1/1 2/2 gradient steps",
    ):
        assert description in shown, shown
    assert shown.index("Pre-training 2/2 steps") < shown.index("Epoch 1/1 2/2 gradient steps")
    assert capsys.readouterr().out == ""  # verbose=0: the bar, and no line


def test_progress_bar_of_finds_sb3s_bar_in_nested_callback_lists() -> None:
    progress = ProgressBarCallback()
    progress.pbar = RecordingBar(10)  # type: ignore[assignment]
    nested = CallbackList([CheckpointCallback(10, "unused"), CallbackList([progress])])
    assert progress_bar_of(nested) is progress.pbar
    assert progress_bar_of(CheckpointCallback(10, "unused")) is None and progress_bar_of(None) is None


def test_a_phase_prints_its_detail_only_for_a_line(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    calls: list[int] = []

    def detail() -> str:
        calls.append(1)
        return "L_bc 0.5"

    quiet = PhaseProgress("Pre-training", 4, "steps", verbose=0)
    quiet.update(1, detail)
    assert calls == [] and capsys.readouterr().out == ""
    loud: Any = PhaseProgress("Pre-training", 4, "steps", verbose=1)
    loud.update(1, detail)  # within REPORT_INTERVAL of the start: no line
    monkeypatch.setattr(progress_module, "REPORT_INTERVAL", 0.0)
    loud.update(2, detail)
    assert calls == [1] and re.fullmatch(r"Pre-training: 2/4 steps, L_bc 0\.5 \(\d+ s\)\n", capsys.readouterr().out)
