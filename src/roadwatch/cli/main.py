"""The ``roadwatch`` entry point: registers the commands and turns bad input into exit code 2.

Commands are imported lazily: ``roadwatch --help`` and each command load only what that command
needs (numba, the simulator, the service, ... are not imported for ``--help``). A command is one
row of :data:`COMMANDS`: its name, the module that holds it, the attribute (a command function or
a ``typer.Typer`` group) and the one-line help shown in the command list.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import TYPE_CHECKING

import typer
from typer.core import TyperGroup

if TYPE_CHECKING:  # typer's own click (typer._click); the click package is not imported
    from typer._click import Command, Context, HelpFormatter

from roadwatch.cli.extras import missing_extra_message
from roadwatch.errors import InputError

#: Exit code for bad usage or bad input (contract section 4).
EXIT_BAD_INPUT = 2


@dataclass(frozen=True)
class CommandSpec:
    """Where a command lives and what ``roadwatch --help`` says of it."""

    module: str
    attr: str
    help: str


#: Every command, in the order ``--help`` lists them.
COMMANDS: dict[str, CommandSpec] = {
    "detect": CommandSpec("roadwatch.cli.detect", "detect", "Detect incidents in one recording."),
    "info": CommandSpec(
        "roadwatch.cli.info", "info", "Frames, rate, classes and lanes of a recording."
    ),
    "convert": CommandSpec(
        "roadwatch.cli.convert", "convert", "Convert between recording formats."
    ),
    "map": CommandSpec("roadwatch.cli.map", "map_command", "Convert an HD map to a lane map."),
    "evaluate": CommandSpec(
        "roadwatch.cli.evaluate", "evaluate", "Score events against ground truth."
    ),
    "traffic": CommandSpec(
        "roadwatch.cli.traffic", "traffic", "Traffic statistics at virtual detectors."
    ),
    "stats": CommandSpec(
        "roadwatch.cli.stats", "stats", "Traffic statistics and conflicts (TTC, PET, DRAC)."
    ),
    "report": CommandSpec(
        "roadwatch.cli.report", "report", "HTML report with figures (extra 'report')."
    ),
    "batch": CommandSpec("roadwatch.cli.batch", "batch", "Detect in many recordings (field run)."),
    "simulate": CommandSpec("roadwatch.cli.simulate", "simulate", "Simulate a scenario with SUMO."),
    "suite": CommandSpec("roadwatch.cli.suite", "suite", "Run the accuracy suite."),
    "demo": CommandSpec("roadwatch.cli.demo", "demo", "Detect in the bundled example."),
    "dataset": CommandSpec(
        "roadwatch.cli.dataset", "dataset_app", "Image datasets for the verifier."
    ),
    "train": CommandSpec(
        "roadwatch.cli.train", "train", "Train the image verifier (extra 'train')."
    ),
    "serve": CommandSpec(
        "roadwatch.cli.serve", "serve", "Run the live incident service (extra 'serve')."
    ),
}


def _load(name: str, spec: CommandSpec) -> Command:
    obj = getattr(importlib.import_module(spec.module), spec.attr)
    if isinstance(obj, typer.Typer):
        group = typer.main.get_group(obj)
        group.name = name
        return group
    single = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
    single.command(name=name)(obj)
    return typer.main.get_command(single)


class _Commands(TyperGroup):
    """Loads commands on demand; bad input becomes one line on stderr and exit 2, no traceback."""

    def list_commands(self, ctx: Context) -> list[str]:
        return list(COMMANDS)

    def get_command(self, ctx: Context, cmd_name: str) -> Command | None:
        spec = COMMANDS.get(cmd_name)
        return None if spec is None else _load(cmd_name, spec)

    def format_commands(self, ctx: Context, formatter: HelpFormatter) -> None:
        with formatter.section("Commands"):
            formatter.write_dl([(name, spec.help) for name, spec in COMMANDS.items()])

    def invoke(self, ctx: Context) -> object:
        try:
            return super().invoke(ctx)
        except InputError as err:
            typer.echo(f"error: {err}", err=True)
            raise typer.Exit(EXIT_BAD_INPUT) from None
        except ModuleNotFoundError as err:  # an optional extra this command needs is missing
            what = f"roadwatch {ctx.invoked_subcommand or ''}".strip()
            line = missing_extra_message(err.name or "", what)
            if line is None:
                raise
            typer.echo(f"error: {line}", err=True)
            raise typer.Exit(EXIT_BAD_INPUT) from None


app = typer.Typer(
    name="roadwatch",
    cls=_Commands,
    help="Detect accidents and incidents on highways from roadside sensor trajectories.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


@app.callback()
def _root() -> None:
    """Detect accidents and incidents on highways from roadside sensor trajectories."""


def main() -> None:
    """Console-script entry point."""
    app()
