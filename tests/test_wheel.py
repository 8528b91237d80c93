"""The built wheel works on its own: pipelines and schemas are package data, not files of the checkout.

The wheel is built with hatchling (no network, no build isolation), unpacked into a temporary
folder and imported from there, from another working directory, so nothing of the source
checkout can stand in for what the wheel lacks.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from tests.pipeline.conftest import write_room_log

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def unpacked(tmp_path_factory: pytest.TempPathFactory) -> Path:
    dist = tmp_path_factory.mktemp("dist")
    subprocess.run(
        [sys.executable, "-m", "hatchling", "build", "-t", "wheel", "-d", str(dist)],
        cwd=ROOT,
        check=True,
        capture_output=True,
    )
    (wheel,) = dist.glob("fencesctl-*.whl")
    site = tmp_path_factory.mktemp("site")
    with zipfile.ZipFile(wheel) as archive:
        archive.extractall(site)
    return site


def _fencesctl(site: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(site)}
    return subprocess.run(
        [sys.executable, "-m", "fencesctl", *args], cwd=cwd, env=env, capture_output=True, text=True, check=False
    )


def test_wheel_holds_pipelines_and_schemas(unpacked: Path) -> None:
    names = {p.relative_to(unpacked).as_posix() for p in unpacked.rglob("*") if p.is_file()}
    for name in ("street", "default", "car_park", "indoor"):
        assert f"fencesctl/pipelines/{name}.yaml" in names
    for name in ("Fences.msg", "MultiEchoRange.msg", "GroundTruth.msg"):
        assert f"fencesctl/_schemas/fencesctl_msgs/msg/{name}" in names
    assert "fencesctl/_schemas/tables/contours.json" in names
    assert not [n for n in names if n.startswith(("tests/", "sample_logs/"))]


def test_installed_wheel_runs_a_named_pipeline(unpacked: Path, tmp_path: Path) -> None:
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    where = subprocess.run(
        [sys.executable, "-c", "import fencesctl; print(fencesctl.__file__)"],
        cwd=elsewhere,
        env={**os.environ, "PYTHONPATH": str(unpacked)},
        capture_output=True,
        text=True,
        check=True,
    )
    assert Path(where.stdout.strip()).is_relative_to(unpacked)  # the wheel, not the checkout
    listed = _fencesctl(unpacked, elsewhere, "pipeline", "list")
    assert listed.returncode == 0, listed.stderr
    assert {line.split()[0] for line in listed.stdout.splitlines()} == {"car_park", "default", "indoor", "street"}
    shown = _fencesctl(unpacked, elsewhere, "pipeline", "show", "street", "--json")
    assert shown.returncode == 0, shown.stderr
    assert json.loads(shown.stdout)["run"]["extract_every_s"] == 5.0
    log = write_room_log(tmp_path / "room.mcap", n_scans=4)
    ran = _fencesctl(unpacked, elsewhere, "run", str(log), "-o", "out", "--pipeline", "street", "--json")
    assert ran.returncode == 0, ran.stderr
    assert (elsewhere / "out" / "fences.mcap").is_file()
    assert (elsewhere / "out" / "contours.parquet").is_file()
