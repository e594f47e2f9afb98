"""The ``roadwatch`` entry point: registers the commands and turns bad input into exit code 2."""

from __future__ import annotations

import typer
from typer.core import TyperGroup

from roadwatch.cli.batch import batch
from roadwatch.cli.common import EXIT_BAD_INPUT, err_console
from roadwatch.cli.convert import convert
from roadwatch.cli.dataset import dataset_app
from roadwatch.cli.demo import demo
from roadwatch.cli.detect import detect
from roadwatch.cli.evaluate import evaluate
from roadwatch.cli.info import info
from roadwatch.cli.simulate import simulate
from roadwatch.cli.suite import suite
from roadwatch.cli.train import train
from roadwatch.errors import InputError


class _Commands(TyperGroup):
    """Runs a command; bad input becomes one line on stderr and exit code 2, never a traceback."""

    def invoke(self, ctx: typer.Context) -> object:
        try:
            return super().invoke(ctx)
        except InputError as err:
            err_console.print(f"error: {err}", markup=False)
            raise typer.Exit(EXIT_BAD_INPUT) from None


app = typer.Typer(
    name="roadwatch",
    cls=_Commands,
    help="Detect accidents and incidents on highways from roadside sensor trajectories.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
app.command()(batch)
app.command()(convert)
app.command()(demo)
app.command()(detect)
app.command()(info)
app.command()(evaluate)
app.command()(simulate)
app.command()(suite)
app.command()(train)
app.add_typer(dataset_app, name="dataset")


def main() -> None:
    """Console-script entry point."""
    app()
