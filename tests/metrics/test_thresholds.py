"""Tests of fencesctl.metrics.thresholds: --fail-if parsing and evaluation."""

from __future__ import annotations

import math
import operator

import pytest
from hypothesis import given
from hypothesis import strategies as st

from fencesctl.core.errors import FencesError, PipelineConfigError
from fencesctl.metrics.thresholds import METRIC_KEYS, Threshold, failed, parse_fail_if, parse_fail_ifs


@pytest.mark.parametrize(
    ("expr", "key", "op", "value"),
    [
        ("false_free_ratio>0.001", "false_free_ratio", ">", 0.001),
        ("  free_iou  <  0.8 ", "free_iou", "<", 0.8),
        ("chamfer_m>=1e-1", "chamfer_m", ">=", 0.1),
        ("completeness<=.95", "completeness", "<=", 0.95),
        ("n_free_polygons==0", "n_free_polygons", "==", 0.0),
        ("hausdorff_m > inf", "hausdorff_m", ">", math.inf),
        ("free_iou_vs_grid < -2", "free_iou_vs_grid", "<", -2.0),
    ],
)
def test_parse_each_operator(expr: str, key: str, op: str, value: float) -> None:
    t = parse_fail_if(expr)
    assert (t.key, t.op, t.value) == (key, op, value)
    assert t.expr == expr.strip()


@pytest.mark.parametrize(
    ("expr", "match"),
    [
        ("free_iou", "expected KEY OP VALUE"),
        ("free_iou=>0.1", "expected KEY OP VALUE"),
        ("free_iou = 0.1", "expected KEY OP VALUE"),
        ("free_iou > 0.1 0.2", "expected KEY OP VALUE"),
        ("> 0.1", "expected KEY OP VALUE"),
        ("", "expected KEY OP VALUE"),
        ("free_iou > abc", "value 'abc' is not a number"),
        ("free_iou > nan", "NaN"),
        ("free_io < 0.5", "unknown metric key 'free_io'"),
    ],
)
def test_bad_expressions_name_the_expression(expr: str, match: str) -> None:
    with pytest.raises(PipelineConfigError, match=match) as info:
        parse_fail_if(expr)
    assert repr(expr) in str(info.value)
    assert isinstance(info.value, FencesError)


def test_known_keys_can_be_extended() -> None:
    assert parse_fail_if("runtime_s > 3", known_keys={"runtime_s"}).key == "runtime_s"
    with pytest.raises(PipelineConfigError, match="known keys: runtime_s"):
        parse_fail_if("free_iou > 3", known_keys={"runtime_s"})


def test_metric_keys_cover_both_metric_sets() -> None:
    assert {"false_free_ratio", "chamfer_m", "sigma_within_2", "free_iou_vs_grid", "grid_bytes"} <= METRIC_KEYS


def test_failed_describes_each_violated_condition_in_order() -> None:
    thresholds = parse_fail_ifs(["false_free_ratio>0.001", "free_iou < 0.8", "completeness <= 0.5"])
    metrics = {"false_free_ratio": 0.0023, "free_iou": 0.9, "completeness": 0.5}
    assert failed(metrics, thresholds) == ["false_free_ratio = 0.0023 > 0.001", "completeness = 0.5 <= 0.5"]
    assert failed({"false_free_ratio": 0.0, "free_iou": 0.95, "completeness": 0.7}, thresholds) == []


def test_nan_and_missing_metrics_fail() -> None:
    thresholds = parse_fail_ifs(["chamfer_m > 0.3", "hausdorff_m > 1"])
    out = failed({"chamfer_m": float("nan")}, thresholds)
    assert len(out) == 2
    assert "chamfer_m is NaN" in out[0]
    assert "'chamfer_m > 0.3'" in out[0]
    assert "hausdorff_m is missing" in out[1]


def test_equality_on_counts() -> None:
    t = parse_fail_if("n_obstacle_polylines == 0")
    assert failed({"n_obstacle_polylines": 0}, [t]) == ["n_obstacle_polylines = 0 == 0"]
    assert failed({"n_obstacle_polylines": 3}, [t]) == []


OPS = {">": operator.gt, ">=": operator.ge, "<": operator.lt, "<=": operator.le, "==": operator.eq}
finite = st.floats(allow_nan=False, allow_infinity=False, width=32)


@given(st.sampled_from(sorted(OPS)), finite, finite)
def test_failed_exactly_when_the_condition_holds(op: str, metric: float, bound: float) -> None:
    t = parse_fail_if(f"free_iou {op} {bound!r}")
    assert t.value == bound
    assert bool(failed({"free_iou": metric}, [t])) == OPS[op](metric, bound)
    assert t.holds(metric) == OPS[op](metric, bound)
    assert Threshold("free_iou", op, bound, "x").holds(float("nan"))
