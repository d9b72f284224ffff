"""numba (the extra ``fast``) is imported only by a run that asks for the compiled loop.

Each check runs in a fresh interpreter and reports which modules got loaded.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from replay.closed_loop import numba_available

ROOT = Path(__file__).resolve().parents[2]

_CLI = """
import sys
from calib.cli.main import main
sys.argv = ["calib", *{args!r}]
try:
    main()
except SystemExit as exit:
    code = exit.code
else:
    code = 0
print("RESULT", code, "numba" in sys.modules, "llvmlite" in sys.modules)
"""

_RUN = """
import sys
import numpy as np
from replay.closed_loop import run_closed_loop, spec_from_config, variants_from_config
from replay.closed_loop_types import LoopDrive
from replay.scenarios import wall_config
config = wall_config(1.0)
drive = LoopDrive(commands=np.full((5, 2), 100.0), gains=np.ones((5, 2)))
run_closed_loop(spec_from_config(config), drive, variants_from_config(config), backend={backend!r})
print("RESULT", 0, "numba" in sys.modules, "llvmlite" in sys.modules)
"""


def _loaded(code: str) -> tuple[int, bool]:
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=False
    )
    line = next(row for row in done.stdout.splitlines() if row.startswith("RESULT"))
    _, exit_code, numba, llvmlite = line.split()
    return int(exit_code), numba == "True" or llvmlite == "True"


@pytest.mark.parametrize(
    "args",
    [["--help"], ["estimate", "sample_logs/wall_taped.csv"]],
    ids=["help", "estimate"],
)
def test_commands_that_do_not_simulate_do_not_import_numba(args: list[str]) -> None:
    exit_code, numba = _loaded(_CLI.format(args=args))
    assert exit_code == 0
    assert not numba


def test_the_numpy_loop_does_not_import_numba() -> None:
    assert _loaded(_RUN.format(backend="plain")) == (0, False)


def test_the_compiled_loop_imports_numba() -> None:
    # The positive control of the checks above: they can see numba when it is loaded.
    if not numba_available():
        pytest.skip("numba is not installed (the extra 'fast')")
    assert _loaded(_RUN.format(backend="auto")) == (0, True)


_NO_CACHE = """
import numba.core.caching as caching
caching.CacheImpl._locator_classes = []  # as when no cache directory is writable
import numpy as np
from replay.closed_loop import run_closed_loop, spec_from_config, variants_from_config
from replay.closed_loop_types import LoopDrive
from replay.scenarios import wall_config
config = wall_config(1.0)
drive = LoopDrive(commands=np.full((5, 2), 100.0), gains=np.ones((5, 2)))
run = run_closed_loop(
    spec_from_config(config), drive, variants_from_config(config), backend="numba"
)
import replay.closed_loop_numba as kernel
print("RESULT", 0, kernel._kernel._cache.__class__.__name__ == "NullCache", False)
"""


def test_the_compiled_loop_runs_without_a_writable_cache() -> None:
    if not numba_available():
        pytest.skip("numba is not installed (the extra 'fast')")
    assert _loaded(_NO_CACHE) == (0, True)
