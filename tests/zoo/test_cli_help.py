"""``--help`` of the ``sb3-peril`` commands: the project's own flags are listed beside rl-zoo3's, wherever it runs."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

from sb3_peril.zoo.cli import main as cli_main


def command_help(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    """The help text that ``sb3-peril <argv>`` prints; the command must exit with status 0.

    :param argv: the command and its ``--help`` flag.
    :param capsys: pytest's capture of stdout and stderr.
    """
    with pytest.raises(SystemExit) as stop:  # argparse's exit after the zoo's help
        cli_main(argv)
    assert stop.value.code == 0
    out = capsys.readouterr()
    assert "error" not in out.err
    return out.out


@pytest.mark.parametrize("flag", ["--help", "-h"])
def test_enjoy_help_lists_meta_test_and_n_rollouts_beside_the_zoo_flags(
    flag: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)  # no logs/ folder here: the help does not need a run
    text = command_help(["enjoy", flag], capsys)
    ours, _, zoo = text.partition("rl-zoo3's own flags follow.")
    assert "--meta-test" in ours and "--n-rollouts N" in ours and "(default 3)" in ours
    assert "--load-best" in zoo and "--n-timesteps" in zoo  # rl_zoo3.enjoy's parser printed its own flags
    assert not (tmp_path / "logs").exists()


def test_enjoy_help_with_meta_test_shows_help_instead_of_running(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    text = command_help(["enjoy", "--meta-test", "--env", "Reach2D-v0", "--help"], capsys)
    assert "--n-rollouts N" in text and "Meta-test on" not in text


REPO = Path(__file__).resolve().parents[2]
#: a duration quoted in minutes or seconds ("<= 20 min", "206 s")
DURATION = re.compile(r"\d+\s*(?:min|s)\b")
POINTER = 'README.md, section "First run"'


def test_the_cpu_budget_time_is_measured_in_the_readme_and_only_pointed_to_elsewhere(
    capsys: pytest.CaptureFixture[str],
) -> None:
    readme = (REPO / "README.md").read_text()
    first_run = " ".join(readme.split("## First run", 1)[1].split("\n## ", 1)[0].split())
    assert re.search(r"takes \d+ to \d+ minutes on a quiet 2-core CPU", first_run)  # the one stated time
    train_help = command_help(["train", "--help"], capsys).split("rl-zoo3's own flags follow.")[0]
    budget_header = (REPO / "hyperparams" / "cpu" / "peril.yml").read_text().split("\nReach2D-v0:")[0]
    train_doc = sys.modules["sb3_peril.zoo.train"].__doc__ or ""
    for text in (train_help, budget_header, train_doc):
        assert POINTER in " ".join(text.split())
        assert not DURATION.search(text), DURATION.findall(text)
