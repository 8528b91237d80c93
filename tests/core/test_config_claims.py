"""A config that validates can run (issue 17): sizes are bounded (item 8), duplicate keys refused (item 10)."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from fencesctl.core.config import SIZE_BOUNDS, load_yaml
from fencesctl.core.errors import PipelineConfigError
from fencesctl.extraction.params import ExtractionParams
from fencesctl.fusion.params import FusionParams
from fencesctl.pipeline.config import GridConfig, PipelineConfig, load_config, parse_config
from fencesctl.sensors.lidar import LidarParams
from fencesctl.sensors.ultrasonic import UltrasonicParams

CLASSES = {c.__name__: c for c in (GridConfig, FusionParams, ExtractionParams, LidarParams, UltrasonicParams)}


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "p.yaml"
    path.write_text(text, encoding="utf-8")
    return path


# -- item 8: sizes the run allocates from are bounded by the validator ---------------------


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("grid:\n  resolution_m: 1.0e-7\n", "grid.resolution_m"),
        ("grid:\n  tile_cells: 1000000000\n", "grid.tile_cells"),
        ("grid:\n  resolution_m: 1000.0\n", "grid.resolution_m"),
        ("sensors:\n  defaults:\n    ultrasonic:\n      angle_step_deg: 1.0e-9\n", "angle_step_deg"),
        ("fusion:\n  band_cutoff_sigmas: 1000000.0\n", "fusion.band_cutoff_sigmas"),
    ],
)
def test_sizes_that_cannot_be_allocated_do_not_validate(tmp_path: Path, text: str, key: str) -> None:
    with pytest.raises(PipelineConfigError, match=rf"p\.yaml: .*{key}: got .*expected"):
        load_config(write(tmp_path, text))


def test_bounds_are_inclusive_and_the_defaults_lie_inside() -> None:
    load_config_text = "grid:\n  resolution_m: 0.005\n  tile_cells: 4096\n"
    assert load_yaml(load_config_text) == {"grid": {"resolution_m": 0.005, "tile_cells": 4096}}
    for (cls_name, name), bound in SIZE_BOUNDS.items():
        cls = CLASSES[cls_name]
        default = getattr(cls(), name)
        assert default is None or bound.lo <= default <= bound.hi, (cls_name, name)
    assert PipelineConfig().grid.resolution_m == 0.1


@given(st.floats(min_value=1e-9, max_value=1e3))
def test_resolution_is_accepted_exactly_inside_its_bound(resolution_m: float) -> None:
    bound = SIZE_BOUNDS["GridConfig", "resolution_m"]
    if bound.lo <= resolution_m <= bound.hi:
        assert parse_config({"grid": {"resolution_m": resolution_m}}).grid.resolution_m == resolution_m
    else:
        with pytest.raises(PipelineConfigError, match=r"grid\.resolution_m"):
            parse_config({"grid": {"resolution_m": resolution_m}})


# -- item 10: duplicate keys ---------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "grid:\n  resolution_m: 0.2\n  tile_cells: 64\n  resolution_m: 0.05\n",
            r"grid\.resolution_m: duplicate key at line 4 \(first at line 2\)",
        ),
        ("version: 1\ngrid: {}\nversion: 1\n", r": version: duplicate key at line 3 \(first at line 1\)"),
        (
            "sensors:\n  topics:\n    /scan:\n      model: lidar\n    /scan:\n      enabled: false\n",
            r"sensors\.topics\./scan: duplicate key at line 5",
        ),
        ("grid: {resolution_m: 0.2, resolution_m: 0.3}\n", r"grid\.resolution_m: duplicate key at line 1"),
        ("pose:\n  tf_topics:\n    - /tf\n    - {a: 1, a: 2}\n", r"pose\.tf_topics\[1\]\.a: duplicate key"),
    ],
)
def test_duplicate_keys_are_refused_with_their_key_path(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(PipelineConfigError, match=message):
        load_config(write(tmp_path, text))


def test_distinct_keys_and_merge_keys_are_fine(tmp_path: Path) -> None:
    text = "grid: &g\n  resolution_m: 0.2\nfusion:\n  clamp_min_p: 0.2\n"
    assert load_config(write(tmp_path, text)).grid.resolution_m == 0.2
    merged = load_yaml("base: &b {x: 1}\nother:\n  <<: *b\n  y: 2\n")
    assert merged["other"] == {"x": 1, "y": 2}
    assert load_yaml("1: a\n'1': b\n") == {1: "a", "1": "b"}  # an int and a string key are two keys
