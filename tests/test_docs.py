"""The documentation site (``docs/``): it builds with warnings as errors, its API reference has the public classes, its
Python blocks run as pasted at a tiny budget, and its shell commands name commands and flags that exist."""

from __future__ import annotations

import contextlib
import io
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
from test_readme import REPO, TinyPERIL, python_blocks, run_python_blocks

from sb3_peril.zoo.cli import COMMANDS, main

DOCS = REPO / "docs"
#: the pages whose Python blocks another test runs (``tests/test_readme.py``)
RUN_ELSEWHERE = ("guide.md",)
#: the pages of the site, each a ``docs/*.md``
PAGES = sorted(path.name for path in DOCS.glob("*.md"))
#: the pages whose shell commands are checked: the site's and the README, the front page
COMMAND_PAGES = (*PAGES, "../README.md")
#: the objects the API reference documents, by their anchor in ``api.html``
API_OBJECTS = (
    "sb3_peril.PERIL",
    "sb3_peril.PERIL.adapt",
    "sb3_peril.PERIL.evaluate_tasks",
    "sb3_peril.PERIL.observe",
    "sb3_peril.PERILPolicy",
    "sb3_peril.NoisyBC",
    "sb3_peril.Demonstrations",
    "sb3_peril.generate_demonstrations",
    "module-sb3_peril.task_interface",
    "sb3_peril.task_interface.register_task_type",
    "module-sb3_peril.meta_test_conditions",
    "module-peril_envs",
    "peril_envs.task_env.TaskEnv",
    "peril_envs.experts.register_expert",
    "peril_envs.metaworld.ML1Env",
    "peril_envs.metaworld.ML10Env",
    "module-sb3_peril.zoo",
    "sb3_peril.zoo.algorithms.ZooPERIL",
    "sb3_peril.zoo.configs.budget_kwargs",
    "sb3_peril.zoo.evaluation.MetaTestEvalCallback",
    "sb3_peril.zoo.cli.main",
)


def page_text(page: str) -> str:
    """The text of ``docs/<page>`` (``../README.md``: the README)."""
    return (DOCS / page).read_text()


def shell_lines(page: str) -> list[str]:
    """The command lines of the ``bash`` blocks of ``docs/<page>``, their comments cut off."""
    blocks = re.findall(r"^```bash\n(.*?)^```$", page_text(page), flags=re.DOTALL | re.MULTILINE)
    lines = [line for block in blocks for line in block.replace("\\\n", " ").splitlines()]  # continued lines joined
    return [line.split("  #")[0].strip() for line in lines if line.strip()]


def flags(command_line: str) -> list[str]:
    """The flags (``-x``, ``--name``) of one command of a command line."""
    return [token.split("=")[0] for token in shlex.split(command_line) if re.fullmatch(r"--?[A-Za-z][\w-]*(=.*)?", token)]


def has_flag(help_text: str, flag: str) -> bool:
    """Whether ``flag`` appears as a whole flag in ``help_text``."""
    return re.search(rf"(?<![\w-]){re.escape(flag)}(?![\w-])", help_text) is not None


def sb3_peril_help(command: str) -> str:
    """What ``sb3-peril <command> --help`` prints."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out), contextlib.suppress(SystemExit):
        main([command, "--help"])
    return out.getvalue()


def test_the_site_has_the_pages_of_its_toctree() -> None:
    index = page_text("index.md")
    listed = {
        line.strip() for block in re.findall(r"```\{toctree\}\n(.*?)```", index, re.DOTALL) for line in block.splitlines()
    }
    expected = {"installation", "getting_started", "guide", "algorithm", "environments", "zoo", "benchmarks", "results"}
    expected |= {"api", "changelog"}
    assert expected <= listed
    assert {name.removesuffix(".md") for name in PAGES} - {"index"} <= listed  # no page left out (sphinx -W says so too)


def test_the_pages_link_the_results_instead_of_quoting_them() -> None:
    for page in ("getting_started.md", "algorithm.md", "benchmarks.md"):
        assert "](path:../benchmarks/RESULTS.md)" in page_text(page), page
    for page in PAGES:
        text = page_text(page)
        assert not re.search(r"\b20\d\d-\d\d-\d\d\b", text), f"{page}: a date"
        assert not re.search(r"\bissue \d+", text, re.IGNORECASE), f"{page}: an issue number"
        assert not re.search(r"\b(?=[0-9a-f]*\d)(?=[0-9a-f]*[a-f])[0-9a-f]{7,40}\b", text), f"{page}: a commit hash"


@pytest.mark.parametrize("page", [page for page in PAGES if page not in RUN_ELSEWHERE and python_blocks(f"docs/{page}")])
def test_the_python_blocks_of_a_page_run_as_pasted_at_a_tiny_budget(
    page: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    namespace = run_python_blocks(f"docs/{page}", tmp_path, monkeypatch)
    if "PERIL(" in "".join(python_blocks(f"docs/{page}")):
        assert isinstance(namespace.get("model"), TinyPERIL)  # the page's model trained on the tiny budget


def test_the_pages_with_python_blocks_are_the_ones_users_paste_from() -> None:
    with_blocks = {page for page in PAGES if python_blocks(f"docs/{page}")}
    assert {"getting_started.md", "algorithm.md", "environments.md", "guide.md"} <= with_blocks
    getting_started = python_blocks("docs/getting_started.md")
    assert any("model.learn()" in block and 'budget_kwargs("Reach2D-v0", "cpu")' in block for block in getting_started)
    assert any("model.observe(" in block for block in getting_started)


def test_the_sb3_peril_commands_of_the_pages_exist_with_their_flags() -> None:
    lines = [line for page in COMMAND_PAGES for line in shell_lines(page) if line.startswith("sb3-peril ")]
    assert len(lines) >= 8
    helps: dict[str, str] = {}
    for line in lines:
        command = shlex.split(line)[1]
        assert command in COMMANDS, line
        help_text = helps.setdefault(command, sb3_peril_help(command))
        missing = [flag for flag in flags(line) if not has_flag(help_text, flag)]
        assert not missing, f"{line}: {missing} not in sb3-peril {command} --help"


def test_the_benchmark_commands_of_the_pages_exist_with_their_flags() -> None:
    lines = [line for page in COMMAND_PAGES for line in shell_lines(page) if re.match(r"python benchmarks/\w+\.py", line)]
    assert lines
    helps: dict[str, str] = {}
    for line in lines:
        script = shlex.split(line)[1]
        assert (REPO / script).is_file(), line
        if script not in helps:
            done = subprocess.run([sys.executable, script, "--help"], cwd=REPO, capture_output=True, text=True, timeout=120)
            assert done.returncode == 0, done.stderr
            helps[script] = done.stdout
        missing = [flag for flag in flags(line) if not has_flag(helps[script], flag)]
        assert not missing, f"{line}: {missing} not in {script} --help"


@pytest.mark.timeout(300)
def test_the_site_builds_with_warnings_as_errors_and_documents_the_api(tmp_path: Path) -> None:
    pytest.importorskip("sphinx")
    pytest.importorskip("myst_parser")
    pytest.importorskip("furo")
    out = tmp_path / "html"
    command = [sys.executable, "-m", "sphinx", "-W", "-q", "-b", "html", "-d", str(tmp_path / "doctrees"), "docs", str(out)]
    done = subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=280)
    assert done.returncode == 0, done.stderr[-4000:]
    for page in PAGES:
        assert (out / page.replace(".md", ".html")).is_file(), page
    api = (out / "api.html").read_text()
    missing = [name for name in API_OBJECTS if f'id="{name}"' not in api]
    assert not missing, missing
    assert "$$" not in (out / "algorithm.html").read_text()  # every equation went to MathJax
