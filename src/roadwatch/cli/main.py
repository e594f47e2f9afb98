"""The ``roadwatch`` entry point: registers the commands and turns bad input into exit code 2."""

from __future__ import annotations

import sys

import typer

from roadwatch.cli.common import EXIT_BAD_INPUT, err_console
from roadwatch.cli.convert import convert
from roadwatch.cli.info import info
from roadwatch.errors import InputError

app = typer.Typer(
    name="roadwatch",
    help="Detect accidents and incidents on highways from roadside sensor trajectories.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
app.command()(convert)
app.command()(info)


def main(argv: list[str] | None = None) -> None:
    """Run the CLI; bad input prints one line to stderr and exits with code 2."""
    try:
        app(args=argv, standalone_mode=True)
    except InputError as err:
        err_console.print(f"error: {err}", markup=False)
        sys.exit(EXIT_BAD_INPUT)
