"""The ``fencesctl`` Typer application: global options and command registration."""

from __future__ import annotations

import typer

from fencesctl import __version__
from fencesctl.cli.common import State

app = typer.Typer(
    no_args_is_help=True,
    add_completion=False,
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
    State.debug = debug


def _register() -> None:
    # Each command lives in its own module; importing it adds it to ``app``.
    import importlib

    for name in ("info", "convert", "fuse", "extract", "run", "metrics", "simulate", "pipeline_cmd", "render"):
        try:
            importlib.import_module(f"fencesctl.cli.{name}")
        except ModuleNotFoundError as err:
            if err.name != f"fencesctl.cli.{name}":
                raise


_register()


def main() -> None:
    """Console entry point."""
    app()
