"""The ``fencesctl`` Typer application: global options and lazy command registration.

Start-up is kept short (``fencesctl --version`` and ``--help`` import neither numpy nor any
log library): each command lives in its own module, listed in :data:`COMMANDS` with its
one-line help, and the module is imported only when its command runs (or is asked for its
own ``--help`` or completions). Importing the module adds the command to :data:`app`; a test
checks that each one-line help below is the command's own.
"""

from __future__ import annotations

import importlib
from typing import Any, NamedTuple

import typer
from typer.core import TyperCommand, TyperGroup

from fencesctl import __version__


class LazyCommand(NamedTuple):
    """Where a command lives and what ``fencesctl --help`` says about it before it is imported."""

    module: str
    help: str


COMMANDS: dict[str, LazyCommand] = {
    "info": LazyCommand(
        "fencesctl.cli.info",
        "Show a log's format, topics, time span, TF frames and the pose source fencesctl would use.",
    ),
    "convert": LazyCommand(
        "fencesctl.cli.convert", "Convert every LiDAR and ultrasonic reading of LOG into sensor Fences (paper Fig. 3)."
    ),
    "fuse": LazyCommand(
        "fencesctl.cli.fuse", "Fuse sensor Fences into a tiled Bayesian occupancy grid (log-odds, paper section V)."
    ),
    "extract": LazyCommand(
        "fencesctl.cli.extract", "Extract fused Fences from a grid (paper Fig. 10) and draw them over it like Fig. 9."
    ),
    "run": LazyCommand(
        "fencesctl.cli.run", "Run the whole chain on LOG in one streaming pass: sensors -> Fences -> grid -> Fences."
    ),
    "metrics": LazyCommand(
        "fencesctl.cli.metrics", "Score fused Fences against ground truth, their grid, or the log's own returns."
    ),
    "simulate": LazyCommand(
        "fencesctl.cli.simulate", "Simulate a drive through a scenario and write the log with its ground truth."
    ),
    "pipeline": LazyCommand(
        "fencesctl.cli.pipeline_cmd",
        "Inspect and check pipeline configs (YAML); 'pipeline list' shows the ready-made ones fencesctl ships.",
    ),
    "render": LazyCommand(
        "fencesctl.cli.render", "Draw readings the way the paper's figures 6-8 do, to check the sensor models by eye."
    ),
    "batch": LazyCommand(
        "fencesctl.cli.batch",
        "Run the whole pipeline on every log and write one report: for CI and for fleets of drives.",
    ),
    "coarsen": LazyCommand(
        "fencesctl.cli.coarsen",
        "Coarsen Fences to a tolerance or a byte budget, trading accuracy for size in the safe direction.",
    ),
    "functions": LazyCommand(
        "fencesctl.cli.functions",
        "Driver-assistance functions that read Fences only (never the grid): a parking-space finder and a "
        "driving corridor. They run on the fused sets of an output folder, or (parking --sensor-only) straight "
        "on its sensor sets.",
    ),
}
"""Every command: name -> module and one-line help (the module registers the command on :data:`app`)."""


class _LazyGroup(TyperGroup):
    """A Typer group that imports a command's module only when the command is used."""

    def list_commands(self, ctx: Any) -> list[str]:
        loaded = super().list_commands(ctx)
        return [*loaded, *(name for name in COMMANDS if name not in loaded)]

    def get_command(self, ctx: Any, cmd_name: str) -> Any:
        command = super().get_command(ctx, cmd_name)
        if command is None and cmd_name in COMMANDS:  # a listing (help): the one-line help is enough
            return TyperCommand(cmd_name, help=COMMANDS[cmd_name].help, short_help=COMMANDS[cmd_name].help)
        return command

    def resolve_command(self, ctx: Any, args: list[str]) -> Any:
        if args and args[0] in COMMANDS and args[0] not in self.commands:
            self.commands[args[0]] = load_command(args[0])
        return super().resolve_command(ctx, args)


def load_command(name: str) -> Any:
    """Import the module of command ``name`` and return its Click command."""
    importlib.import_module(COMMANDS[name].module)
    group = typer.main.get_command(app)
    assert isinstance(group, TyperGroup)
    return group.commands[name]


app = typer.Typer(
    cls=_LazyGroup,
    no_args_is_help=True,
    help=(
        "Turn recorded vehicle and robot logs (MCAP, ROS 1 .bag, ROS 2 bag folders) into Fences: "
        "free-space polygons and obstacle polylines whose vertices carry position, sigma, label and existence.\n\n"
        "Exit codes: 0 success, 1 bad input or config or a refused output path, 2 bad command line, "
        "3 a --fail-if threshold violated, 4 nothing usable in the log (nothing written), "
        "130 Ctrl-C, 143 SIGTERM."
    ),
    rich_markup_mode="rich",
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"fencesctl {__version__}")
        raise typer.Exit


@app.callback()
def _main(
    debug: bool = typer.Option(False, "--debug", help="Show tracebacks instead of one-line errors."),
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version."),
) -> None:
    from fencesctl.cli.common import State

    State.debug = debug


def main() -> None:
    """Console entry point."""
    app(prog_name="fencesctl")
