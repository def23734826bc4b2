"""README.md as a front page: short, no measurement narrative, and its results tables are RESULTS.md's figures."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
README = (REPO / "README.md").read_text()
RESULTS = (REPO / "benchmarks" / "RESULTS.md").read_text()

#: README's column or row names against RESULTS.md's method names
METHODS = {"PERIL": "PERIL", "PERIL-A": "PERIL-A", "MetaIL": "MetaIL", "PEARL": "PEARL", "Noisy-BC": "Noisy-BC"}
CONDITION_SECTIONS = {"`altered`": "### `altered`", "`truncated`": "### `truncated`"}


def tables(text: str) -> list[list[list[str]]]:
    """Every Markdown table of ``text``: its rows (header first, the ``---`` row left out), each a list of cells."""
    found: list[list[list[str]]] = []
    current: list[list[str]] = []
    for line in [*text.splitlines(), ""]:
        if line.startswith("|"):
            cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
            if not all(set(cell) <= {"-", " "} for cell in cells):
                current.append(cells)
        elif current:
            found.append(current)
            current = []
    return found


def section(text: str, heading: str) -> str:
    """The body of the Markdown section ``heading`` (a whole heading line) up to the next heading of any level."""
    start = text.index(f"\n{heading}\n") + len(heading) + 2
    following = re.search(r"^#{1,6} ", text[start:], flags=re.MULTILINE)
    return text[start : start + following.start()] if following else text[start:]


def readme_table(first_header: str) -> list[list[str]]:
    """README's table whose first header cell is ``first_header``."""
    return next(table for table in tables(README) if table[0][0] == first_header)


def cell(table: list[list[str]], row: str, column: str) -> str:
    """The cell of ``table`` in the row whose first cell is ``row`` and the column headed ``column``."""
    header = table[0]
    return next(line for line in table[1:] if line[0] == row)[header.index(column)]


def test_the_front_page_is_short_and_free_of_measurement_narrative() -> None:
    assert len(README.split()) <= 1500
    assert not re.search(r"\b20\d\d-\d\d-\d\d\b", README)  # a date
    assert not re.search(r"\b(?=[0-9a-f]*[a-f])(?=[0-9a-f]*\d)[0-9a-f]{7,40}\b", README)  # a commit hash
    assert not re.search(r"\b(issue|#)\s?\d+\b", README, flags=re.IGNORECASE)  # an issue number
    assert not re.search(r"\b(Xeon|EPYC|AMX|AVX512|VM)\b", README)  # a machine


def test_the_first_command_is_seeded_as_the_time_it_states() -> None:
    first = section(README, "## First run")
    assert "sb3-peril train --algo peril --env Reach2D-v0 --budget cpu --seed 0" in first
    assert re.search(r"takes \d+ to \d+ minutes on a quiet 2-core CPU", first)


def test_the_headline_table_is_table_1_of_results_md() -> None:
    table = readme_table("family")
    families = ["Reach2D-v0", "Peg2D-v0", "Stick2D-v0", "Key2D-v0", "Reach3D-v0"]
    assert [row[0] for row in table[1:]] == [*families, "mean over the five"]
    for row in table[1:]:
        heading = "### Mean over the five families" if row[0] == "mean over the five" else f"### {row[0]}"
        source = tables(section(RESULTS, heading))[0]
        assert cell(table, row[0], "PERIL zero-shot") == cell(source, "PERIL", "zero-shot"), row[0]
        for column, method in METHODS.items():
            assert cell(table, row[0], column) == cell(source, method, "within 3"), (row[0], column)


@pytest.mark.parametrize("condition", list(CONDITION_SECTIONS))
def test_the_conditions_table_is_results_md_s_paired_difference_within_3(condition: str) -> None:
    table = readme_table("condition")
    source = tables(section(RESULTS, CONDITION_SECTIONS[condition]))[0]  # the first table: within 3 rollouts
    assert "within 3" in section(RESULTS, CONDITION_SECTIONS[condition]).split("|", 1)[0]
    for family in table[0][1:]:
        assert cell(table, condition, family) == cell(source, "PERIL adapting - frozen (paired)", family), family


def test_the_meta_world_table_is_the_budget_s_rows_of_results_md() -> None:
    table = readme_table("env")
    for row in table[1:]:
        env = row[0].strip("`")
        source = tables(section(RESULTS, f"### {env}"))[0]
        acting = source[0].index("acting")
        for method in table[0][1:]:
            rows = [line for line in source[1:] if line[0] == method and "not the budget" not in line[acting]]
            assert len(rows) == 1, (env, method)
            assert cell(table, row[0], method) == rows[0][source[0].index("within 3")], (env, method)
