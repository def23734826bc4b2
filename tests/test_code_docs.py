"""The package's docstrings and comments say what a thing is and why, never where or when a value was measured.

Measurements belong to the results (``RESULTS.md`` and each results folder's ``NOTES.md``); a docstring that quotes
them goes stale the day the numbers move. This test reads every docstring (with :mod:`ast`) and every comment (with
:mod:`tokenize`) of ``sb3_peril/`` and ``peril_envs/`` and fails on a results path, a commit hash, a percentage, a
date or an issue number. Code is not read: a ``%`` in a format string or a path built in code is not narrative.
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PACKAGES = ("sb3_peril", "peril_envs")

# Each pattern names one kind of narrative that has no place in a docstring or a comment.
FORBIDDEN = {
    "a results path": re.compile(r"benchmarks/results|(?<![\w.-])results/"),
    # A commit: 7 to 40 lowercase hex digits, with at least one digit and one letter, as a word of its own.
    "a commit hash": re.compile(r"(?<![\w.-])(?=[0-9a-f]*[0-9])(?=[0-9a-f]*[a-f])[0-9a-f]{7,40}(?![\w-])"),
    "a percentage": re.compile(r"\d+(?:\.\d+)?\s?%"),
    "a date": re.compile(r"\b\d{4}-\d{2}-\d{2}\b"),
    "an issue number": re.compile(r"\bissues?\s+#?\d+|(?<![\w&/])#\d+\b", re.IGNORECASE),
}


def docstrings(source: str) -> list[tuple[int, str]]:
    """The docstrings of a module, its classes and its functions.

    :param source: the module's source
    :return: (line of the docstring, its text) for each docstring
    """
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                value = body[0].value.value
                if isinstance(value, str):
                    found.append((body[0].lineno, value))
    return found


def comments(source: str) -> list[tuple[int, str]]:
    """The comments of a module.

    :param source: the module's source
    :return: (line of the comment, its text) for each comment
    """
    tokens = tokenize.generate_tokens(io.StringIO(source).readline)
    return [(token.start[0], token.string) for token in tokens if token.type == tokenize.COMMENT]


def narrative(source: str) -> list[str]:
    """What in a module's docstrings and comments cites a measurement's where or when.

    :param source: the module's source
    :return: one line per finding: the line number, the kind of narrative and the text that matched
    """
    findings = []
    for line, text in docstrings(source) + comments(source):
        for kind, pattern in FORBIDDEN.items():
            for match in pattern.finditer(text):
                findings.append(f"line {line + text[: match.start()].count(chr(10))}: {kind}: {match.group()!r}")
    return findings


def modules() -> list[Path]:
    """Every ``.py`` file of the packages."""
    return sorted(path for package in PACKAGES for path in (REPO / package).rglob("*.py"))


def test_the_packages_have_modules_to_check() -> None:
    assert len(modules()) > 50


@pytest.mark.parametrize("path", modules(), ids=lambda path: str(path.relative_to(REPO)))
def test_no_docstring_or_comment_cites_a_measurement(path: Path) -> None:
    findings = narrative(path.read_text())
    assert not findings, f"{path.relative_to(REPO)}:\n" + "\n".join(findings)


@pytest.mark.parametrize(
    "planted",
    [
        '"""Measured in benchmarks/results/validation/NOTES.md."""\n',
        '"""See results/sweep for the runs."""\n',
        "x = 1  # chosen after commit a6e7f03\n",
        "x = 1  # 73% zero-shot on the validation tasks\n",
        "x = 1  # 12.5 % better\n",
        'def f() -> None:\n    """Timed on 2026-12-18."""\n',
        "x = 1  # as issue 16 asks\n",
        'class A:\n    """The fix for #16."""\n',
    ],
)
def test_each_kind_of_narrative_is_found(planted: str) -> None:
    assert narrative(planted)


@pytest.mark.parametrize(
    "clean",
    [
        'x = "%d steps" % 3  # a format string is code\n',
        'path = "benchmarks/results/sweep"  # where the sweep writes\n',
        "x = 1e-3  # the learning rate of the decoder, small because the reward is sparse\n",
        "x = 0xdeadbeef1  # hex in code\n",
        '"""Returns the deadline and the adapted policy; each task is a ``TaskEnv``."""\n',
        "x = 1  # noqa: E501\n",
        "x = 1  # type: ignore[arg-type]\n",
    ],
)
def test_code_and_plain_prose_are_not_narrative(clean: str) -> None:
    assert not narrative(clean)
