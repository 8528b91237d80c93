"""Mapping -> dataclass validation with key paths."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import pytest

from fencesctl.core import PipelineConfigError
from fencesctl.core.config import from_mapping, to_mapping


@dataclass(frozen=True)
class Inner:
    resolution_m: float = 0.1
    method: Literal["paper", "refined"] = "refined"
    every_s: float | None = None

    def __post_init__(self) -> None:
        if self.resolution_m <= 0:
            raise PipelineConfigError(f"resolution_m: expected > 0, got {self.resolution_m}")


@dataclass(frozen=True)
class Outer:
    name: str = "x"
    enabled: bool = True
    inner: Inner = field(default_factory=Inner)
    topics: dict[str, Inner] = field(default_factory=dict)


def test_defaults_and_round_trip() -> None:
    cfg = from_mapping(Outer, {"inner": {"resolution_m": 0.2}, "topics": {"/scan": {"method": "paper"}}})
    assert cfg.inner.resolution_m == 0.2
    assert cfg.topics["/scan"].method == "paper"
    assert from_mapping(Outer, to_mapping(cfg)) == cfg


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"inner": {"resolution": 1}}, r"^inner\.resolution: unknown key"),
        ({"inner": {"resolution_m": "x"}}, r"^inner\.resolution_m: expected a finite number"),
        ({"inner": {"method": "best"}}, r"^inner\.method: expected one of \['paper', 'refined'\]"),
        ({"enabled": "yes"}, r"^enabled: expected true or false"),
        ({"topics": {"/scan": {"every_s": "soon"}}}, r"^topics\./scan\.every_s:"),
        ({"inner": {"resolution_m": -1.0}}, r"^inner\.resolution_m: expected > 0"),
        ({"inner": 3}, r"^inner: expected a mapping"),
    ],
)
def test_errors_name_the_key_path(data: dict[str, object], message: str) -> None:
    with pytest.raises(PipelineConfigError, match=message):
        from_mapping(Outer, data)
