"""The benchmark runner (``python -m bench``): its table and a tiny case. No timings checked."""

from __future__ import annotations

import json
import math
import sys
import types

import pytest

from bench import run
from bench.inputs import Inputs

TINY = "wall --distance 2 --no-adapt --seed 1 --cmd-rate 10 --no-truth"


def _row(case, figure, unit, baseline, baseline_figure, part="p"):
    return {
        "part": part,
        "case": case,
        "figure": figure,
        "unit": unit,
        "baseline": baseline,
        "baseline_figure": baseline_figure,
    }


@pytest.mark.parametrize(
    ("value", "text"),
    [
        (None, "-"),
        (1234567.8, "1,234,568"),
        (123.4, "123"),
        (12.34, "12.3"),
        (1.234, "1.23"),
        (0.01234, "0.0123"),
    ],
)
def test_numbers_have_three_or_four_significant_digits(value, text):
    assert run.number(value) == text


def test_ratio_is_figure_over_baseline():
    assert run.ratio(_row("c", 3.0, "s", "b", 1.5)) == "2"
    assert run.ratio(_row("c", 1.0, "s", "b", 3.0)) == "0.333"
    assert run.ratio(_row("c", None, "", "", None)) == "-"
    assert run.ratio(_row("c", 1.0, "s", "b", 0.0)) == "-"


def test_text_table_aligns_columns():
    rows = [
        _row("import ros1", 123456.0, "msg/s", "rosbags", 61728.0),
        _row("x", 0.5, "s", "b", 2.0),
    ]
    lines = run.text_table(rows).splitlines()
    assert lines[0].split() == [
        "part",
        "case",
        "figure",
        "unit",
        "baseline",
        "baseline",
        "figure",
        "ratio",
    ]
    assert set(lines[1]) == {"-", " "}
    assert lines[2].split()[-1] == "2"
    assert lines[3].split()[-1] == "0.25"
    # right-aligned numbers end in the same column
    assert lines[2].index("123,456") + len("123,456") == lines[3].index("0.5") + len("0.5")


def test_markdown_table_has_one_line_per_row_and_escapes_pipes():
    rows = [_row("a|b", 2.0, "s", "base", 1.0)]
    lines = run.markdown_table(rows).splitlines()
    assert lines[0] == "| part | case | figure | unit | baseline | baseline figure | ratio |"
    assert lines[1] == "|---|---|---:|---|---|---:|---:|"
    assert lines[2] == "| p | a\\|b | 2.00 | s | base | 1.00 | 2 |"


def test_parts_not_installed_and_failing_parts_give_one_row_each(monkeypatch, capsys):
    broken = types.ModuleType("bench._broken_part")

    def measure(repeats):
        raise RuntimeError("boom")

    broken.measure = measure
    monkeypatch.setitem(sys.modules, "bench._broken_part", broken)
    monkeypatch.setitem(run.PARTS, "absent", (("bench._no_such_part", "measure"),))
    monkeypatch.setitem(run.PARTS, "broken", (("bench._broken_part", "measure"),))
    rows = run.collect(["absent", "broken"], 1, Inputs())
    assert [(r["part"], r["case"]) for r in rows] == [
        ("absent", "part not installed"),
        ("broken", "failed: RuntimeError: boom"),
    ]
    assert "boom" in capsys.readouterr().err


def test_a_part_falls_back_to_the_next_module(monkeypatch):
    good = types.ModuleType("bench._good_part")
    good.measure = lambda repeats: [
        {"case": "c", "figure": repeats, "unit": "u", "baseline": "b", "baseline_figure": 1.0}
    ]
    monkeypatch.setitem(sys.modules, "bench._good_part", good)
    monkeypatch.setitem(
        run.PARTS, "either", (("bench._no_such_part", "measure"), ("bench._good_part", "measure"))
    )
    assert run.collect(["either"], 3, Inputs()) == [
        {
            "part": "either",
            "case": "c",
            "figure": 3,
            "unit": "u",
            "baseline": "b",
            "baseline_figure": 1.0,
        }
    ]


def test_unknown_parts_and_formats_are_refused():
    with pytest.raises(SystemExit):
        run.parse(["--only", "nothing"])
    with pytest.raises(SystemExit):
        run.parse(["--formats", "ros3"])
    with pytest.raises(SystemExit):
        run.parse(["--repeats", "0"])


def test_write_readme_replaces_the_block_only(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text(f"# t\n\nbefore\n{run.README_START}\nold\n{run.README_END}\nafter\n")
    run.write_readme(readme, "new table")
    assert (
        readme.read_text()
        == f"# t\n\nbefore\n{run.README_START}\nnew table\n{run.README_END}\nafter\n"
    )
    plain = tmp_path / "plain.md"
    plain.write_text("no block\n")
    with pytest.raises(SystemExit):
        run.write_readme(plain, "x")


def test_a_tiny_import_case_runs_and_caches_its_logs(tmp_path, capsys):
    args = ["--only", "import", "--formats", "csv,ros2-mcap", "--repeats", "1"]
    args += ["--scenario", TINY, "--cache", str(tmp_path), "--json"]
    assert run.main(args) == 0
    out = capsys.readouterr()
    rows = json.loads(out.out)
    assert "simulating" in out.err
    cases = [(r["case"].split(" (")[0], r["baseline"]) for r in rows]
    assert cases == [
        ("import csv", "pandas.read_csv"),
        ("import ros2-mcap", "rosbags AnyReader + deserialize"),
        ("import ros2-mcap", "rosbags AnyReader, raw messages (floor)"),
    ]
    for r in rows:
        assert math.isfinite(r["figure"])
        assert r["figure"] > 0
        assert r["baseline_figure"] > 0
    # 2 m at 0.4 m/s: about 5 s of 10 ms samples, one CSV row each
    rows_csv = int(rows[0]["case"].split("(")[1].split()[0].replace(",", ""))
    assert 480 < rows_csv < 800
    assert len(list(tmp_path.iterdir())) == 2  # one cached folder per format
    assert run.main(args) == 0
    assert "simulating" not in capsys.readouterr().err  # cached


@pytest.mark.slow
def test_a_tiny_estimate_case_measures_time_and_memory(tmp_path, capsys):
    args = ["--only", "estimate,startup", "--formats", "csv", "--repeats", "1"]
    args += ["--scenario", TINY.replace("--distance 2", "--distance 5"), "--cache", str(tmp_path)]
    args += ["--json"]
    assert run.main(args) == 0
    rows = json.loads(capsys.readouterr().out)
    units = [(r["part"], r["unit"]) for r in rows]
    assert units[:2] == [("estimate", "s"), ("estimate", "MB")]
    assert ("startup", "s") in units
    for r in rows:
        assert r["figure"] > 0
        assert r["baseline_figure"] > 0
    bare = [
        r["baseline_figure"]
        for r in rows
        if r["unit"] == "MB" and r["baseline"] == "python -c pass"
    ]
    assert bare
    assert all(mb < 60 for mb in bare)  # a bare interpreter's own peak, not the forking parent's


def test_rows_of_an_earlier_run_print_as_markdown(tmp_path, capsys):
    rows = [_row("import csv (10 rows)", 2000.0, "rows/s", "pandas.read_csv", 4000.0, "import")]
    saved = tmp_path / "rows.json"
    saved.write_text(json.dumps(rows))
    assert run.main(["--from-json", str(saved), "--markdown", "--repeats", "3"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("Medians of 3 runs on ")
    assert (
        "| import | import csv (10 rows) | 2,000 | rows/s | pandas.read_csv | 4,000 | 0.5 |" in out
    )
