"""``fencesctl pipeline show|validate``: the effective configuration and config checks."""

from __future__ import annotations

from pathlib import Path

import typer

from fencesctl.cli.app import app
from fencesctl.cli.common import handle_errors, print_json
from fencesctl.core.errors import PipelineConfigError

pipeline_app = typer.Typer(
    no_args_is_help=True,
    help="Inspect and check pipeline configs (YAML); 'pipeline list' shows the ready-made ones fencesctl ships.",
)
app.add_typer(pipeline_app, name="pipeline")


def _resolve(file: Path | None) -> Path | None:
    """A bare name such as ``street`` means ``pipelines/street.yaml``."""
    if file is None or file.exists() or file.suffix:
        return file
    from fencesctl.pipeline.config import PIPELINES_DIR

    candidate = PIPELINES_DIR / f"{file}.yaml"
    return candidate if candidate.exists() else file


@pipeline_app.command("show")
def show(
    file: Path | None = typer.Argument(
        None, help="Pipeline YAML, or a shipped name (fencesctl pipeline list); default: built-in defaults."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print JSON instead of YAML."),
) -> None:
    """Print the effective configuration, every default filled in."""
    with handle_errors("pipeline show"):
        from fencesctl.pipeline.config import dump_config, load_config

        config = load_config(_resolve(file))
        if json_out:
            print_json(config.to_dict())
        else:
            typer.echo(dump_config(config), nl=False)


@pipeline_app.command("validate")
def validate(
    file: Path = typer.Argument(..., help="Pipeline YAML to check."),
    json_out: bool = typer.Option(False, "--json", help="Print {'valid': true, 'file': ...} for scripts."),
) -> None:
    """Check a pipeline file: unknown keys and bad values are reported with their key path (exit 1)."""
    with handle_errors("pipeline validate"):
        from fencesctl.pipeline.config import load_config

        path = _resolve(file)
        load_config(path)
        if json_out:
            print_json({"valid": True, "file": str(path)})
        else:
            typer.echo(f"{path}: valid")


@pipeline_app.command("list")
def list_pipelines() -> None:
    """List the ready-made pipeline configs shipped with fencesctl (use them by name: --pipeline street)."""
    with handle_errors("pipeline list"):
        from fencesctl.pipeline.config import PIPELINES_DIR

        shipped = sorted(PIPELINES_DIR.glob("*.yaml"))
        if not shipped:  # a broken install: say so instead of printing nothing
            msg = f"no pipeline files in {PIPELINES_DIR}"
            raise PipelineConfigError(msg)
        for path in shipped:
            first = next((ln for ln in path.read_text(encoding="utf-8").splitlines() if ln.startswith("#")), "#")
            typer.echo(f"{path.stem:16s} {first.lstrip('# ').strip()}")
