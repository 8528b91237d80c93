"""The CLI's start-up: lazy commands, ``python -m fencesctl``, completion, light ``--version`` / ``--help``."""

from __future__ import annotations

import subprocess
import sys

import pytest
from typer.testing import CliRunner

from fencesctl import __version__
from fencesctl.cli.app import COMMANDS, app, load_command

HEAVY = ("numpy", "pyarrow", "rosbags", "mcap", "shapely", "cv2", "scipy", "fencesctl.pipeline", "fencesctl.io")


def _imported_after(args: list[str]) -> tuple[str, list[str]]:
    code = (
        "import sys\n"
        "from fencesctl.cli.app import main\n"
        f"sys.argv = ['fencesctl', *{args!r}]\n"
        "try:\n    main()\nexcept SystemExit:\n    pass\n"
        f"print('HEAVY', sorted(m for m in {HEAVY!r} if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    text, _, heavy = out.rpartition("HEAVY ")
    return text, eval(heavy)  # a printed list of str


@pytest.mark.parametrize("args", [["--version"], ["--help"]])
def test_version_and_help_import_no_heavy_module(args: list[str]) -> None:
    text, heavy = _imported_after(args)
    assert heavy == []
    assert (f"fencesctl {__version__}" in text) if args == ["--version"] else all(name in text for name in COMMANDS)


@pytest.mark.parametrize(
    "command",
    [
        ["run"],
        ["convert"],
        ["fuse"],
        ["extract"],
        ["info"],
        ["metrics"],
        ["metrics", "hits"],
        ["pipeline"],
        ["render"],
        ["simulate"],
        ["functions"],
        ["functions", "parking"],
        ["coarsen"],
    ],
)
def test_a_commands_help_imports_no_heavy_module(command: list[str]) -> None:
    # batch still imports the metrics for --help: its --metric help lists them from the registry
    text, heavy = _imported_after([*command, "--help"])
    assert heavy == []
    assert "Usage" in text


def test_simulate_help_names_the_simulators_scenarios_and_sensors() -> None:
    from fencesctl.cli.simulate import SCENARIO_NAMES, SENSOR_KINDS
    from fencesctl.pipeline.simulate import SENSOR_KINDS as SIMULATED
    from fencesctl.simulation.scenarios import SCENARIOS

    assert tuple(sorted(SCENARIOS)) == SCENARIO_NAMES
    assert SENSOR_KINDS == SIMULATED


def test_listed_help_is_each_commands_own() -> None:
    for name, lazy in COMMANDS.items():
        command = load_command(name)
        assert (command.help or "").strip().splitlines()[0] == lazy.help, name


def test_every_command_runs_its_help() -> None:
    runner = CliRunner()
    for name in COMMANDS:
        res = runner.invoke(app, [name, "--help"])
        assert res.exit_code == 0, (name, res.output)
        assert "Usage" in res.output
    res = runner.invoke(app, ["nosuch"])
    assert res.exit_code == 2


def test_python_dash_m_and_completion() -> None:
    res = subprocess.run([sys.executable, "-m", "fencesctl", "--version"], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == f"fencesctl {__version__}"
    res = subprocess.run([sys.executable, "-m", "fencesctl", "--help"], capture_output=True, text=True, check=True)
    assert "--install-completion" in res.stdout
