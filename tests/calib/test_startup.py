"""Start-up budget: which heavy modules a command loads, and the lazy package exports.

Nothing here is timed (the machine is shared; ``bench/startup.py`` measures). Each command
runs in a fresh interpreter, as ``python -m calib ...``, and reports the modules it loaded:
``calib --help`` must load no numpy, scipy, pandas, matplotlib, bag library, numba or dask
(typer renders the help with rich, so rich is allowed). ``calib estimate`` of a CSV needs
numpy, pandas (``read_csv``) and scipy (``optimize.least_squares`` of the lsq bound and
``special.stdtrit`` of the 95 % intervals), but never matplotlib, a bag library, numba or
dask, and never ``scipy.stats`` (about 0.75 s to import), in any log format.
``calib report`` draws, so it loads matplotlib.
"""

from __future__ import annotations

import ast
import importlib
import json
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "sample_logs" / "wall_taped.csv"
PACKAGES = ("calib", "formats", "replay")

HEAVY = ("numpy", "scipy", "pandas", "matplotlib", "rosbags", "mcap", "numba", "dask")
NOT_FOR_HELP = HEAVY
NOT_FOR_A_CSV = ("matplotlib", "rosbags", "mcap", "numba", "dask")

# Runs ``python -m calib ARGS`` (or imports MODULE) and writes the loaded top-level
# packages and the exit status as JSON to the file given first.
PROBE = """
import json, runpy, sys
out, mode, *args = sys.argv[1:]
status = 0
if mode == "import":
    __import__(args[0])
else:
    sys.argv = ["calib", *args]
    try:
        runpy.run_module("calib", run_name="__main__", alter_sys=True)
    except SystemExit as stop:
        status = stop.code if isinstance(stop.code, int) else 1
with open(out, "w") as f:
    json.dump({"status": status, "modules": sorted({m.split(".")[0] for m in sys.modules})}, f)
"""


def _probe(tmp_path: Path, mode: str, *args: str) -> set[str]:
    out = tmp_path / "probe.json"
    done = subprocess.run(
        [sys.executable, "-c", PROBE, str(out), mode, *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    seen = json.loads(out.read_text())
    assert seen["status"] == 0, done.stderr
    return set(seen["modules"])


def test_the_probe_sees_a_heavy_import(tmp_path):
    assert {"numpy", "scipy"} <= _probe(tmp_path, "import", "scipy.linalg")


@pytest.mark.parametrize("module", ["calib", "formats", "replay", "calib.cli.main"])
def test_importing_a_package_or_the_cli_loads_nothing_heavy(tmp_path, module):
    assert _probe(tmp_path, "import", module) & set(NOT_FOR_HELP) == set()


def test_help_loads_nothing_heavy(tmp_path):
    assert _probe(tmp_path, "cli", "--help") & set(NOT_FOR_HELP) == set()


@pytest.mark.parametrize(
    "command",
    ["estimate", "simulate", "report", "compare", "validate", "batch", "history", "drift"],
)
def test_a_command_help_loads_nothing_heavy(tmp_path, command):
    assert _probe(tmp_path, "cli", command, "--help") & set(NOT_FOR_HELP) == set()


def test_estimate_of_a_csv_loads_no_plotting_and_no_bag_library(tmp_path):
    loaded = _probe(tmp_path, "cli", "estimate", str(SAMPLE), "-q")
    assert {"numpy", "pandas"} <= loaded  # it did read the CSV
    assert loaded & set(NOT_FOR_A_CSV) == set()


# As PROBE, but the full names of the loaded modules (``scipy.stats``, not ``scipy``).
PROBE_FULL = PROBE.replace('{m.split(".")[0] for m in sys.modules}', "set(sys.modules)")


def _probe_full(tmp_path: Path, *args: str) -> set[str]:
    out = tmp_path / "probe_full.json"
    done = subprocess.run(
        [sys.executable, "-c", PROBE_FULL, str(out), "cli", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    seen = json.loads(out.read_text())
    assert seen["status"] == 0, done.stderr
    return set(seen["modules"])


def test_the_full_probe_sees_a_submodule(tmp_path):
    assert PROBE_FULL != PROBE
    loaded = _probe_full(tmp_path, "estimate", str(SAMPLE), "-q")
    assert {"scipy.optimize", "scipy.special", "pandas.io.parsers"} <= loaded


@pytest.mark.parametrize(
    "log", ["wall_taped.csv", "wall_taped.mcap", "wall_taped.bag", "wall_taped_ros2"]
)
@pytest.mark.parametrize("method", ["mrac", "lsq", "all"])
def test_estimate_never_loads_scipy_stats(tmp_path, log, method):
    loaded = _probe_full(
        tmp_path, "estimate", str(ROOT / "sample_logs" / log), "--method", method, "-q"
    )
    assert "scipy.optimize" in loaded  # it did fit
    assert {m for m in loaded if m == "scipy.stats" or m.startswith("scipy.stats.")} == set()


def test_report_loads_matplotlib(tmp_path):
    loaded = _probe(tmp_path, "cli", "report", str(SAMPLE), "-o", str(tmp_path / "r.pdf"), "-q")
    assert "matplotlib" in loaded
    assert (tmp_path / "r.pdf").stat().st_size > 0
    assert loaded & {"rosbags", "mcap", "numba", "dask"} == set()


# --- the lazy package exports ----------------------------------------------------------------


def _type_checking_imports(package: str) -> dict[str, str]:
    """``name: module`` of the imports under ``if TYPE_CHECKING:`` in the package's init."""
    init = ROOT / package / "__init__.py"
    names: dict[str, str] = {}
    for node in ast.parse(init.read_text()).body:
        if isinstance(node, ast.If) and ast.unparse(node.test) == "TYPE_CHECKING":
            for imp in node.body:
                assert isinstance(imp, ast.ImportFrom), ast.unparse(imp)
                for alias in imp.names:
                    own = imp.module == package  # ``from calib import api``: the submodule
                    names[alias.asname or alias.name] = (
                        f"{package}.{alias.name}" if own else str(imp.module)
                    )
    return names


@pytest.mark.parametrize("package", PACKAGES)
def test_all_the_lazy_table_and_the_type_checking_block_agree(package):
    module = importlib.import_module(package)
    table = module._LAZY
    public = set(module.__all__) - {"__version__"}
    assert len(module.__all__) == len(set(module.__all__))
    assert sorted(public - set(table)) == [], "in __all__ but not in _LAZY"
    assert sorted(set(table) - public) == [], "in _LAZY but not in __all__"
    assert _type_checking_imports(package) == table


@pytest.mark.parametrize("package", PACKAGES)
def test_every_public_name_imports_from_its_package(package):
    module = importlib.import_module(package)
    for name in module.__all__:
        namespace: dict[str, object] = {}
        exec(f"from {package} import {name}", namespace)
        assert namespace[name] is getattr(module, name)
        assert name in dir(module)


@pytest.mark.parametrize("package", PACKAGES)
def test_every_public_name_is_its_modules_object_after_every_submodule_loaded(package):
    module = importlib.import_module(package)
    for sub in pkgutil.walk_packages(module.__path__, f"{package}."):
        importlib.import_module(sub.name)  # binds each submodule on the package
    for name, source in module._LAZY.items():
        found = importlib.import_module(source)
        expected = found if source == f"{package}.{name}" else getattr(found, name)
        assert getattr(module, name) is expected, name


def test_star_import_gives_every_public_name():
    namespace: dict[str, object] = {}
    exec("from formats import *", namespace)
    import formats

    assert set(formats.__all__) <= set(namespace)


def test_a_submodule_is_an_attribute_of_its_package_as_before():
    code = (
        "import calib, formats, replay, sys\n"
        "assert 'calib.estimate' not in sys.modules\n"
        "assert calib.estimate.estimate_gains is sys.modules['calib.estimate'].estimate_gains\n"
        "assert formats.csv_log.read_csv_log and replay.engine.converged_parameter\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=False
    )
    assert done.returncode == 0, done.stderr


@pytest.mark.parametrize("package", PACKAGES)
def test_an_unknown_name_is_an_attribute_error(package):
    module = importlib.import_module(package)
    with pytest.raises(AttributeError, match="no_such_name"):
        _ = module.no_such_name
    with pytest.raises(ImportError):
        exec(f"from {package} import no_such_name", {})


def test_the_cli_choices_are_the_library_enums():
    from calib.cli.estimate import AdaptationLaw as CliLaw
    from calib.cli.simulate import Scenario as CliScenario
    from replay.mrac import AdaptationLaw
    from replay.scenarios import Scenario

    assert [m.value for m in CliLaw] == [m.value for m in AdaptationLaw]
    assert [m.value for m in CliScenario] == [m.value for m in Scenario]


def test_the_cli_drift_bound_is_the_library_default():
    from calib.cli.drift import DEFAULT_BOUND as CLI_BOUND
    from calib.fleet_drift import DEFAULT_BOUND

    assert CLI_BOUND == DEFAULT_BOUND
