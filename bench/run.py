"""The benchmark runner: ``python -m bench`` (or ``python bench/run.py``).

Runs the selected parts, each case ``--repeats`` times, and prints one table of medians: each
figure beside its baseline measured in the same run, and their ratio (figure / baseline
figure). The machine may be shared and noisy: read the ratios, not the absolute figures.

Parts (``--only PART,...``; default: all but ``lsq``):

- ``import``: reading the 1-hour log in every format (:mod:`bench.imports`).
- ``containers``: raw container iteration (:mod:`bench.containers`).
- ``estimate``: ``calib estimate`` end to end, wall time and peak RSS (:mod:`bench.cli_cases`).
- ``startup``: ``calib --help`` start-up (:mod:`bench.startup`, else :mod:`bench.cli_cases`).
- ``estimator``: the estimator vs the number of orientations K (:mod:`bench.estimator`).
- ``closed_loop``: closed-loop simulation steps/s (:mod:`bench.closed_loop`).
- ``replay_variants``, ``mrac_variants``: the older variant benchmarks.
- ``fleet``: ``calib batch`` logs/s on the process pool (1 and 2 workers) and a local Dask
  cluster, with the per-log overhead of each (:mod:`bench.fleet`).
- ``lsq``: the least-squares accuracy study (:mod:`bench.bench_lsq`), printed before the table.

A part not on this checkout shows as one "part not installed" row.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import json
import os
import platform
import re
import shlex
import sys
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path

if __package__ in {None, ""}:  # python bench/run.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.inputs import DEFAULT_CACHE, FORMATS, HOUR, ISSUE_SHAPE, Inputs, tool_version

PARTS: dict[str, tuple[tuple[str, str], ...]] = {
    "import": (("bench.imports", "measure"),),
    "containers": (("bench.containers", "measure"),),
    "estimate": (("bench.cli_cases", "measure_estimate"),),
    "startup": (("bench.startup", "measure"), ("bench.cli_cases", "measure_help")),
    "estimator": (("bench.estimator", "measure"),),
    "closed_loop": (("bench.closed_loop", "measure"),),
    "replay_variants": (("bench.bench_replay_variants", "measure"),),
    "mrac_variants": (("bench.bench_mrac_variants", "measure"),),
    "fleet": (("bench.fleet", "measure"),),
}
"""Part name: where its ``measure`` is, in order of preference."""

REPORTS = ("lsq",)
"""Parts that print a report of their own instead of rows (only with ``--only``)."""

COLUMNS = ("part", "case", "figure", "unit", "baseline", "baseline figure", "ratio")

README_START = "<!-- bench:start (python -m bench --write-readme README.md) -->"
README_END = "<!-- bench:end -->"


def _load(part: str) -> Callable[..., list[dict]] | None:
    """The part's measure function, or None when no module of it is installed."""
    for module_name, function in PARTS[part]:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as err:
            if err.name == module_name:
                continue
            raise
        return getattr(module, function)  # type: ignore[no-any-return]
    return None


def collect(parts: Sequence[str], repeats: int, inputs: Inputs) -> list[dict]:
    """Rows of every part in ``parts``, each with its ``part`` key.

    A part not installed gives one row ``part not installed``; a part that fails gives one
    row ``failed: ...`` (with the traceback on stderr) and the others still run.
    """
    rows: list[dict] = []
    for part in parts:
        print(f"bench: {part} ...", file=sys.stderr, flush=True)
        try:
            measure = _load(part)
            if measure is None:
                rows.append(_empty(part, "part not installed"))
                continue
            kwargs = (
                {"inputs": inputs} if "inputs" in inspect.signature(measure).parameters else {}
            )
            rows.extend({"part": part, **r} for r in measure(repeats, **kwargs))
        except Exception as err:  # noqa: BLE001 - one failing part must not hide the others
            traceback.print_exc()
            rows.append(_empty(part, f"failed: {type(err).__name__}: {err}"))
    return rows


def _empty(part: str, case: str) -> dict:
    return {
        "part": part,
        "case": case,
        "figure": None,
        "unit": "",
        "baseline": "",
        "baseline_figure": None,
    }


def number(value: float | None) -> str:
    """A figure for the table: three or four significant digits, thousands separated."""
    if value is None:
        return "-"
    size = abs(value)
    if size >= 1000:
        return f"{value:,.0f}"
    if size >= 100:
        return f"{value:.0f}"
    if size >= 10:
        return f"{value:.1f}"
    if size >= 1:
        return f"{value:.2f}"
    return f"{value:.3g}"


def ratio(row: dict) -> str:
    """``figure / baseline_figure``, or ``-``."""
    figure, base = row.get("figure"), row.get("baseline_figure")
    if figure is None or base is None or base == 0:
        return "-"
    return f"{figure / base:.3g}"


def cells(row: dict) -> list[str]:
    """The row's table cells, in :data:`COLUMNS` order."""
    return [
        str(row.get("part", "")),
        str(row["case"]),
        number(row["figure"]),
        str(row["unit"]),
        str(row["baseline"]),
        number(row["baseline_figure"]),
        ratio(row),
    ]


NUMERIC = {2, 5, 6}
"""Right-aligned columns."""


def text_table(rows: Sequence[dict]) -> str:
    """The rows as an aligned plain-text table."""
    table = [list(COLUMNS), *(cells(r) for r in rows)]
    widths = [max(len(line[i]) for line in table) for i in range(len(COLUMNS))]

    def line(values: Sequence[str]) -> str:
        return "  ".join(
            v.rjust(w) if i in NUMERIC else v.ljust(w)
            for i, (v, w) in enumerate(zip(values, widths, strict=True))
        ).rstrip()

    rule = "  ".join("-" * w for w in widths)
    return "\n".join([line(table[0]), rule, *(line(t) for t in table[1:])])


def markdown_table(rows: Sequence[dict]) -> str:
    """The rows as a Markdown table (``|`` in a cell escaped)."""
    align = ["---:" if i in NUMERIC else "---" for i in range(len(COLUMNS))]
    out = ["| " + " | ".join(COLUMNS) + " |", "|" + "|".join(align) + "|"]
    out += ["| " + " | ".join(c.replace("|", "\\|") for c in cells(r)) + " |" for r in rows]
    return "\n".join(out)


def machine() -> str:
    """One line naming the machine: cores, CPU model, Python, diffdrive-calib version."""
    model = platform.processor() or platform.machine()
    try:
        text = Path("/proc/cpuinfo").read_text(encoding="utf-8")
        match = re.search(r"^model name\s*:\s*(.+)$", text, re.MULTILINE)
        model = match.group(1).strip() if match else model
    except OSError:
        pass
    return (
        f"{os.cpu_count()} cores ({model}), Python {platform.python_version()}, "
        f"{platform.system()}, diffdrive-calib {tool_version()}"
    )


def markdown(rows: Sequence[dict], repeats: int, inputs: Inputs) -> str:
    """The README block: the machine, the log, the table."""
    scenario = " ".join(inputs.scenario)
    runs = f"{repeats} run{'s' if repeats != 1 else ''}"
    return (
        f"Medians of {runs} on {machine()}; the machine is shared (other jobs ran), "
        "so compare each figure with its baseline in the same row (ratio = figure / baseline "
        "figure: above 1 is faster for a rate, below 1 is faster for a time).\n"
        f"The 1-hour log: `calib simulate {scenario}` in each format.\n\n" + markdown_table(rows)
    )


def write_readme(path: Path, block: str) -> None:
    """Replace the text between the README's bench markers with ``block``.

    Raises:
        SystemExit: The markers are missing.
    """
    text = path.read_text(encoding="utf-8")
    start, end = text.find(README_START), text.find(README_END)
    if start < 0 or end < start:
        raise SystemExit(f"{path}: no {README_START} ... {README_END} block")
    head = text[: start + len(README_START)]
    path.write_text(f"{head}\n{block}\n{text[end:]}", encoding="utf-8")


def parse(argv: Sequence[str] | None) -> argparse.Namespace:
    """The runner's command line."""
    parser = argparse.ArgumentParser(
        prog="python -m bench", description=__doc__.split("\n\n")[1] if __doc__ else None
    )
    known = [*PARTS, *REPORTS]
    parser.add_argument("--repeats", type=int, default=5, help="runs of each case (default 5)")
    parser.add_argument(
        "--only", default=",".join(PARTS), help=f"parts, comma-separated: {', '.join(known)}"
    )
    parser.add_argument(
        "--formats", default=",".join(FORMATS), help="log formats of import and estimate"
    )
    parser.add_argument(
        "--cache", type=Path, default=DEFAULT_CACHE, help=f"log cache (default {DEFAULT_CACHE})"
    )
    parser.add_argument(
        "--scenario",
        default=shlex.join((*HOUR, *ISSUE_SHAPE)),
        help="calib simulate arguments of the log (default: the 1-hour wall run)",
    )
    parser.add_argument(
        "--from-json",
        type=Path,
        metavar="FILE",
        help="print the rows of an earlier --json run (with its --repeats) instead of measuring",
    )
    out = parser.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true", help="print the rows as JSON")
    out.add_argument("--markdown", action="store_true", help="print the table for the README")
    out.add_argument(
        "--write-readme", type=Path, metavar="README", help="put the table into README's block"
    )
    args = parser.parse_args(argv)
    args.parts = [p for p in args.only.split(",") if p]
    unknown = sorted(set(args.parts) - set(known))
    if unknown:
        parser.error(f"unknown part {unknown[0]!r} (known: {', '.join(known)})")
    formats = tuple(f for f in args.formats.split(",") if f)
    if set(formats) - set(FORMATS):
        parser.error(f"unknown format in {args.formats!r} (known: {', '.join(FORMATS)})")
    if args.repeats < 1:
        parser.error("--repeats must be at least 1")
    args.inputs = Inputs(
        cache=args.cache, scenario=tuple(shlex.split(args.scenario)), formats=formats
    )
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark; 0, or 1 when a part failed."""
    args = parse(argv)
    if args.from_json is not None:
        rows = json.loads(args.from_json.read_text(encoding="utf-8"))
        return _show(args, rows)
    if "lsq" in args.parts:
        from bench.bench_lsq import main as lsq_main  # noqa: PLC0415 - only when asked

        lsq_main([])
    parts = [p for p in args.parts if p not in REPORTS]
    return _show(args, collect(parts, args.repeats, args.inputs))


def _show(args: argparse.Namespace, rows: list[dict]) -> int:
    """Print (or write into the README) the rows as asked; 1 when a part failed."""
    if args.json:
        print(json.dumps(rows, indent=1))
    elif args.markdown:
        print(markdown(rows, args.repeats, args.inputs))
    elif args.write_readme is not None:
        write_readme(args.write_readme, markdown(rows, args.repeats, args.inputs))
    elif rows:
        print(f"medians of {args.repeats} run(s); ratio = figure / baseline figure; {machine()}")
        print(text_table(rows))
    return 1 if any(str(r["case"]).startswith("failed:") for r in rows) else 0


if __name__ == "__main__":
    raise SystemExit(main())
