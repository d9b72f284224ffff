"""``calib replay LOG``: controller variants replayed on the recorded disturbance."""

from __future__ import annotations

import json
from typing import Annotated

import typer

from calib.cli.common import (
    GammaOpt,
    HeadingOpt,
    LogArg,
    NoChecks,
    Quiet,
    RobotOpt,
    Strict,
    Verbose,
    log_command,
)
from calib.loading import load_run
from calib.replaying import replay_variants
from calib.robot_config import resolve_robot
from calib.variants import Variant, grid, parse_variant

__all__ = ["replay"]


def replay(
    log: LogArg,
    robot: RobotOpt = None,
    heading: HeadingOpt = None,
    variant: Annotated[
        list[str] | None,
        typer.Option(
            help="NAME:key=value,... (law, gamma, gamma_p, u1, threshold, readings, "
            "min_readings, every); repeatable."
        ),
    ] = None,
    gamma: GammaOpt = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON lines.")] = False,
    no_checks: NoChecks = False,
    strict: Strict = False,
    quiet: Quiet = False,
    verbose: Verbose = False,
) -> None:
    """Replay adaptation variants over one recorded run (no gain file is written)."""
    with log_command(log, quiet, verbose, "replay") as progress:
        variants: list[Variant] = [parse_variant(s) for s in variant or []]
        if gamma is not None:
            variants += grid("gamma", gamma)
        if not variants:
            variants = [Variant("robot")]
        description, _ = resolve_robot(log, robot, heading=heading)
        results = replay_variants(
            load_run(log, description, progress, checks=not no_checks, strict=strict),
            description,
            variants,
        )
    for r in results:
        s = r.summary()
        if as_json:
            typer.echo(json.dumps(s))
            continue
        ci = s["ci95"] if isinstance(s["ci95"], list) else [None, None]
        verdict = "converged" if s["converged"] else f"not converged: {s['reason']}"
        typer.echo(
            f"{s['name']}: {s['law']} gamma={s['gamma']:g} gamma_p={s['gamma_p']:g} "
            f"u1={s['u1']}  final gain {r.final_gain:.6f}  converged gain "
            f"{s['c_right'] or float('nan'):.6f} [{ci[0] or float('nan'):.6f}, "
            f"{ci[1] or float('nan'):.6f}]  {verdict}"
        )
