"""Benchmark: start-up of the ``calib`` command (wall time and peak RSS, medians).

Run on demand: ``python bench/startup.py [REPEATS] [--against PYTHON]``. Each case runs in a
fresh interpreter (``python -m calib ...``), REPEATS times, interleaved with its baseline so
both see the same load on a shared machine; the figure is the median wall time (s) or the
median peak resident set size (MB, the child's ``ru_maxrss``).

The baseline of each case is its floor, what any tool of this stack pays for it: for
``--help`` a one-command typer app printing its help (typer renders it with rich); for
``estimate`` an interpreter importing the libraries the estimate uses (numpy, pandas for
``read_csv``, scipy's ``optimize`` and ``special``) and doing nothing else. ``--against
PYTHON`` instead runs the same command with another interpreter whose ``calib`` is another
checkout (e.g. a venv whose ``.pth`` puts an export of ``main`` first): before and after.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

if __package__ in {None, ""}:  # python bench/startup.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.timing import run_child

ROOT = Path(__file__).resolve().parent.parent
SAMPLE = ROOT / "sample_logs" / "wall_taped.csv"
_TYPER_HELP = (
    "import typer\napp = typer.Typer()\n@app.command()\ndef run(x: int = 0) -> None:\n"
    "    'Run.'\n@app.command()\ndef other() -> None:\n    'Other.'\napp()"
)
_NEUTRAL = tempfile.mkdtemp(prefix="calib-bench-")
CASES: tuple[tuple[str, tuple[str, ...], str, tuple[str, ...]], ...] = (
    (
        "calib --help",
        ("-m", "calib", "--help"),
        "typer app --help",
        ("-c", _TYPER_HELP, "--help"),
    ),
    (
        "calib estimate sample_logs/wall_taped.csv",
        ("-m", "calib", "estimate", str(SAMPLE)),
        "import numpy, pandas, scipy.optimize+special",
        ("-c", "import numpy, pandas, scipy.optimize, scipy.special"),
    ),
)


def run_once(args: tuple[str, ...], python: str = sys.executable) -> tuple[float, float]:
    """One fresh interpreter running ``args``: (wall time s, peak RSS MB).

    Started through :func:`bench.timing.run_child`'s small launcher: Linux carries the
    forking process's peak into a child's ``ru_maxrss``, so a child forked from this
    benchmark would report the benchmark's memory.

    Raises:
        RuntimeError: The command failed (its exit status is not 0).
    """
    # not a checkout: ``-m`` puts the working folder first on the path
    return run_child([python, *args], cwd=str(_NEUTRAL))


def measure(repeats: int, against: str | None = None) -> list[dict[str, object]]:
    """Median wall time and peak RSS of each case and of its baseline, same run.

    Args:
        repeats: Runs of each case and of its baseline (interleaved).
        against: Run the baseline as the same command with this interpreter (another
            checkout's ``calib``) instead of the case's floor.

    Returns:
        One row per case and figure: ``case``, ``figure`` (median), ``unit`` (s or MB),
        ``baseline`` (what the baseline is), ``baseline_figure`` (its median).
    """
    rows: list[dict[str, object]] = []
    for case, args, floor_name, floor in CASES:
        base_args = args if against is not None else floor
        base_name = f"same, {against}" if against is not None else floor_name
        python = against or sys.executable
        mine: list[tuple[float, float]] = []
        base: list[tuple[float, float]] = []
        run_once(args)  # warm the file cache and the bytecode
        run_once(base_args, python)
        for _ in range(repeats):
            mine.append(run_once(args))
            base.append(run_once(base_args, python))
        for index, unit, what in ((0, "s", "wall"), (1, "MB", "peak RSS")):
            rows.append(
                {
                    "case": f"{case} ({what})",
                    "figure": statistics.median(m[index] for m in mine),
                    "unit": unit,
                    "baseline": base_name,
                    "baseline_figure": statistics.median(b[index] for b in base),
                }
            )
    return rows


def main() -> None:
    """Print the start-up table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("repeats", nargs="?", type=int, default=5)
    parser.add_argument("--against", default=None, help="baseline interpreter")
    ns = parser.parse_args()
    rows = measure(ns.repeats, ns.against)
    width = max(len(str(r["case"])) for r in rows)
    print(f"{'case':<{width}}  {'median':>8}  {'baseline':>8}  ratio  baseline is")
    for r in rows:
        figure, baseline = float(r["figure"]), float(r["baseline_figure"])  # type: ignore[arg-type]
        print(
            f"{r['case']!s:<{width}}  {figure:>6.3f} {r['unit']!s:<2}  {baseline:>6.3f} "
            f"{r['unit']!s:<2} {figure / baseline:5.2f}  {r['baseline']}"
        )


if __name__ == "__main__":
    main()
