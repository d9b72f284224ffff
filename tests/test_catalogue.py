"""The README's catalogue of bad inputs: every row names a test that exists and a known exit code."""

from __future__ import annotations

import ast
import re
from functools import cache
from pathlib import Path

from calib.errors import ExitCode

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
CATALOGUE_TESTS = ROOT / "tests" / "calib" / "test_cli_catalogue.py"
TEST_CELL = re.compile(r"`(tests/[\w/]+\.py)::(test_\w+)`")


def _section(text: str, heading: str) -> list[str]:
    """The lines under ``heading`` up to the next heading of the same or a higher level."""
    lines = text.splitlines()
    start = lines.index(heading)
    depth = len(heading) - len(heading.lstrip("#"))
    ends = re.compile(rf"#{{1,{depth}}} ")
    fenced = False
    for k in range(start + 1, len(lines)):
        fenced ^= lines[k].startswith("```")
        if not fenced and ends.match(lines[k]):
            return lines[start + 1 : k]
    return lines[start + 1 :]


def _first_table(lines: list[str]) -> list[list[str]]:
    """The cells of the body rows of the first markdown table in ``lines``."""
    start = next(k for k, line in enumerate(lines) if line.startswith("|"))
    table = []
    for line in lines[start:]:
        if not line.startswith("|"):
            break
        table.append([cell.strip() for cell in re.split(r"(?<!\\)\|", line)[1:-1]])
    assert set("".join(table[1])) <= set("-: "), "the second line separates the header"
    return table[2:]


def _is_heading(row: list[str]) -> bool:
    return row[0].startswith("**") and all(cell == "" for cell in row[1:])


@cache
def _readme() -> str:
    return README.read_text(encoding="utf-8")


def _rows() -> list[list[str]]:
    table = _first_table(_section(_readme(), "## Bad inputs"))
    assert all(len(row) == 4 for row in table), [row for row in table if len(row) != 4]
    return [row for row in table if not _is_heading(row)]


def _documented_exit_codes() -> set[int]:
    return {int(row[0]) for row in _first_table(_section(_readme(), "### Exit codes"))}


@cache
def _functions(path: Path) -> frozenset[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    return frozenset(
        node.name for node in tree.body if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
    )


def test_the_section_sits_just_before_estimation():
    headings = [line for line in _readme().splitlines() if line.startswith("## ")]
    assert headings[headings.index("## Bad inputs") + 1] == "## Estimation"


def test_at_least_40_rows_each_with_a_behaviour():
    rows = _rows()
    assert len(rows) >= 40
    assert all(row[0] and row[1] for row in rows)


def test_every_exit_code_is_a_documented_one():
    codes = _documented_exit_codes()
    assert codes == {0, 1, 2, 3, 4, 5}  # the README's Exit codes table, read above
    assert codes == {int(code) for code in ExitCode}
    for row in _rows():
        assert row[2].isdigit(), row
        assert int(row[2]) in codes, row


def test_every_row_names_a_test_that_exists():
    for row in _rows():
        match = TEST_CELL.fullmatch(row[3])
        assert match, row
        path = ROOT / match[1]
        assert path.is_file(), row
        assert match[2] in _functions(path), row


def test_every_catalogue_test_backs_a_row():
    named = {TEST_CELL.fullmatch(row[3])[2] for row in _rows()}  # type: ignore[index]
    tests = {name for name in _functions(CATALOGUE_TESTS) if name.startswith("test_")}
    assert tests - named == set()
