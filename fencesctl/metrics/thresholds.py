"""``--fail-if`` conditions on metrics: parsing and evaluation.

A condition reads ``KEY OP VALUE`` with ``OP`` one of ``>``, ``>=``, ``<``, ``<=``, ``==``,
whitespace allowed around each part, e.g. ``'false_free_ratio > 0.001'`` or
``free_iou<0.8``. It states when a run **fails**: the run fails if the condition holds.
Several conditions are given as repeated options and are independent (any one fails the run).

Evaluation is conservative, because these guard safety metrics in CI: a metric that is NaN
(undefined, e.g. no obstacle was observed) or missing from the results counts as failed.
"""

from __future__ import annotations

import math
import operator
import re
from collections.abc import Callable, Collection, Iterable, Mapping
from dataclasses import dataclass, fields

from fencesctl.core.errors import PipelineConfigError
from fencesctl.metrics.grid import GridMetrics
from fencesctl.metrics.truth import TruthMetrics

METRIC_KEYS: frozenset[str] = frozenset(f.name for f in (*fields(TruthMetrics), *fields(GridMetrics)))
"""Every key :func:`~fencesctl.metrics.truth_metrics` and :func:`~fencesctl.metrics.grid_metrics` report."""

_OPERATORS: dict[str, Callable[[float, float], bool]] = {
    ">=": operator.ge,
    "<=": operator.le,
    "==": operator.eq,
    ">": operator.gt,
    "<": operator.lt,
}
_PATTERN = re.compile(r"^\s*(?P<key>[A-Za-z_][A-Za-z0-9_]*)\s*(?P<op>>=|<=|==|>|<)\s*(?P<value>\S+)\s*$")


@dataclass(frozen=True)
class Threshold:
    """One ``--fail-if`` condition.

    Args:
        key: metric name (one of :data:`METRIC_KEYS` unless parsed with other known keys).
        op: comparison, one of ``>``, ``>=``, ``<``, ``<=``, ``==``.
        value: the bound (finite or ``inf``).
        expr: the expression as given, for messages.
    """

    key: str
    op: str
    value: float
    expr: str

    def holds(self, metric: float) -> bool:
        """Whether the fail condition is met by ``metric`` (NaN always meets it)."""
        if math.isnan(metric):
            return True
        return _OPERATORS[self.op](metric, self.value)


def parse_fail_if(expr: str, *, known_keys: Collection[str] = METRIC_KEYS) -> Threshold:
    """Parse one ``KEY OP VALUE`` condition.

    Args:
        expr: the expression, e.g. ``'false_free_ratio>0.001'``.
        known_keys: metric names that may appear; default every reported metric.

    Raises:
        PipelineConfigError: on a malformed expression, a value that is not a number (or is
            NaN), or an unknown key; the message quotes the expression.
    """
    match = _PATTERN.match(expr)
    if match is None:
        msg = f"--fail-if {expr!r}: expected KEY OP VALUE with OP one of > >= < <= ==, e.g. 'false_free_ratio>0.001'"
        raise PipelineConfigError(msg)
    key, op, text = match.group("key"), match.group("op"), match.group("value")
    try:
        value = float(text)
    except ValueError:
        msg = f"--fail-if {expr!r}: value {text!r} is not a number"
        raise PipelineConfigError(msg) from None
    if math.isnan(value):
        msg = f"--fail-if {expr!r}: the value must not be NaN"
        raise PipelineConfigError(msg)
    if key not in known_keys:
        msg = f"--fail-if {expr!r}: unknown metric key {key!r}; known keys: {', '.join(sorted(known_keys))}"
        raise PipelineConfigError(msg)
    return Threshold(key=key, op=op, value=value, expr=expr.strip())


def parse_fail_ifs(exprs: Iterable[str], *, known_keys: Collection[str] = METRIC_KEYS) -> tuple[Threshold, ...]:
    """Parse repeated ``--fail-if`` options (see :func:`parse_fail_if`)."""
    return tuple(parse_fail_if(e, known_keys=known_keys) for e in exprs)


def failed(metrics: Mapping[str, float], thresholds: Iterable[Threshold]) -> list[str]:
    """Describe every condition that fails the run, in the order given.

    Args:
        metrics: reported metrics, e.g. ``TruthMetrics.as_dict()`` merged with ``GridMetrics.as_dict()``.
        thresholds: parsed conditions.

    Returns:
        One line per failed condition, e.g. ``"false_free_ratio = 0.0023 > 0.001"``; a NaN or
        missing metric fails with a line saying so. Empty when the run passes.
    """
    out: list[str] = []
    for t in thresholds:
        if t.key not in metrics:
            out.append(f"{t.key} is missing from the metrics (fail-if {t.expr!r})")
            continue
        metric = float(metrics[t.key])
        if math.isnan(metric):
            out.append(f"{t.key} is NaN (undefined) (fail-if {t.expr!r})")
        elif t.holds(metric):
            out.append(f"{t.key} = {metric:.6g} {t.op} {t.value:.6g}")
    return out
