#!/usr/bin/env python3
"""Developer entry point that needs nothing but python3.

    python3 dev.py demo   # create .venv, install fencesctl, run the main job on a sample log
    python3 dev.py test   # create .venv, install fencesctl[dev], run ruff, mypy --strict, pytest

The virtual environment lives in ``.venv`` (override with FENCESCTL_VENV) and is reused when
``pyproject.toml`` has not changed since it was made.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = Path(os.environ.get("FENCESCTL_VENV", ROOT / ".venv"))
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
DEMO_LOG = ROOT / "sample_logs" / "street.mcap"
DEMO_OUT = ROOT / "out" / "demo"


def run(*args: str | Path) -> None:
    print("+", " ".join(str(a) for a in args), flush=True)
    result = subprocess.run([str(a) for a in args], cwd=ROOT, check=False)
    if result.returncode != 0:
        sys.exit(result.returncode)


def ensure_venv(extras: str) -> None:
    stamp = VENV / f".fencesctl-{extras or 'base'}"
    digest = hashlib.sha256((ROOT / "pyproject.toml").read_bytes()).hexdigest()
    if stamp.exists() and stamp.read_text() == digest:
        return
    if not (BIN / "python").exists():
        print(f"+ creating virtual environment {VENV}", flush=True)
        venv.create(VENV, with_pip=True)
    run(BIN / "python", "-m", "pip", "install", "--quiet", "--upgrade", "pip")
    target = f".[{extras}]" if extras else "."
    run(BIN / "python", "-m", "pip", "install", "--quiet", "-e", target)
    stamp.write_text(digest)


def demo() -> None:
    ensure_venv("")
    run(BIN / "fencesctl", "info", DEMO_LOG)
    run(BIN / "fencesctl", "run", DEMO_LOG, "-o", DEMO_OUT, "--pipeline", "street", "--force")
    run(BIN / "fencesctl", "metrics", "truth", DEMO_OUT, "--truth", DEMO_LOG)
    print(
        f"\nOutputs in {DEMO_OUT}: open fences.mcap and fences.foxglove.mcap in Foxglove, load the *.parquet "
        "tables in pandas, look at grid.png and fences.png."
    )


def test() -> None:
    ensure_venv("dev")
    run(BIN / "ruff", "check", ".")
    run(BIN / "ruff", "format", "--check", ".")
    run(BIN / "mypy")
    workers = os.environ.get("FENCESCTL_TEST_WORKERS", "2")
    run(BIN / "python", "-m", "pytest", "-n", workers, "-p", "no:cacheprovider")


def main() -> None:
    commands = {"demo": demo, "test": test}
    if len(sys.argv) != 2 or sys.argv[1] not in commands:
        print(__doc__)
        sys.exit(2)
    commands[sys.argv[1]]()


if __name__ == "__main__":
    main()
