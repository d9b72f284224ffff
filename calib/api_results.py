"""Results of :mod:`calib.api`: the library's results with ``to_frame()`` and ``plot()``.

Each class is a thin frozen wrapper; the library's own result is ``.result`` (and
``summary()`` gives the same JSON-ready document as the command's ``--json``). ``to_frame()``
returns a pandas ``DataFrame`` (one row per result, or one per row of a table: estimate
methods, log topics, variants, compared errors, a plan's lengths, simulated runs, report
pages). ``plot(ax=None)`` draws on a matplotlib ``Axes`` (an off-screen one when None, as
:mod:`calib.plots` does: no pyplot state, nothing shown or saved) and returns the artists.
"""

from __future__ import annotations

import dataclasses
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from calib.comparing import VariantMetrics, inner_loop_document
from calib.documents import document, plan_document
from calib.errors import CalibError
from calib.exporting import ExportOutcome
from calib.identify import DriveFit, InnerLoopRun
from calib.job import EstimateOutcome
from calib.methods import MethodResult
from calib.plans import Plan
from calib.replaying import VariantReplay
from calib.report import Report
from calib.robot_config import GeometrySource
from calib.simulation import SimulationReport
from calib.validation import ValidationOutcome
from formats.gains import GainFile
from formats.inspect import LogInspection

if TYPE_CHECKING:
    from matplotlib.artist import Artist
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from pandas import DataFrame

__all__ = [
    "CompareResult",
    "EstimateResult",
    "ExportResult",
    "InspectResult",
    "PlotChoiceError",
    "ReplayResult",
    "ReportResult",
    "SimulateResult",
    "ValidateResult",
]


class PlotChoiceError(CalibError, ValueError):
    """An unknown quantity or page asked of a result's ``plot``."""


def _axes(ax: Axes | None) -> Axes:
    """``ax``, or a new off-screen Axes (no pyplot state)."""
    if ax is not None:
        return ax
    from matplotlib.figure import Figure  # noqa: PLC0415 - matplotlib only when plotting

    return Figure(layout="constrained").add_subplot()


def _frame(rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> DataFrame:
    import pandas as pd  # noqa: PLC0415 - pandas only when a frame is asked for

    return pd.DataFrame(list(rows), columns=list(columns))


def _nan(value: float | None) -> float:
    return math.nan if value is None else float(value)


def _choice(what: str, value: str, allowed: Sequence[str]) -> None:
    if value not in allowed:
        raise PlotChoiceError(f"unknown {what} {value!r}; one of {', '.join(allowed)}")


class _Shown:
    """A short ``repr`` (not the library result's arrays) and a table for notebooks."""

    def _brief(self) -> dict[str, object]:
        raise NotImplementedError

    def to_frame(self) -> DataFrame:
        """The result as a table."""
        raise NotImplementedError

    def __repr__(self) -> str:
        """``Name(key=value, ...)`` of the headline numbers."""
        inner = ", ".join(f"{k}={v!r}" for k, v in self._brief().items())
        return f"{type(self).__name__}({inner})"

    def _repr_html_(self) -> str:
        """The frame as HTML (what Jupyter shows for the result)."""
        return str(self.to_frame().to_html())


@dataclass(frozen=True, repr=False)
class EstimateResult(_Shown):
    """What :func:`calib.api.estimate` found.

    Attributes:
        result: The estimate job's outcome (every method estimated, the chosen one).
        geometry_source: Where the robot's nominal geometry came from.
        robot_warnings: What resolving the robot description warned about (also issued as
            Python warnings).
    """

    result: EstimateOutcome
    geometry_source: GeometrySource
    robot_warnings: tuple[str, ...] = ()

    def _brief(self) -> dict[str, object]:
        return {
            "method": self.method,
            "c_right": self.c_right,
            "ci95": self.ci95,
            "converged": self.converged,
        }

    @property
    def chosen(self) -> MethodResult:
        """The chosen method's result (the first when none was recommended)."""
        return self.result.chosen or self.result.results[0]

    @property
    def c_left(self) -> float:
        """Left encoder compensation gain (1)."""
        return self.chosen.c_left

    @property
    def c_right(self) -> float:
        """Right gain: the wheel diameter ratio ``d_R / d_L`` (NaN when none)."""
        return self.chosen.c_right

    @property
    def ratio(self) -> float:
        """Wheel diameter ratio ``d_R / d_L`` (``c_right / c_left``)."""
        return self.chosen.ratio

    @property
    def ci95(self) -> tuple[float, float]:
        """95 % interval of ``c_right``."""
        return self.chosen.ci95

    @property
    def sigma(self) -> float:
        """Standard deviation of ``c_right``."""
        return self.chosen.sigma

    @property
    def crlb(self) -> float:
        """Cramér-Rao standard deviation of the ratio for this log."""
        return self.chosen.crlb

    @property
    def method(self) -> str:
        """The chosen method (``mrac`` or ``lsq``)."""
        return self.chosen.method

    @property
    def converged(self) -> bool:
        """Whether the chosen estimate converged (the CLI exits 4 when not)."""
        return self.result.converged

    @property
    def verdict(self) -> str:
        """``converged`` or ``NOT converged: <reason>``."""
        return self.chosen.verdict

    def summary(self) -> dict[str, Any] | list[dict[str, Any]]:
        """What ``calib estimate --json`` prints.

        One object; with ``method="all"`` the JSON Lines as a list: one ``kind: method``
        object per method, then the ``kind: summary`` object.
        """
        if not self.result.compared:
            return self.result.summary()
        rows = [{"kind": "method", **self.result.method_summary(r)} for r in self.result.results]
        return [*rows, {"kind": "summary", **self.result.summary()}]

    def to_frame(self) -> DataFrame:
        """One row per method estimated (``method="all"``: every supported one)."""
        chosen = self.result.chosen
        rows = [
            {
                "method": r.method,
                "c_left": r.c_left,
                "c_right": r.c_right,
                "ratio": r.ratio,
                "ci95_low": r.ci95[0],
                "ci95_high": r.ci95[1],
                "sigma": r.sigma,
                "crlb": r.crlb,
                "sigma_over_crlb": r.sigma_over_crlb,
                "converged": r.converged,
                "verdict": r.verdict,
                "recommended": chosen is not None and r.method == chosen.method,
                "wheelbase": _nan(r.wheelbase),
                "scale": _nan(r.scale),
                "gyro_bias": _nan(r.gyro_bias),
                "n_measurements": r.n_measurements,
                "n_outliers": r.n_outliers,
                "distance_m": r.distance_m,
                "duration_s": r.duration_s,
                "n_runs": r.n_runs,
            }
            for r in self.result.results
        ]
        columns = list(rows[0]) if rows else ["method", "c_right"]
        return _frame(rows, columns)

    def plot(self, ax: Axes | None = None) -> list[Artist]:
        """Each method's ``c_right`` with its 95 % interval (dimensionless)."""
        ax = _axes(ax)
        results = self.result.results
        x = np.arange(len(results), dtype=np.float64)
        artists: list[Artist] = [
            ax.vlines(x, [r.ci95[0] for r in results], [r.ci95[1] for r in results]),
            *ax.plot(x, [r.c_right for r in results], "o", label="c_right"),
        ]
        ax.set_xticks(x, [r.method for r in results])
        ax.set_xlim(-0.5, len(results) - 0.5)
        ax.set_ylabel("encoder compensation gain $c_2^R$ (95 % interval)")
        ax.set_title(f"estimate from {self.result.source_file}")
        return artists


@dataclass(frozen=True, repr=False)
class InspectResult(_Shown):
    """What :func:`calib.api.inspect` saw in a log.

    Attributes:
        result: The inspection (format, topics, mapping, warnings, ``error`` when the log
            cannot be imported: the CLI then exits 3).
        geometry_source: Where the robot's nominal geometry came from.
        robot_warnings: What resolving the robot description warned about.
    """

    result: LogInspection
    geometry_source: GeometrySource
    robot_warnings: tuple[str, ...] = ()

    def _brief(self) -> dict[str, object]:
        r = self.result
        return {"path": str(r.path), "fmt": r.fmt, "topics": len(r.topics), "ok": self.ok}

    @property
    def ok(self) -> bool:
        """Whether the log can be imported."""
        return not self.result.error

    @property
    def error(self) -> str:
        """Why the log cannot be imported (empty when it can)."""
        return self.result.error

    def to_frame(self) -> DataFrame:
        """One row per topic: name, type, count, rate (Hz) and the roles mapped to it."""
        roles: dict[str, list[str]] = {}
        for role, topic, _ in self.result.mapping:
            roles.setdefault(topic, []).append(role)
        rows = [
            {
                "topic": t.name,
                "msgtype": t.msgtype,
                "count": t.count,
                "rate_hz": t.rate_hz,
                "roles": ", ".join(roles.get(t.name, [])),
            }
            for t in self.result.topics
        ]
        return _frame(rows, ["topic", "msgtype", "count", "rate_hz", "roles"])

    def plot(self, ax: Axes | None = None) -> list[Artist]:
        """Messages per topic as horizontal bars."""
        ax = _axes(ax)
        topics = self.result.topics
        bars = ax.barh([t.name for t in topics], [t.count for t in topics])
        ax.set_xlabel("messages")
        ax.set_title(f"{Path(self.result.path).name} ({self.result.fmt})")
        return list(bars)


def _replay_axes(ax: Axes, replays: Sequence[VariantReplay], quantity: str) -> list[Artist]:
    """Replayed gain (step) or counterfactual orientation (deg) of each variant vs travel (m).

    The same curves as :func:`calib.plots.comparison_figure`'s two panels, on one Axes.
    """
    _choice("quantity", quantity, ("gain", "orientation"))
    artists: list[Artist] = []
    for r in replays:
        if quantity == "gain":
            artists += ax.step(r.travel, r.gains, where="post", label=r.variant.name)
        else:
            artists += ax.plot(r.travel, np.degrees(r.theta), label=r.variant.name)
    ax.set_xlabel("distance travelled (m)")
    ax.set_ylabel(
        "encoder compensation gain $c_2^R$" if quantity == "gain" else "orientation error (deg)"
    )
    ax.legend()
    return artists


@dataclass(frozen=True, repr=False)
class ReplayResult(_Shown):
    """What :func:`calib.api.replay` replayed.

    Attributes:
        result: One replay per variant, in the order asked.
    """

    result: tuple[VariantReplay, ...]
    geometry_source: str = "robot-file"

    def _brief(self) -> dict[str, object]:
        return {"variants": [r.variant.name for r in self.result]}

    def summary(self) -> list[dict[str, object]]:
        """The lines ``calib replay --json`` prints, one per variant."""
        source = {"geometry_source": self.geometry_source}
        return [document(r.summary() | source, "variant") for r in self.result]

    def to_frame(self) -> DataFrame:
        """One row per variant (null numbers become NaN)."""
        rows = []
        for r in self.result:
            s = r.summary()
            ci = s.pop("ci95")
            low, high = ci if isinstance(ci, list) else (None, None)
            rows.append({**s, "ci95_low": _nan(low), "ci95_high": _nan(high)})
        for row in rows:
            for key in ("final_gain", "c_right"):
                row[key] = _nan(row[key])  # type: ignore[arg-type]
        columns = [
            "name",
            "adapt",
            "law",
            "gamma",
            "gamma_p",
            "u1",
            "final_gain",
            "c_right",
            "ci95_low",
            "ci95_high",
            "converged",
            "reason",
        ]
        return _frame(rows, columns)

    def plot(self, ax: Axes | None = None, quantity: str = "gain") -> list[Artist]:
        """Each variant's replayed ``gain`` or counterfactual ``orientation`` vs travel."""
        return _replay_axes(_axes(ax), self.result, quantity)


@dataclass(frozen=True, repr=False)
class CompareResult(_Shown):
    """What :func:`calib.api.compare` compared.

    Attributes:
        result: The metrics of each variant (rows of the table), in the order asked.
        replays: The replays they were computed from.
        inner_loop: With ``inner_loop=True``: the identified drives and the inner-loop runs.
    """

    result: tuple[VariantMetrics, ...]
    replays: tuple[VariantReplay, ...]
    inner_loop: tuple[DriveFit, tuple[InnerLoopRun, ...]] | None = None
    geometry_source: str = "robot-file"

    def _brief(self) -> dict[str, object]:
        return {"variants": [r.name for r in self.result]}

    def summary(self) -> list[dict[str, object]]:
        """The lines ``calib compare --json`` prints: the variant rows, then the inner loop's."""
        source = {"geometry_source": self.geometry_source}
        lines = [document(r.as_dict() | source, "variant") for r in self.result]
        if self.inner_loop is not None:
            doc = inner_loop_document(*self.inner_loop)
            lines.append(document(doc | source, "inner_loop"))
        return lines

    def to_frame(self) -> DataFrame:
        """One row per variant (the compare table; NaN where undefined)."""
        return _frame(
            [dataclasses.asdict(r) for r in self.result],
            [f.name for f in dataclasses.fields(VariantMetrics)],
        )

    def inner_loop_frame(self) -> DataFrame:
        """One row per inner-loop controller run (empty without ``inner_loop=True``)."""
        runs = self.inner_loop[1] if self.inner_loop is not None else ()
        return _frame(
            [dataclasses.asdict(r) for r in runs],
            [f.name for f in dataclasses.fields(InnerLoopRun)],
        )

    def plot(self, ax: Axes | None = None, quantity: str = "gain") -> list[Artist]:
        """Each variant's replayed ``gain`` or counterfactual ``orientation`` vs travel."""
        return _replay_axes(_axes(ax), self.replays, quantity)

    def figure(self) -> Figure:
        """Both panels, as ``calib compare --plot`` saves them (not saved here)."""
        from calib.plots import comparison_figure  # noqa: PLC0415 - lazy matplotlib

        return comparison_figure(self.replays)


@dataclass(frozen=True, repr=False)
class ValidateResult(_Shown):
    """What :func:`calib.api.validate` found on the held-out run.

    Attributes:
        result: The validation with the gain file, robot and warnings.
        geometry_source: Where the robot's nominal geometry came from.
        robot_warnings: What resolving the robot description warned about.
    """

    result: ValidationOutcome
    geometry_source: GeometrySource
    robot_warnings: tuple[str, ...] = ()

    def _brief(self) -> dict[str, object]:
        return {"improvement": self.improvement, "worse": self.worse}

    @property
    def improvement(self) -> float:
        """Improvement factor of the final heading error (nominal over calibrated)."""
        return self.result.validation.improvement

    @property
    def worse(self) -> bool:
        """Whether the calibration makes the held-out run worse (the CLI exits 4)."""
        return self.result.validation.worse

    def summary(self) -> dict[str, Any]:
        """The document ``calib validate --json`` prints."""
        return self.result.summary()

    def to_frame(self) -> DataFrame:
        """One row per compared error (rad or m, see ``unit``)."""
        rows = [
            {
                "quantity": c.quantity,
                "unit": c.unit,
                "nominal": c.nominal,
                "calibrated": c.calibrated,
                "sigma": c.sigma,
                "factor": c.factor,
                "factor_ci95_low": c.factor_ci95[0],
                "factor_ci95_high": c.factor_ci95[1],
                "worse": c.worse,
            }
            for c in self.result.validation.comparisons
        ]
        return _frame(
            rows,
            [
                "quantity",
                "unit",
                "nominal",
                "calibrated",
                "sigma",
                "factor",
                "factor_ci95_low",
                "factor_ci95_high",
                "worse",
            ],
        )

    def plot(self, ax: Axes | None = None) -> list[Artist]:
        """Improvement factor of each error with its 95 % interval (log scale; 1: no change).

        An unbounded interval end is drawn at the top of the axes.
        """
        ax = _axes(ax)
        comps = self.result.validation.comparisons
        x = np.arange(len(comps), dtype=np.float64)
        finite = [v for c in comps for v in (c.factor, *c.factor_ci95) if 0 < v < math.inf]
        top = 10.0 * max(finite, default=1.0)
        bottom = 0.1 * min(finite, default=1.0)

        def clip(v: float) -> float:
            return min(max(v, bottom), top)

        artists: list[Artist] = [
            ax.vlines(
                x, [clip(c.factor_ci95[0]) for c in comps], [clip(c.factor_ci95[1]) for c in comps]
            ),
            *ax.plot(x, [clip(c.factor) for c in comps], "o"),
            ax.axhline(1.0, color="k", ls=":"),
        ]
        ax.set_yscale("log")
        ax.set_ylim(bottom, top)
        ax.set_xticks(x, [c.quantity for c in comps])
        ax.set_xlim(-0.5, len(comps) - 0.5)
        ax.set_ylabel("improvement factor |nominal| / |calibrated|")
        return artists


@dataclass(frozen=True, repr=False)
class PlanResult(_Shown):
    """What :func:`calib.api.plan` planned.

    Attributes:
        result: The plan (one straight-run length per method, the turns when asked).
    """

    result: Plan

    def _brief(self) -> dict[str, object]:
        return {
            "source": self.result.source,
            "lengths_m": {p.method: p.length for p in self.result.lengths},
        }

    def summary(self) -> dict[str, Any]:
        """The document ``calib plan --json`` prints."""
        return plan_document(self.result)

    def to_frame(self) -> DataFrame:
        """One row per straight-run length plan, then one for the turns plan when there is one.

        Columns: ``plan`` (``length`` or ``turns``), ``method``, ``kind``, ``length_m``,
        ``sigma`` (predicted ratio sd), ``target`` (of the ratio, or of the wheelbase in m
        for ``turns``), ``speed`` (m/s), ``turns``, ``leg_m``, ``angle_rad``,
        ``wheelbase_sigma`` (m); NaN where a column does not apply.
        """
        rows: list[dict[str, Any]] = [
            {
                "plan": "length",
                "method": p.method,
                "kind": p.kind,
                "length_m": p.length,
                "sigma": p.sigma,
                "target": p.target,
                "speed": p.speed,
            }
            for p in self.result.lengths
        ]
        t = self.result.turns
        if t is not None:
            rows.append(
                {
                    "plan": "turns",
                    "method": "lsq",
                    "kind": t.kind,
                    "sigma": t.ratio_sigma,
                    "target": t.target,
                    "turns": t.turns,
                    "leg_m": t.leg,
                    "angle_rad": t.angle,
                    "wheelbase_sigma": t.wheelbase_sigma,
                }
            )
        columns = [
            "plan",
            "method",
            "kind",
            "length_m",
            "sigma",
            "target",
            "speed",
            "turns",
            "leg_m",
            "angle_rad",
            "wheelbase_sigma",
        ]
        return _frame(rows, columns)

    def plot(self, ax: Axes | None = None) -> list[Artist]:
        """The straight-run length each method needs (m), bars labelled with its sigma."""
        ax = _axes(ax)
        lengths = self.result.lengths
        bars = ax.bar([p.method for p in lengths], [p.length for p in lengths])
        ax.bar_label(bars, labels=[f"sigma {p.sigma:.3g}" for p in lengths])
        ax.set_ylabel("straight run length (m)")
        ax.set_title(f"{self.result.source}: target ratio sigma {self.result.target:g}")
        return list(bars)


@dataclass(frozen=True, repr=False)
class SimulateResult(_Shown):
    """What :func:`calib.api.simulate` ran.

    Attributes:
        result: The scenario's runs and their summaries.
        written: ``(log, robot file or None)`` written with ``output``, or None.
    """

    result: SimulationReport
    written: tuple[Path, Path | None] | None = None

    def _brief(self) -> dict[str, object]:
        return {
            "scenario": self.result.runs.scenario.value,
            "runs": [s.label for s in self.result.summaries],
        }

    def to_frame(self) -> DataFrame:
        """One row per run: final pose (m, m, rad), gain, distance (m), errors (rad, m)."""
        rows = [
            {
                "label": s.label,
                "distance_m": s.distance,
                "x_m": s.final_pose[0],
                "y_m": s.final_pose[1],
                "theta_rad": s.final_pose[2],
                "final_gain": s.final_gain,
                "max_orientation_error_rad": s.max_orientation_error,
                "final_contour_error_m": s.final_contour_error,
                "n_adaptation_steps": s.n_adaptation_steps,
            }
            for s in self.result.summaries
        ]
        columns = [
            "label",
            "distance_m",
            "x_m",
            "y_m",
            "theta_rad",
            "final_gain",
            "max_orientation_error_rad",
            "final_contour_error_m",
            "n_adaptation_steps",
        ]
        return _frame(rows, columns)

    def plot(self, ax: Axes | None = None, quantity: str = "trajectory") -> list[Artist]:
        """Each run's ``trajectory``, ``orientation`` error or ``gain`` (calib.plots)."""
        from calib.plots import (  # noqa: PLC0415 - lazy matplotlib
            plot_gain_convergence,
            plot_orientation_error,
            plot_trajectory,
        )

        draw = {
            "trajectory": plot_trajectory,
            "orientation": plot_orientation_error,
            "gain": plot_gain_convergence,
        }
        _choice("quantity", quantity, tuple(draw))
        ax = _axes(ax)
        runs = self.result.runs
        results = [r for r in (runs.calibration, runs.without, runs.with_) if r is not None]
        artists: list[Artist] = []
        for s, r in zip(self.result.summaries, results, strict=True):
            artists += draw[quantity](ax, r, s.label)
        ax.legend()
        return artists

    def figure(self) -> Figure:
        """The scenario's figure, as ``calib simulate --plot`` saves it (not saved here)."""
        from calib.plots import scenario_figure  # noqa: PLC0415 - lazy matplotlib

        return scenario_figure(self.result)


@dataclass(frozen=True, repr=False)
class ExportResult(_Shown):
    """What :func:`calib.api.export` exported.

    Attributes:
        result: The export (text, file written, backup, diff).
        gains: The gain file exported.
        fmt: The export format.
    """

    result: ExportOutcome
    gains: GainFile
    fmt: str

    def _brief(self) -> dict[str, object]:
        written = self.result.written
        return {"fmt": self.fmt, "written": str(written) if written is not None else None}

    @property
    def text(self) -> str | None:
        """The exported text (None when a file was updated in place)."""
        return self.result.text

    def to_frame(self) -> DataFrame:
        """One row: format, the gains, and what was written."""
        o, g = self.result, self.gains
        row = {
            "format": self.fmt,
            "c_left": g.c_left,
            "c_right": g.c_right,
            "ratio": g.ratio,
            "written": str(o.written) if o.written is not None else None,
            "backup": str(o.backup) if o.backup is not None else None,
            "unchanged": o.unchanged,
            "diff": o.diff,
        }
        return _frame([row], list(row))

    def plot(self, ax: Axes | None = None) -> list[Artist]:
        """The exported gains ``c_left`` and ``c_right`` (with its 95 % interval)."""
        ax = _axes(ax)
        g = self.gains
        bars = ax.bar(["c_left", "c_right"], [g.c_left, g.c_right])
        artists: list[Artist] = [*bars]
        if all(math.isfinite(v) for v in g.ci95):
            artists.append(ax.vlines([1.0], [g.ci95[0]], [g.ci95[1]], color="k"))
        low = min(g.c_left, g.c_right, *(v for v in g.ci95 if math.isfinite(v)))
        high = max(g.c_left, g.c_right, *(v for v in g.ci95 if math.isfinite(v)))
        pad = max(high - low, 1e-3)
        ax.set_ylim(low - pad, high + pad)
        ax.set_ylabel("encoder compensation gain")
        ax.set_title(f"{g.source_file} as {self.fmt}")
        return artists


_PAGE_DPI = 100


@dataclass(frozen=True, repr=False)
class ReportResult(_Shown):
    """The figures of :func:`calib.api.report` (built, never saved).

    Attributes:
        result: The report: ``(name, Figure)`` pages in order.
    """

    result: Report

    def _brief(self) -> dict[str, object]:
        return {"pages": [n for n, _ in self.result.pages]}

    @property
    def figures(self) -> dict[str, Figure]:
        """The pages' figures by name (``orientation``, ``gain``, ``path``, ...)."""
        return dict(self.result.pages)

    def to_frame(self) -> DataFrame:
        """One row per page: its number, name, title and number of axes."""
        rows = []
        for i, (name, fig) in enumerate(self.result.pages, 1):
            titles = [a.get_title() for a in fig.axes if a.get_title()]
            suptitle = fig.get_suptitle() if hasattr(fig, "get_suptitle") else ""
            rows.append(
                {
                    "page": i,
                    "name": name,
                    "title": suptitle or (titles[0] if titles else ""),
                    "n_axes": len(fig.axes),
                }
            )
        return _frame(rows, ["page", "name", "title", "n_axes"])

    def plot(self, ax: Axes | None = None, page: str | None = None) -> list[Artist]:
        """Draw one page (default: the first) as an image on ``ax``."""
        import matplotlib.image as mpimg  # noqa: PLC0415 - lazy matplotlib

        names = [n for n, _ in self.result.pages]
        name = names[0] if page is None else page
        _choice("page", name, names)
        buffer = io.BytesIO()
        self.figures[name].savefig(buffer, format="png", dpi=_PAGE_DPI)
        buffer.seek(0)
        ax = _axes(ax)
        image = ax.imshow(mpimg.imread(buffer, format="png"))
        ax.set_axis_off()
        ax.set_title(name)
        return [image]
