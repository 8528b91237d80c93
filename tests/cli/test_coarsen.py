"""``fencesctl coarsen``: same files out, bytes down, rules hold, budgets honest, one-line errors; ``outputs.coarsen``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import shapely
import yaml
from typer.testing import CliRunner

from fencesctl.cli.app import app
from fencesctl.coarsening import cdr_nbytes, coarsen
from fencesctl.core.fences import Fences
from fencesctl.io.fences_files import FencesOutputs, read_fences
from fencesctl.io.fences_mcap import _to_message
from fencesctl.io.fences_parquet import read_fences_parquet
from fencesctl.io.schemas import FENCES_MSGTYPE, typestore
from fencesctl.metrics.geometry import free_space_geometry
from tests.coarsening.conftest import random_set
from tests.pipeline.conftest import write_room_log

runner = CliRunner()
FIELDS = ("coords", "offsets", "sigma_m", "existence", "label", "kind", "contour_class", "contour_id", "parent_id")


def as_source(fences: Fences, source: str, stamp_ns: int) -> Fences:
    return Fences(**{k: getattr(fences, k) for k in FIELDS}, stamp_ns=stamp_ns, frame_id="map", source=source)


@pytest.fixture(scope="module")
def outdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An output folder with two sensor sets and one fused set."""
    folder = tmp_path_factory.mktemp("fine")
    with FencesOutputs(folder, foxglove=False) as out:
        out.write(as_source(random_set(11), "front_scan", 1_000))
        out.write(as_source(random_set(12), "front_scan", 2_000))
        fused = random_set(13)
        out.write(as_source(fused.select(np.arange(fused.n_contours) < 6), "fused", 3_000))
    return folder


def test_tolerance_writes_the_same_files_with_smaller_sets_and_no_violation(outdir: Path, tmp_path: Path) -> None:
    dst = tmp_path / "coarse"
    result = runner.invoke(app, ["coarsen", str(outdir), "-o", str(dst), "--tolerance-m", "0.3", "--json", "-q"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["sets"] == 3
    assert set(summary["violations"].values()) == {0}
    assert summary["bytes"] < summary["fine_bytes"]
    assert {"fences.mcap", "vertices.parquet", "contours.parquet", "coarsen.json"} <= {p.name for p in dst.iterdir()}
    fine = list(read_fences(outdir))
    coarse = list(read_fences(dst))
    assert [f.source for f in coarse] == [f.source for f in fine]
    for f, c in zip(fine, coarse, strict=True):
        expected = coarsen(f, 0.3)
        assert np.array_equal(c.coords, expected.coords)
        assert np.allclose(c.sigma_m, expected.sigma_m)
        assert shapely.area(shapely.difference(free_space_geometry(c), free_space_geometry(f))) <= 1e-9
    # the Parquet tables say the same as the MCAP file
    parquet = list(read_fences_parquet(dst))
    assert [p.n_vertices for p in parquet] == [c.n_vertices for c in coarse]
    assert all(np.array_equal(p.coords, c.coords) for p, c in zip(parquet, coarse, strict=True))


def test_max_bytes_every_set_fits_its_serialised_message(outdir: Path, tmp_path: Path) -> None:
    fine = list(read_fences(outdir))
    budget = int(0.7 * min(cdr_nbytes(f) for f in fine))
    dst = tmp_path / "budget"
    result = runner.invoke(app, ["coarsen", str(outdir), "-o", str(dst), "--max-bytes", str(budget), "-q"])
    coarse = list(read_fences(dst))
    sizes = [len(typestore().serialize_cdr(_to_message(c, 0), FENCES_MSGTYPE)) for c in coarse]
    over = [s for s in sizes if s > budget]
    # a set that cannot fit is written at its smallest safe size, counted, and the exit code says so
    assert result.exit_code == (3 if over else 0), result.output
    assert all(s < cdr_nbytes(f) for s, f in zip(sizes, fine, strict=True))


def test_obstacle_factor_sets_the_tolerance_of_obstacle_contours(outdir: Path, tmp_path: Path) -> None:
    dst = tmp_path / "factor1"
    result = runner.invoke(
        app, ["coarsen", str(outdir), "-o", str(dst), "--tolerance-m", "0.3", "--obstacle-factor", "1", "--json", "-q"]
    )
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["obstacle_factor"] == 1.0
    assert set(summary["violations"].values()) == {0}
    for f, c in zip(read_fences(outdir), read_fences(dst), strict=True):
        assert np.array_equal(c.coords, coarsen(f, 0.3, obstacle_factor=1.0).coords)
    bad = runner.invoke(
        app, ["coarsen", str(outdir), "-o", str(dst), "--tolerance-m", "0.3", "--obstacle-factor", "0.5"]
    )
    assert bad.exit_code == 2  # a usage error: below the minimum of 1


def test_an_unreachable_budget_exits_3_with_a_warning(outdir: Path, tmp_path: Path) -> None:
    # below the smallest possible message (an empty set is ~70 bytes): no set can fit
    result = runner.invoke(app, ["coarsen", str(outdir), "-o", str(tmp_path / "x"), "--max-bytes", "20", "-q"])
    assert result.exit_code == 3
    assert "cannot fit 20 bytes" in result.output
    assert (tmp_path / "x" / "fences.mcap").is_file()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--tolerance-m", "0.1", "--max-bytes", "100"], "exactly one of"),
        ([], "exactly one of"),
        (["--tolerance-m", "-1"], "tolerance_m"),
    ],
)
def test_bad_options_are_one_line_errors(outdir: Path, tmp_path: Path, args: list[str], message: str) -> None:
    result = runner.invoke(app, ["coarsen", str(outdir), "-o", str(tmp_path / "y"), *args])
    assert result.exit_code == 1
    assert message in result.output
    assert "Traceback" not in result.output
    assert len(result.output.strip().splitlines()) == 1


def test_input_without_fences_and_output_over_input_are_refused(tmp_path: Path, outdir: Path) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    result = runner.invoke(app, ["coarsen", str(empty), "-o", str(tmp_path / "z"), "--tolerance-m", "0.1"])
    assert result.exit_code == 1
    assert "no Fences output" in result.output
    result = runner.invoke(app, ["coarsen", str(outdir), "-o", str(outdir), "--tolerance-m", "0.1"])
    assert result.exit_code == 1
    assert "another output folder" in result.output


def test_curve_table_and_picture(outdir: Path, tmp_path: Path) -> None:
    dst = tmp_path / "curve"
    result = runner.invoke(app, ["coarsen", str(outdir), "--curve", "-o", str(dst), "--json", "-q"])
    assert result.exit_code == 0, result.output
    table = pd.read_parquet(dst / "coarsening.parquet")
    assert (dst / "coarsening.png").stat().st_size > 1000
    assert set(table["kind"]) == {"tolerance", "budget"}
    assert (table["violations"] == 0).all()
    assert (table["free_grown_m2"] <= 1e-9 * table["fine_free_m2"].clip(lower=1.0)).all()
    tol = table[table["kind"] == "tolerance"]
    assert (np.diff(tol["tolerance_m"]) > 0).all()
    budget = table[table["kind"] == "budget"]
    assert (
        budget.loc[budget["met"].astype(bool), "nbytes"] <= budget.loc[budget["met"].astype(bool), "max_bytes"]
    ).all()
    fine = next(f for f in read_fences(outdir) if f.source == "fused")
    assert (table["fine_nbytes"] == cdr_nbytes(fine)).all()


def test_run_with_outputs_coarsen_writes_the_coarse_fused_set(tmp_path: Path) -> None:
    log = write_room_log(tmp_path / "room.mcap", n_scans=8)
    pipeline = tmp_path / "p.yaml"
    pipeline.write_text(yaml.safe_dump({"outputs": {"coarsen": {"tolerance_m": 0.2}, "png": False, "foxglove": False}}))
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(log), "-o", str(out), "-p", str(pipeline), "--json", "-q"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    info = summary["coarsen"]
    assert info["tolerance_m"] == 0.2
    assert info["message_bytes"] <= info["fine_message_bytes"]
    fused = [f for f in read_fences(out) if f.source == "fused"]
    assert cdr_nbytes(fused[-1]) == info["message_bytes"]


def test_outputs_coarsen_config_is_validated(tmp_path: Path) -> None:
    pipeline = tmp_path / "bad.yaml"
    pipeline.write_text(yaml.safe_dump({"outputs": {"coarsen": {"tolerance_m": 0.2, "max_bytes": 1000}}}))
    result = runner.invoke(app, ["pipeline", "validate", str(pipeline)])
    assert result.exit_code == 1
    assert "not both" in result.output
    pipeline.write_text(yaml.safe_dump({"outputs": {"coarsen": {"tolerance_m": 0.2, "obstacle_factor": 0.5}}}))
    result = runner.invoke(app, ["pipeline", "validate", str(pipeline)])
    assert result.exit_code == 1
    assert "outputs.coarsen.obstacle_factor" in result.output
