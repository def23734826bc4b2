"""What the README says against what the project does: the install's extras, and (below) its code blocks run."""

from __future__ import annotations

import configparser
import re
import sys
import types
from pathlib import Path
from typing import Any

import gymnasium as gym
import pytest
from point_tasks import TINY_CONFIG

import sb3_peril
from sb3_peril import PERIL

REPO = Path(__file__).resolve().parent.parent


def readme_text() -> str:
    """The README with its line breaks turned into spaces (sentences wrap)."""
    return " ".join((REPO / "README.md").read_text().split())


def setup_cfg() -> configparser.ConfigParser:
    """The parsed ``setup.cfg``."""
    config = configparser.ConfigParser()
    config.read(REPO / "setup.cfg")
    return config


def test_readme_says_which_extras_install_ray_as_setup_cfg_does() -> None:
    text = readme_text()
    paragraph = text.split("What the extras add:", 1)[1].split(" The plain ", 1)[0]
    config = setup_cfg()
    extras = {name: value.split() for name, value in config["options.extras_require"].items()}
    with_ray = {name for name, requirements in extras.items() if any(r.startswith("ray") for r in requirements)}
    assert with_ray == {"tests", "sweep"}
    for name in with_ray:  # each extra's sentence ends with Ray Tune
        assert re.search(rf"`\.\[{name}\]` adds [^;]*Ray Tune", paragraph), name
    assert not any(line.startswith("ray") for line in config["options"]["install_requires"].split())
    assert "The plain `pip install -e .` has no Ray" in text


def test_readme_gives_the_cpu_build_of_torch_beside_the_first_command() -> None:
    text = readme_text()
    pin = re.search(r"pip install torch==([\d.]+) && pip install -e \"\.\[tests\]\"", text)
    assert pin is not None  # the first command, as it was
    assert f"pip install torch=={pin.group(1)} --index-url https://download.pytorch.org/whl/cpu" in text


# ------------------------------------------------------------------------------- the pages' python blocks run
#: the documents whose ``python`` blocks must run as pasted
DOCUMENTS = ("README.md", "docs/guide.md")
#: a budget that trains in about a second (the tests' tiny PERIL), forced over what a snippet asks for (the snippets
#: stay as users see them); the snippet's own expert and seed are kept
TINY_BUDGET: dict[str, Any] = {name: value for name, value in TINY_CONFIG.items() if name not in ("expert", "seed")}
#: at most this many trials and rollouts in an evaluation of a snippet
TINY_TRIALS, TINY_ROLLOUTS = 1, 2


def python_blocks(document: str) -> list[str]:
    """The ``python`` fenced code blocks of ``document`` (a path relative to the repository), in order.

    :param document: e.g. ``README.md``.
    """
    text = (REPO / document).read_text()
    return [match.group(1) for match in re.finditer(r"^```python\n(.*?)^```$", text, flags=re.DOTALL | re.MULTILINE)]


class TinyPERIL(PERIL):
    """PERIL at :data:`TINY_BUDGET`, whatever budget a snippet gives, with evaluations of at most
    :data:`TINY_TRIALS` trials of :data:`TINY_ROLLOUTS` rollouts."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        if kwargs.get("_init_setup_model", True):  # not SB3's load, which restores the saved values itself
            kwargs.update(TINY_BUDGET)
            if kwargs.get("train_tasks") is not None:  # a snippet's own task list: a few of its tasks
                kwargs["train_tasks"] = list(kwargs["train_tasks"])[: TINY_BUDGET["n_train_tasks"]]
                if isinstance(kwargs.get("demonstrations"), list):
                    kwargs["demonstrations"] = kwargs["demonstrations"][: TINY_BUDGET["n_train_tasks"]]
            if kwargs.get("test_tasks") is not None:
                kwargs["test_tasks"] = list(kwargs["test_tasks"])[: TINY_BUDGET["n_test_tasks"]]
        super().__init__(*args, **kwargs)

    def evaluate_tasks(self, tasks: Any = None, *args: Any, **kwargs: Any) -> dict[str, Any]:
        kwargs["n_trials"] = min(kwargs.get("n_trials", 1), TINY_TRIALS)
        kwargs["n_rollouts"] = min(kwargs.get("n_rollouts", 10), TINY_ROLLOUTS)
        return super().evaluate_tasks(tasks, *args, **kwargs)


def test_the_documents_have_the_blocks_users_paste() -> None:
    readme, guide = (python_blocks(name) for name in DOCUMENTS)
    assert len(readme) >= 1 and len(guide) >= 5
    api = next(block for block in readme if "model.learn()" in block)
    assert 'budget_kwargs("Reach2D-v0", "cpu")' in api  # the cpu budget beside the call
    assert "model.adapt(" in api  # it adapts what it trained
    online = next(block for block in guide if ".observe(" in block)
    assert re.search(r"^env = ", online, re.MULTILINE) and re.search(r"^demos = ", online, re.MULTILINE)
    trained = next(block for block in guide if ".learn()" in block)
    saved = next(block for block in guide if ".save(" in block)
    assert guide.index(trained) < guide.index(saved)  # section 3 saves a model that was trained
    assert "docs/guide.md" in (REPO / "README.md").read_text()


def run_python_blocks(document: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, tiny: bool = True) -> dict[str, Any]:
    """Run the ``python`` blocks of ``document`` one after the other in one session, as a user pastes them, in
    ``tmp_path`` (what they save lands there); the session's names at the end.

    :param document: a path relative to the repository, e.g. ``docs/guide.md``.
    :param tiny: with :class:`TinyPERIL` for ``from sb3_peril import PERIL`` (the snippets' text as it is, a tiny
        budget), else the snippets' own budget.
    :raises AssertionError: naming the block that failed.
    """
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    if tiny:
        monkeypatch.setattr(sb3_peril, "PERIL", TinyPERIL)
    session = types.ModuleType("pasted_snippets")  # later blocks use what earlier ones made
    monkeypatch.setitem(sys.modules, session.__name__, session)  # as __main__ is for a user (dataclasses look it up)
    registered = set(gym.registry)
    try:
        for i, block in enumerate(python_blocks(document)):
            try:
                exec(compile(block, f"{document}, python block {i + 1}", "exec"), session.__dict__)
            except Exception as error:
                raise AssertionError(f"{document}, python block {i + 1} failed:\n{block}") from error
    finally:
        for env_id in set(gym.registry) - registered:  # the guide's own family
            del gym.registry[env_id]
    return session.__dict__


@pytest.mark.parametrize("document", DOCUMENTS)
def test_the_python_blocks_run_as_pasted_at_a_tiny_budget(
    document: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    namespace = run_python_blocks(document, tmp_path, monkeypatch)
    assert isinstance(namespace.get("model"), TinyPERIL)  # every block ran, on the tiny budget


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_the_guide_runs_as_pasted_at_its_own_budget_and_adapts(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The guide's blocks unpatched: section 2's budget trains a model that section 3 adapts to a new task."""
    namespace = run_python_blocks("docs/guide.md", tmp_path, monkeypatch, tiny=False)
    assert namespace["line_model"].evaluate_tasks(n_rollouts=3)["success_after_3"] >= 0.8
    assert namespace["result"].successes.any()  # section 3's new task, solved within its 3 rollouts
