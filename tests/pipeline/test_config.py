"""Pipeline configs: defaults, shipped files, and errors that name the key path."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from fencesctl.cli.app import app
from fencesctl.core import PipelineConfigError
from fencesctl.pipeline.config import PIPELINES_DIR, PipelineConfig, dump_config, load_config, parse_config

SHIPPED = sorted(PIPELINES_DIR.glob("*.yaml"))


def test_defaults_round_trip_through_yaml() -> None:
    cfg = PipelineConfig()
    again = parse_config(yaml.safe_load(dump_config(cfg)))
    assert again.to_dict() == cfg.to_dict()
    assert again.model_params("/scan", "lidar") == cfg.model_params("/scan", "lidar")
    assert cfg.grid.resolution_m == 0.1
    assert cfg.extraction.method == "refined"


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_pipelines_are_valid(path: Path) -> None:
    load_config(path)


def test_at_least_default_is_shipped() -> None:
    assert "default" in {p.stem for p in SHIPPED}


@pytest.mark.parametrize(
    ("data", "key"),
    [
        ({"grid": {"resolution": 0.1}}, "grid.resolution"),
        ({"grid": {"resolution_m": 0}}, "grid.resolution_m"),
        ({"extraction": {"p_free": 0.6}}, "extraction.p_free"),
        ({"extraction": {"method": "best"}}, "extraction.method"),
        ({"fusion": {"clamp_max_p": 1.5}}, "fusion.clamp_max_p"),
        ({"sensors": {"defaults": {"lidar": {"nope": 1}}}}, "sensors.defaults.lidar.nope"),
        ({"sensors": {"topics": {"/scan": {"model": "radar"}}}}, "sensors.topics./scan"),
        ({"pose": {"source": "gps"}}, "pose.source"),
        ({"run": {"extract_every_s": -1}}, "run.extract_every_s"),
        ({"version": 2}, "version"),
        ({"outputs": {"png": "yes"}}, "outputs.png"),
    ],
)
def test_errors_name_key_path(data: dict[str, object], key: str) -> None:
    with pytest.raises(PipelineConfigError) as info:
        parse_config(data, origin="x.yaml")
    assert str(info.value).startswith(f"x.yaml: {key}")


def test_topic_params_merge_over_model_defaults() -> None:
    cfg = parse_config(
        {
            "sensors": {
                "defaults": {"lidar": {"free_certainty": 0.6, "range_sigma_m": 0.05}},
                "topics": {"/scan": {"model": "lidar", "params": {"free_certainty": 0.5}}},
            }
        }
    )
    params = cfg.model_params("/scan", "lidar")
    assert params.free_certainty == 0.5
    assert params.range_sigma_m == 0.05
    assert cfg.source_name("/front/scan") == "front_scan"


def test_cli_show_and_validate(tmp_path: Path) -> None:
    runner = CliRunner()
    shown = runner.invoke(app, ["pipeline", "show"])
    assert shown.exit_code == 0
    assert yaml.safe_load(shown.stdout)["extraction"]["p_free"] == 0.3
    bad = tmp_path / "bad.yaml"
    bad.write_text("extraction:\n  p_occupied: 0.4\n")
    res = runner.invoke(app, ["pipeline", "validate", str(bad)])
    assert res.exit_code == 1
    assert "extraction.p_occupied" in res.stderr
    assert "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    good = runner.invoke(app, ["pipeline", "validate", str(PIPELINES_DIR / "default.yaml"), "--json"])
    assert good.exit_code == 0
    assert '"valid": true' in good.stdout


def test_visibility_defaults_and_overrides() -> None:
    from fencesctl.pipeline.config import VisibilityConfig

    cfg = parse_config(
        {
            "sensors": {
                "visibility": {"ultrasonic": {"clears": False}},
                "topics": {"/front": {"visibility": {"sees": ["tall", "glass"], "marks": False}}},
            }
        }
    )
    assert cfg.visibility("/scan", "lidar") == VisibilityConfig(("tall",), True, True, False)
    assert cfg.visibility("/us", "ultrasonic") == VisibilityConfig(("low", "tall"), False, True, True)
    assert cfg.visibility("/front", "lidar") == VisibilityConfig(("tall", "glass"), True, False, False)
    assert cfg.visibility("/radar", "radar").sees is None  # an unknown model sees every layer
    assert cfg.visibility("/radar", "radar").explains_away is False
    off = parse_config({"sensors": {"visibility": {"ultrasonic": {"explains_away": False}}}})
    assert off.visibility("/us", "ultrasonic").explains_away is False
    shown = parse_config({}).to_dict()["sensors"]["visibility"]  # what `pipeline show` prints: defaults filled in
    assert shown["ultrasonic"] == {"sees": ["low", "tall"], "clears": True, "marks": True, "explains_away": True}
    assert shown["lidar"]["explains_away"] is False
    assert parse_config(off.to_dict()).visibility("/us", "ultrasonic").explains_away is False
    radar = parse_config({"sensors": {"visibility": {"radar": {"sees": ["tall"], "clears": False}}}})
    assert radar.to_dict()["sensors"]["visibility"]["radar"]["clears"] is False  # not dropped by the filling in
    with pytest.raises(PipelineConfigError, match="explains_away"):
        parse_config({"sensors": {"visibility": {"ultrasonic": {"explains_away": "yes"}}}})
    with pytest.raises(PipelineConfigError, match=r"sensors\.visibility\.lidar\.see"):
        parse_config({"sensors": {"visibility": {"lidar": {"see": ["tall"]}}}})
    with pytest.raises(PipelineConfigError, match="sees"):
        parse_config({"sensors": {"visibility": {"lidar": {"sees": []}}}})
