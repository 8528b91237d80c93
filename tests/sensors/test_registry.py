"""Registry and typed parameters: one name per model, unknown keys rejected with their path."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from fencesctl.core import Fences, PipelineConfigError
from fencesctl.sensors import (
    Conversion,
    LidarModel,
    LidarParams,
    SensorModel,
    UltrasonicModel,
    UltrasonicParams,
    default_params,
    get_model,
    model_names,
    params_from_mapping,
    register_model,
    unregister_model,
)
from fencesctl.sensors.base import require


def test_builtin_models_are_registered_and_follow_the_protocol() -> None:
    assert {"lidar", "ultrasonic"} <= set(model_names())
    assert list(model_names()) == sorted(model_names())
    lidar = get_model("lidar")
    assert isinstance(lidar, LidarModel)
    assert isinstance(lidar, SensorModel)
    us = get_model("ultrasonic", UltrasonicParams(free_certainty=0.5))
    assert isinstance(us, UltrasonicModel)
    assert us.params.free_certainty == 0.5
    assert us.name == "ultrasonic"


@pytest.mark.parametrize("name", ["lidar", "ultrasonic"])
def test_defaults_round_trip(name: str) -> None:
    defaults = default_params(name)
    params = params_from_mapping(name, defaults)
    assert params == params_from_mapping(name, None)
    assert default_params(name) == defaults
    assert all(not isinstance(v, dict) for v in defaults.values())


def test_documented_defaults() -> None:
    assert default_params("ultrasonic")["free_certainty"] == 0.7
    assert default_params("ultrasonic")["obstacle_certainty"] == 0.5
    assert default_params("ultrasonic")["normalisation"] == "db"
    assert default_params("lidar")["breakpoint_lambda_deg"] == 10.0


@pytest.mark.parametrize(
    ("name", "mapping", "message"),
    [
        ("lidar", {"max_range": 10}, r"^sensors\./scan\.max_range: unknown key"),
        ("lidar", {"free_certainty": "high"}, r"^sensors\./scan\.free_certainty: expected a finite number"),
        ("lidar", {"free_certainty": True}, r"^sensors\./scan\.free_certainty: expected a finite number"),
        ("lidar", {"free_certainty": 1.5}, r"^sensors\./scan\.free_certainty: expected a certainty in \[0, 1\]"),
        ("lidar", {"edge_vertices": 1.5}, r"^sensors\./scan\.edge_vertices: expected an integer"),
        ("lidar", {"max_range_m": -3}, r"^sensors\./scan\.max_range_m: expected null or a number > 0"),
        ("lidar", {"max_range_m": float("nan")}, r"^sensors\./scan\.max_range_m: expected a finite number"),
        ("ultrasonic", {"normalisation": "log"}, r"^sensors\./scan\.normalisation: expected one of \['db', 'linear'\]"),
        (
            "ultrasonic",
            {"max_range_m": 1.0, "reference_range_m": 2.0},
            r"^sensors\./scan\.reference_range_m: expected < max_range_m",
        ),
        ("radar", {}, r"^sensors\./scan: unknown sensor model 'radar'"),
    ],
)
def test_bad_parameters_name_the_key(name: str, mapping: dict[str, Any], message: str) -> None:
    with pytest.raises(PipelineConfigError, match=message):
        params_from_mapping(name, mapping, path="sensors./scan")


def test_values_are_coerced_to_the_declared_types() -> None:
    p = params_from_mapping("lidar", {"max_range_m": 30, "vanish_range_m": None, "edge_vertices": 3})
    assert p == LidarParams(max_range_m=30.0, edge_vertices=3)
    assert isinstance(p.max_range_m, float)
    with pytest.raises(PipelineConfigError, match=r"^sensors: expected a mapping"):
        params_from_mapping("lidar", [1, 2])  # type: ignore[arg-type]
    with pytest.raises(PipelineConfigError, match=r"must be a mapping or LidarParams"):
        get_model("lidar", UltrasonicParams())


@dataclass(frozen=True)
class EchoParams:
    gain: float = 1.0

    def __post_init__(self) -> None:
        require(self.gain > 0, "gain", "> 0", self.gain)


class EchoModel:
    name = "echo-test"

    def __init__(self, params: EchoParams) -> None:
        self.params = params

    def field_of_view(self, reading: object) -> np.ndarray:
        return np.zeros((0, 2))

    def existence(self, reading: object, points_m: Any) -> tuple[np.ndarray, np.ndarray]:
        n = np.asarray(points_m).reshape(-1, 2).shape[0]
        return np.zeros(n), np.zeros(n)

    def convert_counted(self, reading: object, *, source: str) -> Conversion:
        return Conversion(Fences.empty(source=source), {})

    def convert(self, reading: object, *, source: str) -> Fences:
        return self.convert_counted(reading, source=source).fences


def test_a_new_model_is_one_module_and_one_name() -> None:
    register_model("echo-test", EchoModel, EchoParams)
    try:
        assert "echo-test" in model_names()
        model = get_model("echo-test", {"gain": 2})
        assert isinstance(model, SensorModel)
        assert isinstance(model, EchoModel)
        assert model.params.gain == 2.0
        assert default_params("echo-test") == {"gain": 1.0}
        with pytest.raises(PipelineConfigError, match=r"^sensors\.gain: expected > 0"):
            get_model("echo-test", {"gain": 0})
        register_model("echo-test", EchoModel, EchoParams)  # same registration again is fine
        with pytest.raises(ValueError, match="already registered"):
            register_model("echo-test", LidarModel, LidarParams)
    finally:
        unregister_model("echo-test")
    assert "echo-test" not in model_names()
