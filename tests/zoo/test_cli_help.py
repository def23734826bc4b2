"""``--help`` of the ``sb3-peril`` commands: the project's own flags are listed beside rl-zoo3's, wherever it runs."""

from __future__ import annotations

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
