"""The algorithm packages import no I/O library: layers import one way."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "fencesctl"
ALGORITHMS = ["core", "sensors", "fusion", "extraction", "metrics", "simulation", "functions", "coarsening"]
IO_LIBRARIES = {"mcap", "mcap_ros2", "rosbags", "pyarrow", "typer", "rich", "foxglove"}
HIGHER = {"core": {"io", "pipeline", "cli", "sensors", "fusion", "extraction", "metrics", "simulation", "render"}}


def imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


@pytest.mark.parametrize("package", ALGORITHMS)
def test_no_io_imports_in_source(package: str) -> None:
    for path in sorted((PACKAGE / package).rglob("*.py")):
        for name in imported_modules(path):
            top = name.split(".")[0]
            assert top not in IO_LIBRARIES, f"{path.relative_to(PACKAGE.parent)} imports {name}"
            parts = name.split(".")
            if parts[0] == "fencesctl" and len(parts) > 1:
                assert parts[1] not in {"io", "pipeline", "cli"}, f"{path} imports {name} (layer above)"
                assert parts[1] not in HIGHER.get(package, set()), f"{path} imports {name} (core imports only core)"


def test_algorithms_load_without_io_libraries() -> None:
    # Import every algorithm package in a fresh interpreter and check no I/O library got loaded.
    code = (
        "import importlib, pkgutil, sys\n"
        "import fencesctl\n"
        f"for pkg in {ALGORITHMS!r}:\n"
        "    m = importlib.import_module('fencesctl.' + pkg)\n"
        "    for info in pkgutil.walk_packages(m.__path__, m.__name__ + '.'):\n"
        "        importlib.import_module(info.name)\n"
        f"bad = sorted(n for n in sys.modules if n.split('.')[0] in {sorted(IO_LIBRARIES)!r})\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"I/O libraries loaded by algorithm packages: {out.stdout.strip()}"
