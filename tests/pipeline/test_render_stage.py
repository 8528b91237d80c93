"""`fencesctl render` writes readable pictures of chosen readings."""

from __future__ import annotations

from pathlib import Path

import cv2
from typer.testing import CliRunner

from fencesctl.cli.app import app


def test_render_chosen_readings(room: Path, tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["render", str(room), "-o", str(tmp_path), "--index", "3", "--extent-m", "6"])
    assert res.exit_code == 0, res.stderr
    files = sorted(p.name for p in tmp_path.iterdir())
    assert files == ["scan_000003_fences.png", "scan_000003_field.png"]
    field = cv2.imread(str(tmp_path / "scan_000003_field.png"))
    fences = cv2.imread(str(tmp_path / "scan_000003_fences.png"))
    assert field is not None
    assert fences is not None
    assert field.shape == fences.shape
    assert (field != fences).any()  # the Fences are drawn over the field


def test_render_limit_and_bad_topic(room: Path, tmp_path: Path) -> None:
    runner = CliRunner()
    res = runner.invoke(app, ["render", str(room), "-o", str(tmp_path), "--limit", "2", "--every", "5"])
    assert res.exit_code == 0, res.stderr
    assert len(list(tmp_path.glob("*_fences.png"))) == 2
    res = runner.invoke(app, ["render", str(room), "-o", str(tmp_path), "--topic", "/odom"])
    assert res.exit_code == 1
    assert "/odom" in res.stderr
    assert "Traceback" not in res.stderr
