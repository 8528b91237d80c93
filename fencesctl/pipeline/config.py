"""Pipeline configuration: YAML -> one frozen, validated :class:`PipelineConfig`.

Defaults live in the parameter dataclasses of each stage (pose lookup, sensor models, fusion,
extraction); this module only assembles them. ``fencesctl pipeline show`` prints the effective
configuration with every default filled in. Any unknown key or bad value is one
:class:`PipelineConfigError` naming the key path, e.g. ``extraction.p_free: got 0.7, ...``.
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import yaml

from fencesctl.coarsening.defaults import OBSTACLE_FACTOR
from fencesctl.core.config import from_mapping, load_yaml, to_mapping
from fencesctl.core.errors import PipelineConfigError
from fencesctl.extraction.params import ExtractionParams
from fencesctl.fusion.params import FusionParams
from fencesctl.io.decode import ReadingLimits
from fencesctl.io.pose_source import PoseConfig
from fencesctl.sensors import registry

CONFIG_VERSION = 1
PIPELINES_DIR = Path(str(importlib.resources.files("fencesctl") / "pipelines"))
"""The ready-made pipelines (``<name>.yaml``), package data of ``fencesctl`` so that a wheel ships them."""


DEFAULT_SEES: dict[str, tuple[str, ...]] = {"lidar": ("tall",), "ultrasonic": ("low", "tall")}
"""Obstacle classes each sensor model sees by default: a LiDAR plane passes over kerbs
(``low``), ultrasound reflects off them."""

DEFAULT_EXPLAINS_AWAY: frozenset[str] = frozenset({"ultrasonic"})
"""Models whose echo arcs are explained away by default (:mod:`fencesctl.fusion.explain_away`)."""


@dataclass(frozen=True)
class VisibilityConfig:
    """What one sensor can see, and which of its evidence the grid takes (nav2 observation sources).

    Attributes:
        sees: obstacle classes the sensor can detect; each class is a layer of the grid
            (:mod:`fencesctl.fusion.tiled_grid`). Free space from a sensor never erases the
            obstacle evidence of a class it does not see. ``null``: the model's default
            (``lidar``: ``[tall]``, ``ultrasonic``: ``[low, tall]``; any other model sees
            every class in use).
        clears: its free space is evidence (``false``: a marking-only sensor).
        marks: its obstacles are evidence (``false``: a clearing-only sensor).
        explains_away: its obstacle evidence is a wide echo arc whose source is scaled by
            what other readings saw (:mod:`fencesctl.fusion.explain_away`). ``null``: the
            model's default (``ultrasonic``: ``true``, any other model ``false``).
    """

    sees: tuple[str, ...] | None = None
    clears: bool = True
    marks: bool = True
    explains_away: bool | None = None

    def __post_init__(self) -> None:
        if self.sees is not None and (not self.sees or any(not isinstance(c, str) or not c for c in self.sees)):
            msg = f"sees: got {list(self.sees)!r}, expected a non-empty list of class names"
            raise PipelineConfigError(msg)
        if self.explains_away is not None and not isinstance(self.explains_away, bool):
            msg = f"explains_away: got {self.explains_away!r}, expected true, false or null"
            raise PipelineConfigError(msg)


@dataclass(frozen=True)
class TopicConfig:
    """Per-topic choice of sensor model.

    Attributes:
        model: registry name (``lidar`` | ``ultrasonic``); ``None`` picks by message type.
        enabled: ``false`` ignores the topic.
        source: name of the sensor in the outputs; default: the topic without slashes.
        params: model parameters overriding ``sensors.defaults.<model>``.
        visibility: what this sensor sees, clears and marks, overriding
            ``sensors.visibility.<model>``.
    """

    model: str | None = None
    enabled: bool = True
    source: str | None = None
    params: dict[str, Any] = field(default_factory=dict)
    visibility: VisibilityConfig | None = None


@dataclass(frozen=True)
class SensorsConfig:
    """Which topics become sensor Fences, with which model and parameters.

    Attributes:
        auto: every LaserScan topic gets the ``lidar`` model, every ultrasonic Range or
            MultiEchoRange topic the ``ultrasonic`` model, unless ``topics`` says otherwise.
        defaults: parameters per model name, applied to every topic of that model.
        topics: per-topic settings keyed by topic name.
        visibility: what the sensors of each model see, clear and mark (per model name).
    """

    auto: bool = True
    defaults: dict[str, dict[str, Any]] = field(default_factory=dict)
    topics: dict[str, TopicConfig] = field(default_factory=dict)
    visibility: dict[str, VisibilityConfig] = field(default_factory=dict)


@dataclass(frozen=True)
class GridConfig:
    """Geometry of the world grid.

    Attributes:
        resolution_m: cell edge length, metres.
        tile_cells: tile edge length in cells; tiles are allocated on first touch.
    """

    resolution_m: float = 0.1
    tile_cells: int = 256

    def __post_init__(self) -> None:
        if not (math.isfinite(self.resolution_m) and self.resolution_m > 0):
            msg = f"grid.resolution_m: got {self.resolution_m!r}, expected a number > 0"
            raise PipelineConfigError(msg)
        if self.tile_cells < 8:
            msg = f"grid.tile_cells: got {self.tile_cells!r}, expected an integer >= 8"
            raise PipelineConfigError(msg)


@dataclass(frozen=True)
class RunConfig:
    """When ``run`` extracts fused Fences.

    Attributes:
        extract_every_s: also extract every so many seconds of log time (``null``: only at the end).
        parallel: read, model and write the sensor sets in a second process while this one
            fuses (on two or more cores with ``fork``; otherwise everything runs in one
            process); the outputs are the same byte for byte either way. ``auto`` (the
            default): a second process only when a core is idle as the run starts (the
            one-minute load average below the usable cores less one half), since with the
            other core busy the second process was measured slower (it costs CPU of its
            own); ``true`` / ``false`` force it. See the README.
    """

    extract_every_s: float | None = None
    parallel: bool | Literal["auto"] = "auto"

    def __post_init__(self) -> None:
        if self.extract_every_s is not None and not (math.isfinite(self.extract_every_s) and self.extract_every_s > 0):
            msg = f"run.extract_every_s: got {self.extract_every_s!r}, expected null or a number of seconds > 0"
            raise PipelineConfigError(msg)


@dataclass(frozen=True)
class CoarsenConfig:
    """Coarsening of the fused sets ``run`` writes (``fencesctl coarsen``; off when both are null).

    Attributes:
        tolerance_m: remove vertices up to this distance from the coarse contour, metres.
        max_bytes: or: the least coarsening that fits this many bytes per Fences message.
        obstacle_factor: obstacle contours use this multiple of the tolerance (>= 1).
    """

    tolerance_m: float | None = None
    max_bytes: int | None = None
    obstacle_factor: float = OBSTACLE_FACTOR

    def __post_init__(self) -> None:
        if self.tolerance_m is not None and self.max_bytes is not None:
            msg = "outputs.coarsen: give tolerance_m or max_bytes, not both"
            raise PipelineConfigError(msg)
        if self.tolerance_m is not None and not (math.isfinite(self.tolerance_m) and self.tolerance_m >= 0):
            msg = f"outputs.coarsen.tolerance_m: got {self.tolerance_m!r}, expected null or a number of metres >= 0"
            raise PipelineConfigError(msg)
        if not (math.isfinite(self.obstacle_factor) and self.obstacle_factor >= 1):
            msg = f"outputs.coarsen.obstacle_factor: got {self.obstacle_factor!r}, expected a number >= 1"
            raise PipelineConfigError(msg)
        if self.max_bytes is not None and self.max_bytes < 1:
            msg = f"outputs.coarsen.max_bytes: got {self.max_bytes!r}, expected null or a number of bytes >= 1"
            raise PipelineConfigError(msg)

    @property
    def enabled(self) -> bool:
        """Whether either knob is set."""
        return self.tolerance_m is not None or self.max_bytes is not None


@dataclass(frozen=True)
class OutputsConfig:
    """What the stages write.

    Attributes:
        sensor_fences: ``run`` also writes every sensor Fences set (not only the fused ones).
        mcap: write ``fences.mcap``.
        parquet: write ``vertices.parquet`` and ``contours.parquet``.
        foxglove: add Foxglove visualisation channels.
        foxglove_sensor_period_s: at most one Foxglove view of each sensor per this much log
            time (fused sets always get one; the CDR channels keep every set). The views are
            the largest part of the writing, so on a 10 Hz scanner the default 0.5 s keeps one
            scan in five; 0 keeps all.
        png: write pictures.
        sensor_tables: ``run`` also writes the sensor sets into the Parquet tables. Off by
            default: they are in ``fences.mcap`` (``fencesctl.io.fences_files.read_fences``
            reads them from there) and repeating them in Parquet doubled the outputs; the
            tables then hold the fused sets. ``convert``, and ``run`` without ``mcap``, always
            write them to the tables.
        sensor_geometry: also write WKB geometry for sensor sets in ``contours.parquet`` (fused
            sets always have it). Off by default: the WKB repeats every vertex of
            ``vertices.parquet`` and was most of the bytes of the tables.
        coarsen: write the fused sets coarsened (to a tolerance or a byte budget) instead of
            the fine ones; the summary gives both sizes.
    """

    sensor_fences: bool = True
    mcap: bool = True
    parquet: bool = True
    foxglove: bool = True
    foxglove_sensor_period_s: float = 0.5
    png: bool = True
    sensor_tables: bool = False
    sensor_geometry: bool = False
    coarsen: CoarsenConfig = field(default_factory=CoarsenConfig)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.foxglove_sensor_period_s) and self.foxglove_sensor_period_s >= 0):
            msg = f"outputs.foxglove_sensor_period_s: got {self.foxglove_sensor_period_s!r}, expected a number of seconds >= 0"
            raise PipelineConfigError(msg)
        if not (self.mcap or self.parquet):
            msg = "outputs.mcap and outputs.parquet: both false, so the Fences would be written nowhere; keep one"
            raise PipelineConfigError(msg)


@dataclass(frozen=True)
class PipelineConfig:
    """The whole pipeline, validated."""

    version: int = CONFIG_VERSION
    pose: PoseConfig = field(default_factory=PoseConfig)
    sensors: SensorsConfig = field(default_factory=SensorsConfig)
    grid: GridConfig = field(default_factory=GridConfig)
    fusion: FusionParams = field(default_factory=FusionParams)
    extraction: ExtractionParams = field(default_factory=ExtractionParams)
    run: RunConfig = field(default_factory=RunConfig)
    outputs: OutputsConfig = field(default_factory=OutputsConfig)
    limits: ReadingLimits = field(default_factory=ReadingLimits)

    def __post_init__(self) -> None:
        if self.version != CONFIG_VERSION:
            msg = f"version: got {self.version!r}, this fencesctl reads version {CONFIG_VERSION}"
            raise PipelineConfigError(msg)
        for model, params in self.sensors.defaults.items():
            registry.params_from_mapping(model, params, f"sensors.defaults.{model}")
        for topic, tc in self.sensors.topics.items():
            if tc.model is not None:
                self.model_params(topic, tc.model)

    def model_params(self, topic: str, model: str) -> Any:
        """Typed parameters of ``model`` for ``topic``: defaults, then per-model, then per-topic keys."""
        tc = self.sensors.topics.get(topic, TopicConfig())
        merged = {**self.sensors.defaults.get(model, {}), **tc.params}
        return registry.params_from_mapping(model, merged, f"sensors.topics.{topic}.params")

    def visibility(self, topic: str | None, model: str) -> VisibilityConfig:
        """Effective visibility of a topic of ``model``: per topic, else per model, else the default."""
        tc = self.sensors.topics.get(topic, TopicConfig()) if topic is not None else TopicConfig()
        chosen = tc.visibility or self.sensors.visibility.get(model) or VisibilityConfig()
        if chosen.sees is None and model in DEFAULT_SEES:
            chosen = dataclasses.replace(chosen, sees=DEFAULT_SEES[model])
        if chosen.explains_away is None:
            chosen = dataclasses.replace(chosen, explains_away=model in DEFAULT_EXPLAINS_AWAY)
        return chosen

    def source_name(self, topic: str) -> str:
        """Name of the sensor behind ``topic`` in outputs (``/front/scan`` -> ``front_scan``)."""
        tc = self.sensors.topics.get(topic)
        if tc is not None and tc.source:
            return tc.source
        return re.sub(r"[^A-Za-z0-9_]+", "_", topic.strip("/")) or "sensor"

    def to_dict(self) -> dict[str, Any]:
        """Effective configuration as plain data, sensor model defaults filled in."""
        data: dict[str, Any] = to_mapping(self)
        defaults = {name: registry.default_params(name) for name in registry.model_names()}
        for name, params in self.sensors.defaults.items():
            defaults[name] = {**defaults.get(name, {}), **params}
        data["sensors"]["defaults"] = defaults
        data["sensors"]["visibility"] = {
            **data["sensors"]["visibility"],  # models outside the registry keep what the config says
            **{name: to_mapping(self.visibility(None, name)) for name in registry.model_names()},
        }
        data["pose"]["mounts"] = {k: to_mapping(v) for k, v in self.pose.mounts.items()}
        return data


def parse_config(data: Mapping[str, Any] | None, *, origin: str = "<config>") -> PipelineConfig:
    """Validate plain data into a :class:`PipelineConfig`.

    Raises:
        PipelineConfigError: ``origin: key.path: problem``.
    """
    try:
        return from_mapping(PipelineConfig, data or {})
    except PipelineConfigError as err:
        raise PipelineConfigError(f"{origin}: {err}") from None


_LOG_MAGICS = {b"\x89MCAP": "an MCAP log", b"#ROSBAG": "a ROS 1 bag", b"SQLite format 3": "a ROS 2 bag database"}
MAX_PIPELINE_BYTES = 1 << 20
"""Largest pipeline file read (1 MiB); a config is a few kilobytes, a larger file is not one."""


def _read_pipeline_text(p: Path) -> str:
    """The pipeline file as text, or one line saying why it is not a pipeline file."""
    if p.is_dir():
        kind = " (a ROS 2 bag folder?)" if (p / "metadata.yaml").is_file() else ""
        msg = f"{p}: is a folder{kind}, not a pipeline YAML file"
        raise PipelineConfigError(msg)
    try:
        with p.open("rb") as stream:
            raw = stream.read(MAX_PIPELINE_BYTES + 1)
    except OSError as err:
        msg = f"{p}: cannot read pipeline file: {err.strerror or err}"
        raise PipelineConfigError(msg) from err
    for magic, kind in _LOG_MAGICS.items():
        if raw.startswith(magic):
            msg = f"{p}: is {kind}, not a pipeline YAML file (did you swap LOG and --pipeline?)"
            raise PipelineConfigError(msg)
    if len(raw) > MAX_PIPELINE_BYTES:
        msg = f"{p}: larger than {MAX_PIPELINE_BYTES // 1024} KiB, not a pipeline YAML file"
        raise PipelineConfigError(msg)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        msg = f"{p}: not UTF-8 text (byte 0x{raw[err.start]:02x} at offset {err.start}); a pipeline file is UTF-8 YAML"
        raise PipelineConfigError(msg) from err


def load_config(path: Path | str | None = None) -> PipelineConfig:
    """Read and validate a YAML pipeline file; ``None`` gives the built-in defaults.

    Raises:
        PipelineConfigError: unreadable file, invalid YAML (with line), or invalid content.
    """
    if path is None:
        return PipelineConfig()
    p = Path(path)
    text = _read_pipeline_text(p)
    try:
        data = load_yaml(text, origin=str(p))
    except RecursionError as err:
        msg = f"{p}: invalid YAML: nested too deeply"
        raise PipelineConfigError(msg) from err
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark is not None else ""
        msg = f"{p}:{where} invalid YAML: {getattr(err, 'problem', None) or err}"
        raise PipelineConfigError(msg) from err
    if data is not None and not isinstance(data, Mapping):
        msg = f"{p}: expected a mapping at the top level, got {type(data).__name__}"
        raise PipelineConfigError(msg)
    return parse_config(data, origin=str(p))


def dump_config(config: PipelineConfig) -> str:
    """The effective configuration as YAML text."""
    return yaml.safe_dump(config.to_dict(), sort_keys=False, default_flow_style=False)
