"""The ``sb3-peril`` command line's one-line messages for a newcomer's mistakes, and its fast ``--help``."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest

import peril_envs
from peril_envs.metaworld import INSTALL_HINT
from sb3_peril.zoo.cli import main as cli_main

#: the modules that ``sb3-peril --help`` must not import (each takes seconds, or is an extra)
HEAVY_MODULES = ("torch", "ray", "rl_zoo3", "metaworld", "stable_baselines3", "optuna", "minari")


def one_line_error(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    """The message of ``sb3-peril <argv>``, which must fail as a user error: exit status 2, one line on stderr."""
    assert cli_main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    command = argv[0]
    assert err.startswith(f"sb3-peril {command}: error: ")
    return err


def test_an_unknown_algorithm_is_named_with_the_known_ones(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    err = one_line_error(["train", "--algo", "foo", "--env", "Reach2D-v0", "--budget", "cpu"], capsys)
    assert "unknown algorithm 'foo'" in err and "-conf" not in err
    assert "peril, peril_a, metail, metail_paper, pearl, pearl_paper" in err and "sac" in err  # ours, then rl-zoo3's
    err = one_line_error(["train", "--algo", "foo", "--env", "Reach2D-v0"], capsys)  # without --budget as well
    assert "unknown algorithm 'foo'" in err
    assert not (tmp_path / "logs").exists()


def test_budget_with_a_zoo_algorithm_or_with_conf_names_the_conflict(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    err = one_line_error(["train", "--algo", "sac", "--env", "Pendulum-v1", "--budget", "cpu"], capsys)
    assert "--algo sac is rl-zoo3's" in err and "drop --budget" in err
    err = one_line_error(["train", "--env", "Reach2D-v0", "-conf", "mine.yml", "--budget", "cpu"], capsys)
    assert "--budget and -conf" in err


def make_run(folder: Path, with_last_model: bool) -> Path:
    """A run folder of ``peril`` on Reach2D-v0 as one stopped before its first evaluation leaves it."""
    run = folder / "logs" / "peril" / "Reach2D-v0_1"
    run.mkdir(parents=True)
    if with_last_model:
        (run / "Reach2D-v0.zip").write_bytes(b"")
    return run


@pytest.mark.parametrize("meta_test", [False, True])
def test_load_best_without_a_best_model_says_how_to_load_the_last_one(
    meta_test: bool, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    run = make_run(tmp_path, with_last_model=True)
    argv = ["enjoy", "--env", "Reach2D-v0", "--load-best", *(["--meta-test"] if meta_test else [])]
    err = one_line_error(argv, capsys)
    assert "no best_model.zip" in err and "--eval-freq" in err
    assert f"drop --load-best to load the run's last model, {Path('logs/peril/Reach2D-v0_1/Reach2D-v0.zip')}" in err
    (run / "Reach2D-v0.zip").unlink()
    assert "the run saved no model" in one_line_error(argv, capsys)


def test_the_meta_world_message_gives_both_install_forms(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "metaworld", None)  # as if the extra were not installed
    assert peril_envs.ML1_IDS[0] == "ML1-reach-v3"
    with pytest.raises(ImportError) as raised:
        gym.make("ML1-reach-v3")
    message = str(raised.value)
    assert INSTALL_HINT in message and "\n" not in message
    assert 'pip install "sb3-peril[metaworld]"' in message and 'pip install -e ".[metaworld]"' in message


def test_a_missing_extra_is_a_one_line_user_error(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    def needs_an_extra(argv: object) -> None:
        raise ImportError(f"the Meta-World environments need the metaworld package: {INSTALL_HINT}")

    from sb3_peril.zoo import cli

    monkeypatch.setitem(cli.COMMANDS, "train", (needs_an_extra, "train"))
    err = one_line_error(["train", "--env", "ML1-reach-v3"], capsys)
    assert INSTALL_HINT in err


def test_help_imports_neither_torch_nor_the_zoo() -> None:
    code = (
        "import sys\n"
        "from sb3_peril.zoo.cli import main\n"
        "assert main(['--help']) == 0\n"
        f"print(sorted(name for name in {HEAVY_MODULES!r} if name in sys.modules))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120)
    assert "usage: sb3-peril <command>" in result.stdout
    assert result.stdout.strip().splitlines()[-1] == "[]"


def test_the_public_names_still_import_on_first_use() -> None:
    import sb3_peril
    import sb3_peril.zoo

    assert sb3_peril.PERIL.__name__ == "PERIL" and "PERIL" in dir(sb3_peril)
    assert set(sb3_peril.__all__) <= set(dir(sb3_peril))
    assert "peril" in sb3_peril.zoo.ZOO_ALGOS and set(sb3_peril.zoo.__all__) <= set(dir(sb3_peril.zoo))
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        _ = sb3_peril.nothing  # type: ignore[attr-defined]


def test_demos_makes_as_many_demonstrations_as_the_preset_needs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from sb3_peril import PERIL
    from sb3_peril.minari_demos import demonstrations_needed, load_demonstrations

    model = PERIL("Peg2D-v0", n_train_tasks=2, n_test_tasks=1, tasks_per_epoch=1, meta_batch_size=1, device="cpu")
    assert demonstrations_needed("peril", "Peg2D-v0") == model.n_demos + model.inference.n_heldout_demos == 6
    assert demonstrations_needed("peril", "Peg2D-v0", "test") == model.n_demos
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    assert cli_main(["demos", "--env", "Peg2D-v0", "--n-tasks", "2"]) == 0
    out = capsys.readouterr().out
    assert "Demonstrations: 6 per task on 2 train tasks, rolled by the expert" in out
    assert "Demonstrations: 2 tasks done in" in out
    demos = load_demonstrations("peril/Peg2D/expert-k6-train-v0")
    assert [d.n_demos for d in demos] == [6, 6]
    err = one_line_error(["demos", "--env", "Peg2D-v0", "--algo", "foo"], capsys)
    assert "unknown algorithm 'foo'" in err and "peril_a" in err
