"""Entry point of the ``calib`` command: the typer app, one module per command."""

from __future__ import annotations

import sys
from typing import Annotated, Any

import typer
from typer.core import TyperGroup

from calib.cli import batch as batch_cmd
from calib.cli import compare as compare_cmd
from calib.cli import drift as drift_cmd
from calib.cli import estimate as estimate_cmd
from calib.cli import export as export_cmd
from calib.cli import history as history_cmd
from calib.cli import inspect as inspect_cmd
from calib.cli import plan as plan_cmd
from calib.cli import replay as replay_cmd
from calib.cli import report as report_cmd
from calib.cli import simulate as simulate_cmd
from calib.cli import validate as validate_cmd
from calib.errors import ExitCode

__all__ = ["app", "main", "tool_version"]


class OneLineErrors(TyperGroup):
    """Usage errors as one ``calib: error: ...`` line on stderr (exit 2), not a box.

    typer's click is private in recent versions, so its exceptions are recognised by what
    they offer (``format_message`` and ``exit_code``), not by class.
    """

    def main(self, *args: Any, **kwargs: Any) -> Any:
        kwargs["standalone_mode"] = False
        try:
            code = super().main(*args, **kwargs)
        except typer.Abort:
            sys.stderr.write("calib: aborted\n")
            sys.exit(1)
        except Exception as err:  # noqa: BLE001 - the one boundary that maps every error
            if not (hasattr(err, "format_message") and hasattr(err, "exit_code")):
                # A bug, not a bad input: still one line, never a traceback.
                detail = " ".join(str(err).split()) or "no message"
                sys.stderr.write(
                    f"calib: internal error: {type(err).__name__}: {detail} (please report "
                    "it with the command and the log)\n"
                )
                sys.exit(int(ExitCode.INTERNAL))
            ctx = getattr(err, "ctx", None)
            if type(err).__name__ == "NoArgsIsHelpError" and ctx is not None:
                sys.stdout.write(ctx.get_help() + "\n")
                sys.exit(0)
            where = ctx.command_path if ctx is not None else "calib"
            message = " ".join(str(err.format_message()).split())
            sys.stderr.write(f"calib: error: {message} (see '{where} --help')\n")
            sys.exit(int(err.exit_code))
        sys.exit(code if isinstance(code, int) else 0)


app = typer.Typer(
    name="calib",
    cls=OneLineErrors,
    help="Encoder compensation gains for differential-drive robots (cross-coupling + MRAC).",
    no_args_is_help=True,
    add_completion=True,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def tool_version() -> str:
    """The installed diffdrive-calib's version (``unknown`` when it is not installed)."""
    from importlib.metadata import PackageNotFoundError, version  # noqa: PLC0415 - --version only

    try:
        return version("diffdrive-calib")
    except PackageNotFoundError:
        return "unknown"


def _print_version(value: bool) -> None:
    if value:
        typer.echo(f"calib {tool_version()}")
        raise typer.Exit(int(ExitCode.OK))


@app.callback()
def _root(
    show_version: Annotated[
        bool,
        typer.Option(
            "--version",
            help="Print 'calib VERSION' and exit.",
            callback=_print_version,
            is_eager=True,
        ),
    ] = False,
) -> None:
    """Estimate, replay and export encoder compensation gains; simulate calibration runs."""
    del show_version


app.command("batch")(batch_cmd.batch)
app.command("compare")(compare_cmd.compare)
app.command("drift")(drift_cmd.drift)
app.command("estimate")(estimate_cmd.estimate)
app.command("export")(export_cmd.export)
app.command("history")(history_cmd.history)
app.command("inspect")(inspect_cmd.inspect)
app.command("plan")(plan_cmd.plan)
app.command("replay")(replay_cmd.replay)
app.command("report")(report_cmd.report)
app.command("simulate")(simulate_cmd.simulate)
app.command("validate")(validate_cmd.validate)


def main() -> None:
    """Run the ``calib`` command line."""
    app(prog_name="calib")
