"""The stages wired to files: run equals convert -> fuse -> extract, and the map is right."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import shapely
from numpy.typing import NDArray
from typer.testing import CliRunner

from fencesctl.cli.app import app
from fencesctl.core import ContourClass
from fencesctl.io.fences_files import read_fences
from fencesctl.io.fences_parquet import read_fences_parquet
from fencesctl.io.grid_files import read_grid
from fencesctl.pipeline import stages
from fencesctl.pipeline.config import PipelineConfig, parse_config


@pytest.fixture(scope="module")
def run_out(room: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("run")
    stages.run(room, out, PipelineConfig())
    return out


def _walls_distance(points: NDArray[np.float64], half: tuple[float, float]) -> NDArray[np.float64]:
    return np.minimum(np.abs(np.abs(points[:, 0]) - half[0]), np.abs(np.abs(points[:, 1]) - half[1]))


def test_run_writes_everything(run_out: Path) -> None:
    names = {p.name for p in run_out.iterdir()}
    for name in (
        "fences.mcap",
        "vertices.parquet",
        "contours.parquet",
        "grid.npz",
        "grid.png",
        "fences.png",
        "summary.json",
    ):
        assert name in names
    assert not [n for n in names if n.endswith(".part")]
    summary = json.loads((run_out / "summary.json").read_text())
    assert summary["topics"]["/scan"]["converted"] == 20
    assert summary["frame_id"] == "odom"
    assert summary["fused"]["obstacle_polylines"] >= 1
    assert set(summary["seconds"]) >= {"fuse", "extract", "models", "total"}


def test_fused_fences_follow_the_room(run_out: Path, room_half_size: tuple[float, float]) -> None:
    sets = list(read_fences(run_out))
    fused = [s for s in sets if s.source == "fused"]
    assert len(fused) == 1
    assert len(sets) == 21  # 20 sensor sets + 1 fused
    f = fused[0]
    obstacle = f.contour_class[f.vertex_contour] == ContourClass.OBSTACLE
    # every obstacle vertex lies on a wall, to within a cell
    assert np.all(_walls_distance(f.coords[obstacle], room_half_size) < 0.1)
    free = f.select(f.contour_class == ContourClass.FREE_SPACE)
    biggest = max(
        (shapely.Polygon(free.coords[free.contour_slice(i)]) for i in range(free.n_contours)), key=lambda p: p.area
    )
    room_area = 4 * room_half_size[0] * room_half_size[1]
    assert 0.85 * room_area < biggest.area < room_area
    assert biggest.contains(shapely.Point(0.0, 0.0))


def test_stage_by_stage_equals_one_pass(room: Path, run_out: Path, tmp_path: Path) -> None:
    cfg = PipelineConfig()
    stages.convert(room, tmp_path / "c", cfg)
    stages.fuse(tmp_path / "c", tmp_path / "f", cfg)
    stages.extract(tmp_path / "f", tmp_path / "e", cfg)
    a, spec_a, obs_a, _ = read_grid(run_out / "grid.npz")
    b, spec_b, obs_b, _ = read_grid(tmp_path / "f" / "grid.npz")
    assert spec_a == spec_b
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_allclose(a, b, atol=1e-6)
    fused_run = next(s for s in read_fences(run_out) if s.source == "fused")
    fused_stage = next(iter(read_fences(tmp_path / "e")))
    np.testing.assert_allclose(fused_run.coords, fused_stage.coords, atol=1e-6)


def test_stage_by_stage_equals_one_pass_for_a_sector_scanner_that_stops(tmp_path: Path) -> None:
    # a 180 deg scanner (its free polygons are fans from the sensor) standing still for 1 s:
    # the viewpoints travel in fences.mcap, so fuse skips the same repeated views as run
    from tests.pipeline.conftest import write_room_log

    log = write_room_log(tmp_path / "sector.mcap", n_scans=10, span_rad=math.pi, pause_s=1.0)
    cfg = PipelineConfig()
    summary = stages.run(log, tmp_path / "r", cfg)
    # 11 scans at x = -2 m (10 while standing, the first as it starts): 10 repeat the first
    assert summary["repeat_views_skipped"] == {"scan": 10}
    assert summary["fusion"]["layers"] == ["tall"]
    stages.convert(log, tmp_path / "c", cfg)
    fused = stages.fuse(tmp_path / "c", tmp_path / "f", cfg)
    assert fused["repeat_views_skipped"] == {"scan": 10}
    a, spec_a, obs_a, _ = read_grid(tmp_path / "r" / "grid.npz")
    b, spec_b, obs_b, _ = read_grid(tmp_path / "f" / "grid.npz")
    assert spec_a == spec_b
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(a, b)


def test_extract_every_seconds(room: Path, tmp_path: Path) -> None:
    cfg = parse_config({"run": {"extract_every_s": 0.5}, "outputs": {"sensor_fences": False}})
    summary = stages.run(room, tmp_path, cfg)
    fused = [s for s in read_fences(tmp_path) if s.source == "fused"]
    assert summary["extractions"] == len(fused)
    assert len(fused) >= 4  # 2 s of log: at 0.5, 1.0, 1.5 s and at the end
    stamps = [s.stamp_ns for s in fused]
    assert stamps == sorted(stamps)


def test_cli_run_and_errors(room: Path, tmp_path: Path) -> None:
    runner = CliRunner()
    res = runner.invoke(app, ["run", str(room), "-o", str(tmp_path / "o"), "--json", "--method", "paper"])
    assert res.exit_code == 0, res.stderr
    assert json.loads(res.stdout)["extraction_method"] == "paper"
    bad = tmp_path / "junk.mcap"
    bad.write_bytes(b"not a log at all")
    res = runner.invoke(app, ["run", str(bad), "-o", str(tmp_path / "x")])
    assert res.exit_code == 1
    assert "junk.mcap" in res.stderr
    assert "Traceback" not in res.stderr
    assert not (tmp_path / "x" / "fences.mcap").exists()
    res = runner.invoke(app, ["run", str(room), "-o", str(tmp_path / "y"), "--method", "best"])
    assert res.exit_code == 1
    assert "extraction.method" in res.stderr


def test_range_topic_of_a_multi_echo_sensor_is_not_fused_twice(tmp_path: Path) -> None:
    from fencesctl.io.reader import open_log
    from fencesctl.io.schemas import MULTI_ECHO_MSGTYPE
    from fencesctl.pipeline.sensor_stage import plan_topics
    from fencesctl.testing_logs import RANGE, multi_echo_range, range_msg, write_log

    entries = []
    for i in range(3):
        t = 1_000_000_000 + i * 100_000_000
        entries.append(("/us/a/echoes", MULTI_ECHO_MSGTYPE, t, multi_echo_range(t, [1.0, 2.0], frame_id="us_a")))
        entries.append(("/us/a/range", RANGE, t, range_msg(t, 1.0, frame_id="us_a")))
        entries.append(("/us/b/range", RANGE, t, range_msg(t, 1.5, frame_id="us_b")))
    log_path = write_log(tmp_path / "us.mcap", "mcap", entries)
    ignored: dict[str, str] = {}
    with open_log(log_path) as log:
        topics = [p.topic for p in plan_topics(log, PipelineConfig(), ignored)]
        assert topics == ["/us/a/echoes", "/us/b/range"]
        assert set(ignored) == {"/us/a/range"}
        # named in the config: used anyway
        cfg = parse_config({"sensors": {"topics": {"/us/a/range": {"model": "ultrasonic"}}}})
        assert "/us/a/range" in [p.topic for p in plan_topics(log, cfg)]


def test_foxglove_views_follow_the_vehicle(run_out: Path) -> None:
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    with (run_out / "fences.foxglove.mcap").open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        tf = [m for _, _, _, m in reader.iter_decoded_messages(topics=["/fences/tf"])]
    assert len(tf) == 20  # one per scan stamp
    first = tf[0].transforms[0]
    assert (first.parent_frame_id, first.child_frame_id) == ("odom", "base_link")
    xs = [t.transforms[0].translation.x for t in tf]
    assert xs[0] == pytest.approx(-2.0, abs=1e-6)
    assert xs == sorted(xs)  # the robot drives along +x


def test_cached_mounts_give_the_same_poses(room: Path) -> None:
    from fencesctl.core.transforms import SE2
    from fencesctl.io.pose_source import PoseConfig, load_pose_resolver
    from fencesctl.io.reader import open_log

    stamps = np.linspace(800_000_000, 3_200_000_000, 37).astype(np.int64)  # some outside the poses
    for mounts in ({}, {"laser": SE2(0.5, -0.25, 0.3)}):
        with open_log(room) as log:
            resolver = load_pose_resolver(log, PoseConfig(mounts=mounts))
        assert resolver is not None
        full, valid, status = resolver.sensor_poses("laser", stamps)
        cached, base, valid2, status2 = resolver.sensor_and_base_poses("laser", stamps)
        np.testing.assert_array_equal(valid, valid2)
        np.testing.assert_array_equal(status, status2)
        np.testing.assert_allclose(cached[valid], full[valid], atol=1e-12)
        np.testing.assert_allclose(base[valid], resolver.base_poses(stamps)[0][valid], atol=1e-12)
        # the one-edge shortcut of base_poses equals walking the TF tree
        walked, walked_status = resolver.tree.lookup(
            resolver.fixed_frame, resolver.base_frame, stamps, max_gap_ns=resolver.config.max_gap_ns
        )
        short, short_status = resolver.base_poses(stamps)
        np.testing.assert_array_equal(short_status, walked_status)
        np.testing.assert_allclose(short, walked, atol=1e-12, equal_nan=True)
        assert 0 < valid.sum() < stamps.size


def test_view_throttle_per_source() -> None:
    from fencesctl.core import Fences
    from fencesctl.pipeline.run_sink import ViewThrottle

    throttle = ViewThrottle(0.2)
    stamps = [0, 100_000_000, 200_000_000, 250_000_000, 400_000_000, 150_000_000]
    picked = [throttle(Fences.empty(stamp_ns=t, source="a")) for t in stamps]
    # 0 -> yes, 0.1 -> too soon, 0.2 -> yes, 0.25 -> too soon, 0.4 -> yes; time going back -> yes
    assert picked == [True, False, True, False, True, True]
    assert throttle(Fences.empty(stamp_ns=100_000_000, source="b"))  # each source on its own
    keep_all = ViewThrottle(0.0)
    assert all(keep_all(Fences.empty(stamp_ns=0, source="a")) for _ in range(3))


def test_sensor_views_are_throttled_but_channels_keep_every_set(run_out: Path) -> None:
    from mcap.reader import make_reader

    with (run_out / "fences.foxglove.mcap").open("rb") as stream:
        topics = [ch.topic for _, ch, _ in make_reader(stream).iter_messages()]
    assert topics.count("/fences/sensor/scan/scene") == 4  # 20 scans at 10 Hz over 2 s, one view per 0.5 s
    assert topics.count("/fences/fused/scene") == 1
    assert sum(1 for s in read_fences(run_out) if s.source == "scan") == 20


def test_progress_learns_its_total_from_the_stage(room: Path, tmp_path: Path) -> None:
    totals: list[int] = []
    done: list[int] = []
    stages.convert(room, tmp_path, PipelineConfig(), done.append, totals.append)
    assert totals == [20]  # announced once, before the first reading
    assert sum(done) == 20


def test_read_only_the_fused_sets(run_out: Path, tmp_path: Path) -> None:
    import shutil

    from_mcap = list(read_fences(run_out, ["fused"]))
    assert [f.source for f in from_mcap] == ["fused"]
    for name in ("vertices.parquet", "contours.parquet"):
        shutil.copy(run_out / name, tmp_path / name)
    from_parquet = list(read_fences(tmp_path, ["fused"]))
    assert [f.source for f in from_parquet] == ["fused"]
    np.testing.assert_array_equal(from_parquet[0].coords, from_mcap[0].coords)
    assert len(list(read_fences(tmp_path, ["scan"]))) == 0  # run keeps sensor sets in fences.mcap only
    assert len(list(read_fences(run_out, ["scan"]))) == 20


def test_last_periodic_set_is_not_written_twice(room: Path, tmp_path: Path) -> None:
    # scans at 0.0 .. 1.9 s: a 0.95 s period extracts at 1.0 s and at 1.9 s, the log's last scan
    cfg = parse_config({"run": {"extract_every_s": 0.95}, "outputs": {"sensor_fences": False}})
    summary = stages.run(room, tmp_path, cfg)
    fused = list(read_fences(tmp_path / "fences.mcap"))
    stamps = [s.stamp_ns for s in fused]
    assert stamps == [2_000_000_000, 2_900_000_000]
    assert summary["extractions"] == 2
    assert (tmp_path / "fences.png").is_file()
    contours = pq.read_table(tmp_path / "contours.parquet").to_pandas()
    assert sorted(contours["set_id"].unique().tolist()) == [0, 1]
    assert not contours.duplicated(["set_id", "contour_id"]).any()
    assert not contours.duplicated(["stamp_ns", "source", "contour_id"]).any()
    assert [s.stamp_ns for s in read_fences_parquet(tmp_path)] == stamps


def test_periodic_set_waits_for_every_reading_of_its_stamp(tmp_path: Path) -> None:
    # two scanners sharing every stamp (the street sample's case): the set at the last stamp
    # used to be written before the second scanner's reading, then again as the final set
    from fencesctl.testing_logs import LASER_SCAN, TF_MESSAGE, laser_scan, tf_message, write_log

    entries = [("/tf_static", TF_MESSAGE, 0, tf_message([(0, "base_link", "laser", 0.0, 0.0, 0.0)]))]
    ranges = np.full(90, 3.0)
    for i in range(5):
        t = 1_000_000_000 + i * 100_000_000
        entries.append(("/tf", TF_MESSAGE, t - 1, tf_message([(t - 1, "odom", "base_link", 0.1 * i, 0.0, 0.0)])))
        for topic in ("/scan_a", "/scan_b"):
            scan = laser_scan(t, ranges, angle_min_rad=-0.8, angle_increment_rad=0.02, range_max_m=10.0)
            entries.append((topic, LASER_SCAN, t, scan))
    entries.append(
        ("/tf", TF_MESSAGE, 1_500_000_000, tf_message([(1_500_000_000, "odom", "base_link", 0.5, 0.0, 0.0)]))
    )
    log = write_log(tmp_path / "two.mcap", "mcap", entries)
    cfg = parse_config({"run": {"extract_every_s": 0.2}, "outputs": {"sensor_fences": False}})
    summary = stages.run(log, tmp_path / "o", cfg)
    stamps = [s.stamp_ns for s in read_fences(tmp_path / "o" / "fences.mcap")]
    assert stamps == [1_200_000_000, 1_400_000_000]
    assert summary["extractions"] == 2


def test_run_keeps_sensor_sets_in_mcap_and_fused_in_tables(run_out: Path, room: Path, tmp_path: Path) -> None:
    contours = pq.read_table(run_out / "contours.parquet").to_pandas()
    assert set(contours["source"]) == {"fused"}
    assert contours["geometry"].notna().all()
    assert len(list(read_fences(run_out / "fences.mcap"))) == 21  # every sensor set stays in the MCAP
    stages.run(room, tmp_path, parse_config({"outputs": {"sensor_tables": True}}))
    both = pq.read_table(tmp_path / "contours.parquet").to_pandas()
    sensor = both[both["source"] != "fused"]
    assert sensor["set_id"].nunique() == 20
    assert sensor["geometry"].isna().all()  # sensor_geometry is off by default
    assert both.loc[both["source"] == "fused", "geometry"].notna().all()
    # set ids agree between the MCAP message and the tables
    assert both["set_id"].max() == 20


def test_summary_counts_holes_apart_from_free_polygons(run_out: Path) -> None:
    summary = json.loads((run_out / "summary.json").read_text())
    fused = next(s for s in read_fences(run_out) if s.source == "fused")
    outer = (fused.contour_class == ContourClass.FREE_SPACE) & (fused.parent_id < 0)
    assert summary["fused"]["free_polygons"] == int(outer.sum())
    assert summary["fused"]["free_polygon_holes"] == int((fused.parent_id >= 0).sum())
    assert summary["fused"]["obstacle_polylines"] == int((fused.contour_class == ContourClass.OBSTACLE).sum())


@pytest.mark.parametrize("command", ["run", "convert"])
def test_recover_a_truncated_log(command: str, tmp_path: Path) -> None:
    from tests.pipeline.conftest import write_room_log

    whole = write_room_log(tmp_path / "room.mcap", n_scans=20)
    data = whole.read_bytes()
    cut = tmp_path / "cut.mcap"
    # the cut falls after the log's only chunk: every message survives, the summary and footer do not
    cut.write_bytes(data[: int(len(data) * 0.7)])
    runner = CliRunner()
    res = runner.invoke(app, [command, str(cut), "-o", str(tmp_path / "a"), "-q"])
    assert res.exit_code == 1
    assert "cut.mcap" in res.stderr
    assert "--recover" in res.stderr
    assert not (tmp_path / "a" / "fences.mcap").exists()
    res = runner.invoke(app, [command, str(cut), "-o", str(tmp_path / "b"), "-q", "--recover"])
    assert res.exit_code == 0, res.stderr
    sets = list(read_fences(tmp_path / "b" / "fences.mcap"))
    assert sum(s.source != "fused" for s in sets) == 20
