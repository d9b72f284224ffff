"""``calib compare LOG``: a table of controller variants on the recorded disturbance."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from calib.cli.common import (
    GammaOpt,
    LogArg,
    NoChecks,
    Quiet,
    Strict,
    VariantOpt,
    Verbose,
    echo_json,
    log_command,
    save_figure,
    variants_from,
)
from calib.cli.robot_options import resolve_for, with_robot_options

if TYPE_CHECKING:
    from calib.robot_config import RobotOptions

__all__ = ["compare"]

DEFAULT_VARIANTS = ("cross-coupling:adapt=off", "robot-file")


@with_robot_options
def compare(
    log: LogArg,
    robot: RobotOptions,
    variant: VariantOpt = None,
    gamma: GammaOpt = None,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print JSON Lines (kind 'variant', then 'inner_loop').")
    ] = False,
    as_csv: Annotated[bool, typer.Option("--csv", help="Print CSV.")] = False,
    plot: Annotated[
        Path | None, typer.Option(help="Write gain and orientation plots to this PNG.")
    ] = None,
    inner_loop: Annotated[
        bool,
        typer.Option(help="Also identify the drives and compare conventional vs cross-coupling."),
    ] = False,
    no_checks: NoChecks = False,
    strict: Strict = False,
    quiet: Quiet = False,
    verbose: Verbose = False,
) -> None:
    """Compare adaptation variants (default: cross-coupling alone vs the robot file's law)."""
    if inner_loop and as_csv:
        raise typer.BadParameter("--inner-loop output is not tabular; use --json or the table")
    from calib.comparing import (  # noqa: PLC0415 - lazy
        compare_variants,
        inner_loop_comparison,
        inner_loop_document,
        inner_loop_note,
    )
    from calib.loading import load_run  # noqa: PLC0415 - lazy

    variants = variants_from(variant, gamma, DEFAULT_VARIANTS)
    with log_command(log, quiet, verbose, "compare") as progress:
        resolved = resolve_for(log, robot)
        description = resolved.robot
        run = load_run(log, description, progress, checks=not no_checks, strict=strict)
        replays, rows = compare_variants(run, description, variants, sonar_only=True)
        if plot is not None:
            from calib.plots import comparison_figure  # noqa: PLC0415 - lazy matplotlib

            save_figure(comparison_figure(replays), plot)
        inner = inner_loop_comparison(run, description) if inner_loop else None
    table = [r.as_dict() for r in rows]
    source = {"geometry_source": resolved.geometry_source}
    if as_json:
        for row in table:
            echo_json(row | source, kind="variant")
    elif as_csv:
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=list(table[0]))
        writer.writeheader()
        writer.writerows(table)
        typer.echo(buffer.getvalue(), nl=False)
    else:
        _print_table(rows)
    if inner is not None:
        fit, runs = inner
        if as_json:
            echo_json(inner_loop_document(fit, runs) | source, kind="inner_loop")
        else:
            for side, w in (("left", fit.left), ("right", fit.right)):
                typer.echo(
                    f"{side} drive: kb={w.kb:.4f} rad/s per unit, tau={w.tau:.4f} s, "
                    f"friction={w.friction:.4f}, fit RMS {w.rms_counts:.2f} counts, "
                    f"R^2 {w.r_squared:.3f}"
                )
            for r in runs:
                typer.echo(
                    f"{r.controller} on the identified plant: drift {r.drift_rad_per_m:.2e} "
                    f"rad/m, final heading {r.final_heading_rad:.4f} rad, final contour "
                    f"{r.final_contour_m * 1000:.1f} mm; with the recorded residual "
                    f"disturbance: final heading {r.residual_heading_rad:.4f} rad, contour "
                    f"{r.residual_contour_m * 1000:.1f} mm"
                )
            note = inner_loop_note(fit, runs)
            if note is not None:
                typer.echo(f"note: {note}")


def _not_settled(share: float) -> str:
    """``not settled``, with the share of an initial error still carried at the end."""
    return f"not settled ({share * 100:.0f} % left)" if math.isfinite(share) else "not settled"


def _print_table(rows: list) -> None:  # type: ignore[type-arg]
    from rich.console import Console  # noqa: PLC0415
    from rich.table import Table  # noqa: PLC0415

    table = Table(title="variants on the recorded disturbance")
    for name in (
        "variant",
        "c_right [95 %]",
        "settle m / s",
        "RMS orient. deg",
        "final contour mm",
        "jitter",
    ):
        table.add_column(name)
    for r in rows:
        table.add_row(
            f"{r.name} ({'off' if r.adapt == 'off' else r.law})",
            f"{r.c_right:.6f} [{r.ci95_low:.6f}, {r.ci95_high:.6f}]",
            (
                _not_settled(r.final_share)
                if math.isnan(r.settle_distance_m)
                else f"{r.settle_distance_m:.2f} / {r.settle_time_s:.1f}"
            ),
            f"{r.rms_orientation_rad * 57.29577951308232:.3f}",
            f"{r.final_contour_m * 1000:.1f}",
            "-" if math.isnan(r.jitter) else f"{r.jitter:.2e}",
        )
    Console(width=120).print(table)
