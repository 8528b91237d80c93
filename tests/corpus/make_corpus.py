"""The bad-input corpus: 205 classes of broken or implausible logs, stage outputs and pipeline files.

Generated at test time (nothing binary is committed): :func:`build_corpus` writes every case
under a folder and returns them. Classes:

* container damage of a small valid log in each format (MCAP, ROS 1, ROS 2): truncations,
  flipped bytes, a record declaring 2 GB, wrong extensions, empty files and folders;
* message contents: NaN / inf / 0 / negative ranges, zero / negative / NaN angle increments,
  beam-count mismatches, empty and huge scans, bad Range / MultiEchoRange fields, 5,000
  echoes per reading, time going backwards, duplicate and zero stamps, TF loops and missing
  links, NaN and zero quaternions, odometry that is all NaN, logs without poses or readings;
* stage outputs fed to the next stage: truncated ``fences.mcap``, NaN / empty / corrupt grids;
* pipeline files: not UTF-8, a log passed as pipeline, bad YAML, bad keys and bounds.

Run as a script to write the corpus somewhere for trying by hand::

    python tests/corpus/make_corpus.py /tmp/corpus
"""

from __future__ import annotations

import math
import shutil
import struct
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fencesctl.core.grid import GridSpec
from fencesctl.io.grid_files import write_grid
from fencesctl.testing_logs import (
    LASER_SCAN,
    ODOMETRY,
    RANGE,
    TF_MESSAGE,
    Entry,
    laser_scan,
    multi_echo_range,
    odometry,
    range_msg,
    tf_message,
    write_log,
)

T0 = 1_700_000_000 * 10**9
DT = 100_000_000
N_SCANS = 4
N_BEAMS = 33
MULTI_ECHO = "fencesctl_msgs/msg/MultiEchoRange"


@dataclass(frozen=True)
class Case:
    """One bad input: what it is, the path to give a command, and which argument it is."""

    name: str
    path: Path
    kind: str = "log"
    """``log`` (a log to read), ``stage`` (a stage output folder or file), or ``pipeline`` (a YAML file)."""
    representative: bool = False
    """Part of the default suite's subset (the full corpus runs with ``FENCESCTL_FULL_CORPUS=1``)."""


# -- a small valid log and its variations --------------------------------------------------


def _angles(n: int = N_BEAMS) -> tuple[float, float]:
    return -math.pi / 2, math.pi / max(n - 1, 1)


def _ranges(i: int, n: int = N_BEAMS) -> np.ndarray[Any, np.dtype[np.float64]]:
    return np.full(n, 2.0 + 0.05 * i)


def _poses(*, odom_value: Callable[[int, int], tuple[float, float, float]] | None = None) -> list[Entry]:
    out: list[Entry] = []
    for k in range(2 * N_SCANS + 4):
        t = T0 - DT + k * DT // 2
        x, y, yaw = (0.05 * k, 0.0, 0.0) if odom_value is None else odom_value(k, t)
        out.append(("/odom", ODOMETRY, t, odometry(t, x, y, yaw)))
    return out


def _static(child: str = "laser") -> Entry:
    mounts = [(T0 - DT, "base_link", child, 0.2, 0.0, 0.0)]
    mounts += [(T0 - DT, "base_link", "us_front", 0.5, 0.0, 0.0), (T0 - DT, "base_link", "us_rear", -0.5, 0.0, math.pi)]
    return ("/tf_static", TF_MESSAGE, T0 - DT, tf_message(mounts))


def _scans(**scan: Any) -> list[Entry]:
    """LaserScan messages with ``scan`` overriding :func:`laser_scan` keywords (``ranges`` too)."""
    out: list[Entry] = []
    ranges = scan.pop("ranges", None)
    stamps = scan.pop("stamps", None)
    for i in range(N_SCANS):
        t = T0 + i * DT
        stamp = t if stamps is None else stamps[i]
        r = _ranges(i) if ranges is None else ranges(i) if callable(ranges) else ranges
        a0, inc = _angles(len(np.asarray(r).reshape(-1)) or 1)
        kw: dict[str, Any] = {"angle_min_rad": a0, "angle_increment_rad": inc, **scan}
        out.append(("/scan", LASER_SCAN, t + 1, laser_scan(stamp, r, **kw)))
    return out


def _ranges_us(**kw: Any) -> list[Entry]:
    value = kw.pop("range_m", 1.5)
    return [("/us", RANGE, T0 + i * DT + 2, range_msg(T0 + i * DT + 2, value, **kw)) for i in range(N_SCANS)]


def _multi(**kw: Any) -> list[Entry]:
    ranges = kw.pop("ranges", (1.0, 2.0))
    return [
        ("/us_multi", MULTI_ECHO, T0 + i * DT + 3, multi_echo_range(T0 + i * DT + 3, ranges, **kw))
        for i in range(N_SCANS)
    ]


def base_entries() -> list[Entry]:
    """The valid small log: static mount, odometry, a LaserScan, a Range and a MultiEchoRange topic."""
    return [_static(), *_poses(), *_scans(), *_ranges_us(), *_multi()]


def _write(path: Path, fmt: str, entries: Iterable[Entry]) -> Path:
    return write_log(path, fmt, sorted(entries, key=lambda e: e[2]))


_SUFFIX = {"mcap": ".mcap", "ros1": ".bag", "ros2": ""}


def _log(root: Path, name: str, fmt: str, entries: Iterable[Entry]) -> Path:
    return _write(root / f"{name}{_SUFFIX[fmt]}", fmt, entries)


# -- message-level classes -------------------------------------------------------------------


def _bind(make: Callable[[Any], list[Entry]], value: Any) -> Callable[[], list[Entry]]:
    """``make`` with its argument fixed now (a lambda in a loop would see the last value)."""
    return lambda: make(value)


def _message_classes() -> dict[str, Callable[[], list[Entry]]]:
    nan = math.nan
    inf = math.inf
    base_poses = [_static(), *_poses()]
    c: dict[str, Callable[[], list[Entry]]] = {}
    for label, value in (("nan", nan), ("inf", inf), ("neg_inf", -inf), ("zero", 0.0), ("negative", -1.0)):
        c[f"scan_all_{label}"] = _bind(lambda v: [*base_poses, *_scans(ranges=np.full(N_BEAMS, v))], value)
    c["scan_mixed_nan"] = lambda: [*base_poses, *_scans(ranges=np.where(np.arange(N_BEAMS) % 2, nan, 2.0))]
    c["scan_range_min_gt_max"] = lambda: [*base_poses, *_scans(range_min_m=40.0, range_max_m=30.0)]
    c["scan_range_max_zero"] = lambda: [*base_poses, *_scans(range_max_m=0.0)]
    c["scan_range_max_nan"] = lambda: [*base_poses, *_scans(range_max_m=nan)]
    c["scan_range_max_huge"] = lambda: [*base_poses, *_scans(range_max_m=1e30, ranges=np.full(N_BEAMS, 1e29))]
    c["scan_hits_far_away"] = lambda: [*base_poses, *_scans(range_max_m=1e12, ranges=np.full(N_BEAMS, 1e11))]
    c["scan_increment_zero"] = lambda: [*base_poses, *_scans(angle_increment_rad=0.0)]
    c["scan_increment_negative"] = lambda: [*base_poses, *_scans(angle_increment_rad=-0.01)]
    c["scan_increment_nan"] = lambda: [*base_poses, *_scans(angle_increment_rad=nan)]
    c["scan_increment_inf"] = lambda: [*base_poses, *_scans(angle_increment_rad=inf)]
    c["scan_angle_min_nan"] = lambda: [*base_poses, *_scans(angle_min_rad=nan)]
    c["scan_angle_max_mismatch"] = lambda: [*base_poses, *_scans(angle_max_rad=3.0)]
    c["scan_length_mismatch"] = lambda: [
        *base_poses,
        *_scans(ranges=np.full(5, 2.0), angle_increment_rad=0.01, angle_max_rad=-math.pi / 2 + 0.32),
    ]
    c["scan_empty"] = lambda: [*base_poses, *_scans(ranges=np.zeros(0))]
    c["scan_one_beam"] = lambda: [*base_poses, *_scans(ranges=np.full(1, 2.0), angle_increment_rad=0.01)]
    c["scan_huge_beams"] = lambda: [*base_poses, *_scans(ranges=np.full(120_000, 2.0))]
    c["scan_wide_increment"] = lambda: [*base_poses, *_scans(angle_increment_rad=1.0)]
    for label, kw in {
        "nan": {"range_m": nan},
        "inf": {"range_m": inf},
        "neg_inf": {"range_m": -inf},
        "zero": {"range_m": 0.0},
        "negative": {"range_m": -1.0},
        "min_gt_max": {"min_range_m": 5.0, "max_range_m": 1.0},
        "fov_zero": {"field_of_view_rad": 0.0},
        "fov_nan": {"field_of_view_rad": nan},
        "fov_huge": {"field_of_view_rad": 50.0},
        "fov_negative": {"field_of_view_rad": -1.0},
        "max_range_nan": {"max_range_m": nan},
        "max_range_huge": {"max_range_m": 1e9, "range_m": 1e8},
        "infrared": {"radiation_type": 1},
    }.items():
        c[f"range_{label}"] = _bind(lambda k: [*base_poses, *_ranges_us(**k)], kw)
    for label, kw in {
        "5000_echoes": {"ranges": np.linspace(0.3, 4.5, 5000)},
        "nan_echo": {"ranges": (1.0, nan)},
        "inf_echoes": {"ranges": (inf, inf)},
        "negative_echo": {"ranges": (-1.0, 2.0)},
        "no_echo": {"ranges": ()},
        "amplitudes_mismatch": {"ranges": (1.0, 2.0), "amplitudes": (1.0, 2.0, 3.0)},
        "fov_zero": {"field_of_view_rad": 0.0},
        "min_gt_max": {"min_range_m": 4.0, "max_range_m": 1.0},
    }.items():
        c[f"multi_echo_{label}"] = _bind(lambda k: [*base_poses, *_multi(**k)], kw)
    # time
    c["stamps_backwards"] = lambda: [*base_poses, *_scans(stamps=[T0 + (N_SCANS - i) * DT for i in range(N_SCANS)])]
    c["stamps_duplicate"] = lambda: [*base_poses, *_scans(stamps=[T0] * N_SCANS)]
    c["stamps_zero"] = lambda: [*base_poses, *_scans(stamps=[0] * N_SCANS)]
    c["stamps_far_future"] = lambda: [*base_poses, *_scans(stamps=[T0 + 4 * 10**17 + i for i in range(N_SCANS)])]
    c["stamps_before_poses"] = lambda: [*base_poses, *_scans(stamps=[T0 - 10**12 + i for i in range(N_SCANS)])]
    c["log_time_backwards"] = lambda: [(e[0], e[1], 2 * T0 - e[2], e[3]) for e in base_entries()]
    # poses and TF
    c["no_poses"] = lambda: [*_scans(), *_ranges_us()]
    c["no_readings"] = lambda: [_static(), *_poses()]
    c["empty_log"] = list
    c["odom_all_nan"] = lambda: [_static(), *_poses(odom_value=lambda k, t: (nan, nan, nan)), *_scans()]
    c["odom_all_inf"] = lambda: [_static(), *_poses(odom_value=lambda k, t: (inf, -inf, 0.0)), *_scans()]
    c["odom_one_pose"] = lambda: [_static(), _poses()[0], *_scans()]
    c["missing_mount"] = lambda: [*_poses(), *_scans()]
    c["mount_for_other_frame"] = lambda: [_static("lidar_other"), *_poses(), *_scans()]
    c["tf_loop_2"] = lambda: [*base_entries(), _tf(T0, [("laser", "base_link")])]
    c["tf_loop_3"] = lambda: [
        *[e for e in base_entries() if e[0] != "/odom"],
        *_tf_chain([("odom", "base_link"), ("base_link", "laser"), ("laser", "odom")]),
    ]
    c["tf_missing_link"] = lambda: [*[e for e in base_entries() if e[0] != "/odom"], *_tf_chain([("map", "odom")])]
    c["tf_nan_quaternion"] = lambda: [*[e for e in base_entries() if e[0] != "/odom"], *_tf_quat(nan, nan, nan, nan)]
    c["tf_zero_quaternion"] = lambda: [*[e for e in base_entries() if e[0] != "/odom"], *_tf_quat(0.0, 0.0, 0.0, 0.0)]
    c["tf_unnormalised_quaternion"] = lambda: [
        *[e for e in base_entries() if e[0] != "/odom"],
        *_tf_quat(0.0, 0.0, 3.0, 4.0),
    ]
    c["tf_nan_translation"] = lambda: [
        *[e for e in base_entries() if e[0] != "/odom"],
        *_tf_chain([("odom", "base_link")], xy=(nan, nan)),
    ]
    return c


def _tf(t: int, edges: list[tuple[str, str]], xy: tuple[float, float] = (0.0, 0.0)) -> Entry:
    return ("/tf", TF_MESSAGE, t, tf_message([(t, parent, child, xy[0], xy[1], 0.0) for parent, child in edges]))


def _tf_chain(edges: list[tuple[str, str]], xy: tuple[float, float] = (0.0, 0.0)) -> list[Entry]:
    return [_tf(T0 - DT + k * DT // 2, edges, xy) for k in range(2 * N_SCANS + 4)]


def _tf_quat(x: float, y: float, z: float, w: float) -> list[Entry]:
    out = _tf_chain([("odom", "base_link")])
    for entry in out:
        q = entry[3].transforms[0].transform.rotation
        q.x, q.y, q.z, q.w = x, y, z, w
    return out


# -- container-level classes -------------------------------------------------------------------


def _data_file(log: Path) -> Path:
    """The file holding the bytes of a log (the .db3 of a ROS 2 bag folder)."""
    if log.is_dir():
        return next(p for p in sorted(log.iterdir()) if p.suffix in (".db3", ".mcap"))
    return log


def _copy(src: Path, dst: Path) -> Path:
    if src.is_dir():
        shutil.copytree(src, dst)
    else:
        shutil.copyfile(src, dst)
    return dst


def _truncate(log: Path, dst: Path, fraction: float) -> Path:
    out = _copy(log, dst)
    data = _data_file(out)
    raw = data.read_bytes()
    data.write_bytes(raw[: int(len(raw) * fraction)])
    return out


def _flip(log: Path, dst: Path, fraction: float, n_bytes: int = 1) -> Path:
    out = _copy(log, dst)
    data = _data_file(out)
    raw = bytearray(data.read_bytes())
    at = min(len(raw) - n_bytes, int(len(raw) * fraction))
    for k in range(n_bytes):
        raw[at + k] ^= 0xFF
    data.write_bytes(bytes(raw))
    return out


def _mcap_record_offsets(raw: bytes) -> list[int]:
    """Offsets of the records of an MCAP file (after the 8-byte magic), by their length fields."""
    out = []
    at = 8
    while at + 9 <= len(raw) - 8:
        (length,) = struct.unpack_from("<Q", raw, at + 1)
        out.append(at)
        at += 9 + length
    return out


def _mcap_huge_record(log: Path, dst: Path, which: int) -> Path:
    raw = bytearray(log.read_bytes())
    offsets = _mcap_record_offsets(bytes(raw))
    at = offsets[min(which, len(offsets) - 1)]
    struct.pack_into("<Q", raw, at + 1, 2**31)
    dst.write_bytes(bytes(raw))
    return dst


def _bag_huge_record(log: Path, dst: Path, field: str) -> Path:
    raw = bytearray(log.read_bytes())
    at = len(b"#ROSBAG V2.0\n")
    (header_len,) = struct.unpack_from("<I", raw, at)
    where = at if field == "header" else at + 4 + header_len
    struct.pack_into("<I", raw, where, 2**31)
    dst.write_bytes(bytes(raw))
    return dst


def _container_cases(root: Path, logs: dict[str, Path]) -> list[Case]:
    cases: list[Case] = []
    for fmt, log in logs.items():
        sfx = _SUFFIX[fmt]
        for k, fraction in enumerate((0.0, 0.05, 0.25, 0.5, 0.75, 0.9, 0.999)):
            name = f"{fmt}_truncated_{int(fraction * 1000):03d}"
            cases.append(Case(name, _truncate(log, root / f"{name}{sfx}", fraction), representative=k == 4))
        for k, fraction in enumerate((0.002, 0.05, 0.2, 0.4, 0.6, 0.8, 0.95, 0.995)):
            name = f"{fmt}_flipped_{int(fraction * 1000):03d}"
            cases.append(Case(name, _flip(log, root / f"{name}{sfx}", fraction), representative=k == 2))
        name = f"{fmt}_flipped_block"
        cases.append(Case(name, _flip(log, root / f"{name}{sfx}", 0.5, n_bytes=64)))
    mcap = logs["mcap"]
    for which in (0, 1, 2, 3, 5):
        name = f"mcap_record_2gb_{which}"
        cases.append(Case(name, _mcap_huge_record(mcap, root / f"{name}.mcap", which), representative=which == 3))
    for field in ("header", "data"):
        name = f"ros1_record_2gb_{field}"
        cases.append(Case(name, _bag_huge_record(logs["ros1"], root / f"{name}.bag", field), representative=True))
    # wrong extensions, empty and foreign files
    cases.append(Case("mcap_named_bag", _copy(mcap, root / "mcap_named_bag.bag"), representative=True))
    cases.append(Case("bag_named_mcap", _copy(logs["ros1"], root / "bag_named_mcap.mcap"), representative=True))
    cases.append(Case("db3_named_mcap", _copy(_data_file(logs["ros2"]), root / "db3_named_mcap.mcap")))
    (root / "text_named_mcap.mcap").write_text("this is not a log\n", encoding="utf-8")
    cases.append(Case("text_named_mcap", root / "text_named_mcap.mcap", representative=True))
    (root / "text_named_bag.bag").write_text("#ROSBAG V2.0\nnot really\n", encoding="utf-8")
    cases.append(Case("text_named_bag", root / "text_named_bag.bag"))
    for name in ("empty_file.mcap", "empty_file.bag", "empty_file.txt", "magic_only.mcap"):
        (root / name).write_bytes(b"\x89MCAP0\r\n" if name.startswith("magic") else b"")
        cases.append(Case(name.replace(".", "_"), root / name, representative=name == "empty_file.mcap"))
    (root / "random_bytes.mcap").write_bytes(np.random.default_rng(7).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    cases.append(Case("random_bytes", root / "random_bytes.mcap"))
    (root / "empty_folder").mkdir()
    cases.append(Case("empty_folder", root / "empty_folder", representative=True))
    bag = _copy(logs["ros2"], root / "ros2_no_db3")
    _data_file(bag).unlink()
    cases.append(Case("ros2_no_db3", bag, representative=True))
    bag = _copy(logs["ros2"], root / "ros2_no_metadata")
    (bag / "metadata.yaml").unlink()
    cases.append(Case("ros2_no_metadata", bag))
    for label, text in {
        "garbage": "::: not yaml [",
        "not_utf8": "\xff\xfe",
        "empty": "",
        "wrong_version": "rosbag2_bagfile_information:\n  version: 99\n",
        "list": "- 1\n- 2\n",
    }.items():
        bag = _copy(logs["ros2"], root / f"ros2_metadata_{label}")
        (bag / "metadata.yaml").write_bytes(text.encode("latin-1"))
        cases.append(Case(f"ros2_metadata_{label}", bag, representative=label == "garbage"))
    bag = _copy(logs["ros2"], root / "ros2_metadata_inflated")
    meta = (bag / "metadata.yaml").read_text(encoding="utf-8")
    (bag / "metadata.yaml").write_text(meta.replace("message_count: ", "message_count: 999"), encoding="utf-8")
    cases.append(Case("ros2_metadata_inflated", bag))
    (root / "folder_named.mcap").mkdir()
    cases.append(Case("folder_named_mcap", root / "folder_named.mcap"))
    cases.append(Case("does_not_exist", root / "does_not_exist.mcap", representative=True))
    return cases


# -- stage outputs and pipeline files ------------------------------------------------------------


def _stage_cases(root: Path, good_stage: Path) -> list[Case]:
    cases: list[Case] = []
    spec = GridSpec(0.0, 0.0, 0.1, 20, 30, "odom")
    for label, fill, observed in (
        ("nan", np.nan, True),
        ("inf", np.inf, True),
        ("unobserved", 0.0, False),
        ("all_occupied", 5.0, True),
        ("all_free", -5.0, True),
    ):
        folder = root / f"grid_{label}"
        folder.mkdir()
        write_grid(
            folder / "grid.npz", np.full(spec.shape, fill, dtype=np.float32), spec, np.full(spec.shape, observed)
        )
        cases.append(Case(f"grid_{label}", folder, kind="stage", representative=label in ("nan", "unobserved")))
    folder = root / "grid_empty_shape"
    folder.mkdir()
    write_grid(folder / "grid.npz", np.zeros((0, 0), np.float32), GridSpec(0.0, 0.0, 0.1, 0, 0, "odom"))
    cases.append(Case("grid_empty_shape", folder, kind="stage", representative=True))
    mutations: tuple[tuple[str, Callable[[bytes], bytes]], ...] = (
        ("truncated", lambda b: b[: len(b) // 2]),
        ("flipped", lambda b: b[:100] + bytes(256) + b[356:]),
    )
    for label, mutate in mutations:
        folder = _copy(good_stage, root / f"stage_grid_{label}")
        grid = folder / "grid.npz"
        grid.write_bytes(mutate(grid.read_bytes()))
        cases.append(Case(f"stage_grid_{label}", folder, kind="stage", representative=label == "truncated"))
    for label, fraction in (("truncated", 0.5), ("header_only", 0.02)):
        folder = _copy(good_stage, root / f"stage_fences_{label}")
        fences = folder / "fences.mcap"
        raw = fences.read_bytes()
        fences.write_bytes(raw[: int(len(raw) * fraction)])
        cases.append(Case(f"stage_fences_{label}", folder, kind="stage", representative=label == "truncated"))
    folder = _copy(good_stage, root / "stage_parquet_only_truncated")
    for name in ("fences.mcap", "fences.foxglove.mcap"):
        (folder / name).unlink()
    vertices = folder / "vertices.parquet"
    vertices.write_bytes(vertices.read_bytes()[:200])
    cases.append(Case("stage_parquet_only_truncated", folder, kind="stage", representative=True))
    folder = _copy(good_stage, root / "stage_no_grid")
    (folder / "grid.npz").unlink()
    cases.append(Case("stage_no_grid", folder, kind="stage"))
    return cases


def _pipeline_cases(root: Path, log: Path) -> list[Case]:
    texts: dict[str, bytes] = {
        "not_utf8": b"grid:\n  resolution_m: \xff\xfe\n",
        "latin1": "# r\xe9solution\ngrid:\n  resolution_m: 0.1\n".encode("latin-1"),
        "invalid_yaml": b"grid: [resolution_m: 0.1\n",
        "tab_indent": b"grid:\n\tresolution_m: 0.1\n",
        "top_level_list": b"- grid\n- fusion\n",
        "top_level_string": b"hello\n",
        "unknown_key": b"gird:\n  resolution_m: 0.1\n",
        "unknown_nested_key": b"grid:\n  resolution: 0.1\n",
        "resolution_tiny": b"grid:\n  resolution_m: 1.0e-7\n",
        "resolution_negative": b"grid:\n  resolution_m: -0.1\n",
        "resolution_nan": b"grid:\n  resolution_m: .nan\n",
        "resolution_string": b"grid:\n  resolution_m: fine\n",
        "tile_cells_huge": b"grid:\n  tile_cells: 1000000000\n",
        "tile_cells_small": b"grid:\n  tile_cells: 2\n",
        "limits_zero": b"limits:\n  max_beams_per_scan: 0\n",
        "limits_small": b"limits:\n  max_beams_per_scan: 3\n  max_echoes_per_reading: 1\n  max_vertices_per_set: 4\n",
        "duplicate_key": b"grid:\n  resolution_m: 0.1\n  resolution_m: 0.2\n",
        "version_99": b"version: 99\n",
        "empty": b"",
        "nul_bytes": b"grid:\x00\x00\n",
        "deep_nesting": b"a: " + b"[" * 5000 + b"]" * 5000 + b"\n",
        "alias_bomb": b"a: &a [x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]\nc: [*b, *b, *b, *b, *b]\n",
        "unknown_topic": b"sensors:\n  topics:\n    /nope:\n      model: lidar\n",
        "unknown_model": b"sensors:\n  topics:\n    /scan:\n      model: radar\n",
        "bad_model_param": b"sensors:\n  defaults:\n    lidar:\n      sigma_range_m: -1\n",
        "all_outputs_off": b"outputs:\n  mcap: false\n  parquet: false\n",
    }
    cases = [
        Case(
            f"pipeline_{name}",
            _written(root / f"pipeline_{name}.yaml", data),
            kind="pipeline",
            representative=name in ("not_utf8", "invalid_yaml", "resolution_tiny", "tile_cells_huge", "limits_small"),
        )
        for name, data in texts.items()
    ]
    cases.append(
        Case("pipeline_is_a_log", _copy(log, root / "pipeline_is_a_log.mcap"), kind="pipeline", representative=True)
    )
    cases.append(Case("pipeline_is_a_bag_folder", root / "ros2_flipped_block", kind="pipeline"))
    (root / "pipeline_huge.yaml").write_bytes(b"# padding\n" * 120_000)
    cases.append(Case("pipeline_huge", root / "pipeline_huge.yaml", kind="pipeline"))
    return cases


def _written(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


# -- the corpus ------------------------------------------------------------------------------------

REPRESENTATIVE_MESSAGE_CLASSES = {
    "scan_all_nan",
    "scan_increment_zero",
    "scan_hits_far_away",
    "scan_huge_beams",
    "range_nan",
    "multi_echo_5000_echoes",
    "stamps_backwards",
    "no_poses",
    "empty_log",
    "odom_all_nan",
    "tf_loop_3",
    "tf_nan_quaternion",
}
"""Message classes of the default suite's subset; in the full corpus these are also written as ROS 1 and ROS 2 logs."""


def build_corpus(root: Path, good_stage: Callable[[Path], Path] | None = None, *, full: bool = True) -> list[Case]:
    """Write every case under ``root`` (which must be empty or missing) and return them.

    Args:
        root: folder for the corpus.
        good_stage: makes a valid stage output folder (``run``'s) from a log; stage cases are
            damaged copies of it. ``None`` leaves the stage cases out.
        full: every class; ``False`` writes and returns only the representative subset.
    """
    root.mkdir(parents=True, exist_ok=True)
    logs = {fmt: _log(root, f"valid_{fmt}", fmt, base_entries()) for fmt in ("mcap", "ros1", "ros2")}
    cases = _container_cases(root, logs)
    for name, make in _message_classes().items():
        if not full and name not in REPRESENTATIVE_MESSAGE_CLASSES:
            continue
        entries = make()
        formats = ("mcap", "ros1", "ros2") if full and name in REPRESENTATIVE_MESSAGE_CLASSES else ("mcap",)
        for fmt in formats:
            label = name if fmt == "mcap" else f"{name}_{fmt}"
            cases.append(
                Case(
                    label,
                    _log(root, label, fmt, entries),
                    representative=fmt == "mcap" and name in REPRESENTATIVE_MESSAGE_CLASSES,
                )
            )
    if good_stage is not None:
        cases += _stage_cases(root, good_stage(logs["mcap"]))
    cases += _pipeline_cases(root, logs["mcap"])
    return cases if full else [c for c in cases if c.representative]


if __name__ == "__main__":
    where = Path(sys.argv[1] if len(sys.argv) > 1 else "corpus")
    for case in build_corpus(where):
        print(f"{case.kind:8s} {case.name:36s} {case.path}")
