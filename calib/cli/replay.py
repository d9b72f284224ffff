"""``calib replay LOG``: controller variants replayed on the recorded disturbance."""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated

import typer

from calib.cli.common import (
    GammaOpt,
    LogArg,
    NoChecks,
    Quiet,
    Strict,
    Verbose,
    echo_json,
    log_command,
    variants_from,
)
from calib.cli.robot_options import resolve_for, with_robot_options

if TYPE_CHECKING:
    from calib.robot_config import RobotOptions

__all__ = ["replay"]


@with_robot_options
def replay(
    log: LogArg,
    robot: RobotOptions,
    variant: Annotated[
        list[str] | None,
        typer.Option(
            help="NAME:key=value,... (law, gamma, gamma_p, u1, threshold, readings, "
            "min_readings, every); repeatable."
        ),
    ] = None,
    gamma: GammaOpt = None,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print JSON Lines, one 'variant' line per variant.")
    ] = False,
    no_checks: NoChecks = False,
    strict: Strict = False,
    quiet: Quiet = False,
    verbose: Verbose = False,
) -> None:
    """Replay adaptation variants over one recorded run (no gain file is written)."""
    from calib.loading import load_run  # noqa: PLC0415 - lazy
    from calib.replaying import replay_variants  # noqa: PLC0415 - lazy

    variants = variants_from(variant, gamma, ("robot",))
    with log_command(log, quiet, verbose, "replay") as progress:
        resolved = resolve_for(log, robot)
        description = resolved.robot
        results = replay_variants(
            load_run(log, description, progress, checks=not no_checks, strict=strict),
            description,
            variants,
            sonar_only=True,
        )
    for r in results:
        s = r.summary()
        if as_json:
            echo_json(s | {"geometry_source": resolved.geometry_source}, kind="variant")
            continue
        ci = s["ci95"] if isinstance(s["ci95"], list) else [None, None]
        verdict = "converged" if s["converged"] else f"not converged: {s['reason']}"
        typer.echo(
            f"{s['name']}: {s['law']} gamma={s['gamma']:g} gamma_p={s['gamma_p']:g} "
            f"u1={s['u1']}  final gain {r.final_gain:.6f}  converged gain "
            f"{s['c_right'] or float('nan'):.6f} [{ci[0] or float('nan'):.6f}, "
            f"{ci[1] or float('nan'):.6f}]  {verdict}"
        )
