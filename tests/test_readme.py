"""The README's Python examples (``>>>`` in pycon/python blocks) run as doctests.

Run from the repository root, so the examples' relative paths (``sample_logs/...``) work; the
blocks share one namespace, in order, as a notebook's cells do. Console examples (``$ calib
...``) are not run here.
"""

from __future__ import annotations

import doctest
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
BLOCK = re.compile(r"^```(?:pycon|python)[ \t]*\n(.*?)^```[ \t]*$", re.MULTILINE | re.DOTALL)
FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def readme_doctests(text: str) -> list[doctest.DocTest]:
    """One doctest per fenced pycon/python block holding ``>>>`` examples, with its line."""
    parser = doctest.DocTestParser()
    tests = []
    for match in BLOCK.finditer(text):
        line = text.count("\n", 0, match.start(1))
        test = parser.get_doctest(match.group(1), {}, f"README.md:{line + 1}", "README.md", line)
        if test.examples:
            tests.append(test)
    return tests


def test_the_parser_finds_examples_in_blocks_only():
    text = "```pycon\n>>> 1 + 1\n2\n```\n\n```console\n>>> 3\n```\n\n```python\n>>> 2\n2\n```\n"
    tests = readme_doctests(text)
    assert [len(t.examples) for t in tests] == [1, 1]
    assert [t.examples[0].want for t in tests] == ["2\n", "2\n"]
    assert tests[1].lineno == 10


def test_a_wrong_example_fails():
    (test,) = readme_doctests("```pycon\n>>> 1 + 1\n3\n```\n")
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    assert runner.run(test, out=lambda _: None).failed == 1


def test_readme_examples(monkeypatch):
    import matplotlib as mpl

    mpl.use("Agg")
    tests = readme_doctests(README.read_text(encoding="utf-8"))
    if not tests:
        pytest.fail("README.md has no >>> examples in pycon or python blocks")
    monkeypatch.chdir(ROOT)
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    report: list[str] = []
    shared: dict[str, object] = {"__name__": "readme"}
    for test in tests:
        test.globs = shared  # one namespace, block after block, as a notebook's cells
        runner.run(test, out=report.append, clear_globs=False)
    results = runner.summarize(verbose=False)
    assert results.attempted > 0
    assert results.failed == 0, "".join(report)
