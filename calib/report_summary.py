"""The report's summary page (a table) and its JSON numbers, from the estimate it used.

The estimate shown is the one behind the calibrated path when no gain file is given: the
MRAC's for a sonar wall run, else the least-squares estimate (named ``lsq``, with its
interval, its wheelbase and its verdict). A quantity that does not apply to the log says
``n/a (no sonar readings)`` (or why else it is missing) on the page and is ``null`` in the
numbers, never NaN. Numbers are shown with at most six significant digits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from calib.estimate import Estimate
    from calib.methods import MethodResult
    from formats.robot import Robot
    from formats.run import RunLog

__all__ = ["NO_SONAR", "SummaryInputs", "fmt", "summary_numbers", "summary_rows"]

NO_SONAR = "n/a (no sonar readings)"
"""What the page says for a quantity of the sonars' MRAC on a log without sonar readings."""

_SOURCES = {"mrac": "MRAC estimate", "lsq": "least-squares estimate", "gain file": "gain file"}


def fmt(value: float | None, unit: str = "", missing: str = "n/a") -> str:
    """``value`` with at most six significant digits and its unit, or ``missing``.

    Args:
        value: The number (None or NaN: missing).
        unit: Unit appended after a space (``m``, ``s``; empty: none).
        missing: What to say when there is no finite value.
    """
    if value is None or not math.isfinite(value):
        return missing
    return f"{value:.6g} {unit}" if unit else f"{value:.6g}"


def _num(value: float | None) -> float | None:
    return value if value is not None and math.isfinite(value) else None


def _interval(ci: tuple[float, float] | None, unit: str = "") -> str:
    if ci is None or not all(math.isfinite(v) for v in ci):
        return "no 95 % interval"
    return f"95 % interval {fmt(ci[0])} .. {fmt(ci[1], unit)}"


@dataclass(frozen=True)
class SummaryInputs:
    """What the summary page shows.

    Attributes:
        run: The log.
        robot: Its robot description.
        estimate: The MRAC estimate of the log (NaN gain without sonar orientations).
        used: The estimate the report uses: ``mrac``, ``lsq`` or ``none``.
        lsq: The least-squares result when ``used`` is ``lsq``, else None.
        why_none: Why there is no estimate (``used`` is ``none``).
        calibration: ``(ratio, wheelbase (m) or None, source)`` of the calibrated path.
        contours: Final contour errors without and with adaptation (m; NaN: none).
        lateral: Final lateral errors (:func:`calib.report` ``_final_errors``).
    """

    run: RunLog
    robot: Robot
    estimate: Estimate
    used: str
    lsq: MethodResult | None
    why_none: str
    calibration: tuple[float, float | None, str]
    contours: tuple[float, float]
    lateral: dict[str, Any]

    @property
    def has_sonar(self) -> bool:
        """Whether the log holds readings of both side sonars."""
        run = self.run
        return bool(run.sonar_front.time_ns.size and run.sonar_rear.time_ns.size)

    @property
    def missing(self) -> str:
        """What a missing MRAC quantity says on the page."""
        return NO_SONAR if not self.has_sonar else "n/a (no sonar orientations)"


def _estimate_rows(s: SummaryInputs) -> list[tuple[str, str]]:
    e = s.estimate
    if s.used == "mrac":
        return [
            (
                "estimate (mrac)",
                (
                    f"the paper's MRAC replayed over the sonars: c_left = 1, c_right = "
                    f"{fmt(e.c_right)} ({_interval(e.ci95)})"
                ),
            ),
            ("verdict", "converged" if e.converged else f"NOT converged: {e.reason}"),
        ]
    if s.used == "lsq" and s.lsq is not None:
        r = s.lsq
        sensors = ", ".join(r.sensors) or "no heading source"
        rows = [
            (
                "estimate (lsq)",
                (
                    f"least-squares estimate from {sensors}: c_left = {fmt(r.c_left)}, c_right = "
                    f"{fmt(r.c_right)} ({_interval(r.ci95)})"
                ),
            )
        ]
        if r.wheelbase is not None:
            rows.append(
                (
                    "estimated wheelbase",
                    f"{fmt(r.wheelbase, 'm')} ({_interval(r.wheelbase_ci95, 'm')})",
                )
            )
        return [*rows, ("verdict", r.verdict)]
    return [("estimate", f"none: {s.why_none}"), ("verdict", "NOT converged: no estimate")]


def _mrac_rows(s: SummaryInputs) -> list[tuple[str, str]]:
    e = s.estimate
    if not s.has_sonar:
        return [("adaptation (MRAC)", NO_SONAR), ("orientations", NO_SONAR)]
    rows = []
    if s.used != "mrac":
        rows.append(("MRAC", f"gave no gain: {e.reason}"))
    return [
        *rows,
        (
            "adaptation (MRAC)",
            (
                f"{e.mrac.law.value} law, gamma {fmt(e.mrac.gamma)}, gamma_p "
                f"{fmt(e.mrac.effective_gamma_p)}, u1 {e.mrac.u1.value}"
            ),
        ),
        (
            "orientations",
            (
                f"{e.n_steps} adaptation steps, {e.n_measurements} orientations, "
                f"{e.n_discarded} discarded"
            ),
        ),
    ]


def _mm(value: float | None, missing: str) -> str:
    return missing if value is None or not math.isfinite(value) else f"{value * 1000:+.1f} mm"


def _error_rows(s: SummaryInputs) -> list[tuple[str, str]]:
    ratio, wheelbase, source = s.calibration
    if math.isfinite(ratio):
        path = f"ratio {fmt(ratio)}" + (f", wheelbase {fmt(wheelbase, 'm')}" if wheelbase else "")
        path += f" (from the {_SOURCES.get(source, source)}, {source})"
    else:
        path = "none (no ratio from this log)"
    without, with_ = s.contours
    if math.isfinite(without) or math.isfinite(with_):
        contour = f"without adaptation {_mm(without, 'n/a')}, with {_mm(with_, 'n/a')}"
    else:
        contour = s.missing
    lateral = s.lateral
    if lateral["against"]:
        finals = ", ".join(f"{k} {_mm(v, 'n/a')}" for k, v in lateral["final_m"].items())
        errors = f"against the {lateral['against']}: {finals}"
    else:
        errors = str(lateral["missing"])
    return [
        ("calibrated path", path),
        ("final contour error", contour),
        ("final lateral error", errors),
    ]


def _robot_rows(robot: Robot) -> list[tuple[str, str]]:
    drive, coupling, sonar = robot.drive, robot.cross_coupling, robot.sonar
    return [
        (
            "robot",
            (
                f"wheelbase {fmt(robot.wheelbase, 'm')}, wheel diameter "
                f"{fmt(robot.wheel_diameter, 'm')}, {robot.encoder_counts_per_rev} counts/rev, "
                f"T = {fmt(robot.control_period, 's')}"
            ),
        ),
        (
            "drive, coupling",
            (
                f"ka {fmt(drive.ka)}, kb {fmt(drive.kb)}; cross-coupling kp {fmt(coupling.kp)}, "
                f"ki {fmt(coupling.ki)} ({coupling.coupled_on})"
            ),
        ),
        (
            "sonar",
            (
                f"wall {sonar.wall_side}, separation {fmt(sonar.separation, 'm')}, filter "
                f"{fmt(sonar.filter_threshold, 'm')} / {sonar.filter_min_readings} of "
                f"{sonar.readings_per_measurement}"
            ),
        ),
    ]


def summary_rows(s: SummaryInputs) -> list[tuple[str, str]]:
    """The summary page's ``(quantity, value)`` rows (numbers to six significant digits)."""
    return [
        ("log", str(s.run.metadata.source)),
        (
            "duration, distance",
            f"{fmt(s.run.duration, 's')}, {fmt(s.estimate.distance_m, 'm')}",
        ),
        *_estimate_rows(s),
        *_mrac_rows(s),
        *_error_rows(s),
        *_robot_rows(s.robot),
    ]


def _estimate_numbers(s: SummaryInputs) -> dict[str, Any]:
    e, r = s.estimate, s.lsq
    if s.used == "mrac":
        return {
            "method": "mrac",
            "c_left": e.c_left,
            "c_right": _num(e.c_right),
            "ci95": [_num(e.ci95[0]), _num(e.ci95[1])],
            "wheelbase": None,
            "wheelbase_ci95": None,
            "sensors": ["sonar"],
            "converged": e.converged,
            "reason": e.reason,
        }
    if s.used == "lsq" and r is not None:
        wci = r.wheelbase_ci95
        return {
            "method": "lsq",
            "c_left": r.c_left,
            "c_right": _num(r.c_right),
            "ci95": [_num(r.ci95[0]), _num(r.ci95[1])],
            "wheelbase": _num(r.wheelbase),
            "wheelbase_ci95": [_num(wci[0]), _num(wci[1])] if wci is not None else None,
            "sensors": list(r.sensors),
            "converged": r.converged,
            "reason": r.reason,
        }
    return {"method": None, "converged": False, "reason": s.why_none}


def summary_numbers(s: SummaryInputs, pages: list[str]) -> dict[str, Any]:
    """JSON-ready numbers of the summary page (NaN become null).

    ``estimate`` is the estimate the report used (``method`` ``mrac``, ``lsq`` or null);
    ``mrac`` is the MRAC's own (null for a log without sonar readings).
    """
    e = s.estimate
    ratio, wheelbase, source = s.calibration
    without, with_ = s.contours
    return {
        "source": s.run.metadata.source,
        "duration_s": _num(s.run.duration),
        "distance_m": _num(e.distance_m),
        "estimate": _estimate_numbers(s),
        "mrac": (
            {
                "c_right": _num(e.c_right),
                "ci95": [_num(e.ci95[0]), _num(e.ci95[1])],
                "converged": e.converged,
                "reason": e.reason,
            }
            if s.has_sonar
            else None
        ),
        "calibration": {"ratio": _num(ratio), "wheelbase": _num(wheelbase), "source": source},
        "final_contour_m": {"without": _num(without), "with": _num(with_)},
        "lateral_error": s.lateral,
        "pages": pages,
    }
