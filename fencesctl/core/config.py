"""Mapping -> frozen dataclass, validated once, errors naming the key path.

Config is data: YAML is parsed into plain mappings and turned into frozen dataclasses here.
Unknown keys, wrong types and out-of-range values raise :class:`PipelineConfigError` whose
message starts with the dotted key path (``grid.resolution_m: expected a number > 0, got 'x'``).

Two checks make sure a config that validates can also run:

- :func:`load_yaml` rejects a key given twice in one mapping (plain YAML keeps the last one
  silently), naming the key path and both lines.
- :data:`SIZE_BOUNDS` bounds the sizes from which memory and work are computed (grid
  resolution, tile size, sampling steps): a value outside them is an error naming the key
  path and the reason, checked by :func:`from_mapping` for whichever dataclass holds the field.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, TypeVar

import yaml

from fencesctl.core.errors import PipelineConfigError

T = TypeVar("T")


def _fail(path: str, text: str) -> typing.NoReturn:
    raise PipelineConfigError(f"{path or '<root>'}: {text}")


@dataclass(frozen=True)
class Bound:
    """Closed range ``[lo, hi]`` of a size in a config, with its unit and why it is bounded."""

    lo: float
    hi: float
    unit: str
    why: str


SIZE_BOUNDS: dict[tuple[str, str], Bound] = {
    ("GridConfig", "resolution_m"): Bound(
        0.005,
        10.0,
        "m",
        "below 5 mm one 30 m LiDAR scan covers more than 5e7 cells; above 10 m a cell is larger than what is mapped",
    ),
    ("GridConfig", "tile_cells"): Bound(
        8, 4096, "cells", "a tile is allocated whole: 4096 x 4096 cells is already 64 MiB of float32"
    ),
    ("UltrasonicParams", "angle_step_deg"): Bound(
        0.01, 45.0, "deg", "a finer step gives more than 10^4 vertices per ultrasonic reading"
    ),
    ("UltrasonicParams", "max_chord_error_m"): Bound(
        1e-4, 10.0, "m", "a smaller chord error gives hundreds of thousands of vertices per reading"
    ),
    ("LidarParams", "edge_vertices"): Bound(1, 64, "vertices", "more vertices per obstacle edge add size, not detail"),
    ("FusionParams", "band_cutoff_sigmas"): Bound(
        0.5, 10.0, "sigmas", "beyond 10 sigmas the band's evidence is below float32 precision but still rasterised"
    ),
    ("FusionParams", "min_sigma_cells"): Bound(
        0.05, 50.0, "cells", "the band of every obstacle is rasterised at least this wide"
    ),
}
"""``{(dataclass name, field): Bound}``: sizes a config may set, checked by :func:`from_mapping`."""


def _check_bound(cls: type, name: str, value: Any, path: str) -> None:
    bound = SIZE_BOUNDS.get((cls.__name__, name))
    if bound is None or value is None or isinstance(value, bool) or not isinstance(value, int | float):
        return
    if not bound.lo <= value <= bound.hi:
        _fail(path, f"got {value!r}, expected {bound.lo:g} to {bound.hi:g} {bound.unit} ({bound.why})")


def load_yaml(text: str, origin: str = "<config>") -> Any:
    """Parse YAML text like ``yaml.safe_load``, but refuse a key given twice in one mapping.

    Raises:
        PipelineConfigError: ``origin: key.path: duplicate key at line L (first at line F)``.
        yaml.YAMLError: for text that is not YAML (the caller reports its line).
    """
    node = yaml.compose(text, Loader=yaml.SafeLoader)
    if node is not None:
        _check_duplicate_keys(node, "", origin)
    return yaml.safe_load(text)


def _check_duplicate_keys(node: yaml.Node, path: str, origin: str) -> None:
    if isinstance(node, yaml.MappingNode):
        seen: dict[tuple[str, str], int] = {}
        for key, value in node.value:
            child = path
            if isinstance(key, yaml.ScalarNode):
                child = f"{path}.{key.value}" if path else str(key.value)
                line = key.start_mark.line + 1
                if key.tag != "tag:yaml.org,2002:merge" and (key.tag, key.value) in seen:
                    first = seen[key.tag, key.value]
                    msg = f"{origin}: {child}: duplicate key at line {line} (first at line {first}); give each key once"
                    raise PipelineConfigError(msg)
                seen[key.tag, key.value] = line
            _check_duplicate_keys(value, child, origin)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _check_duplicate_keys(item, f"{path}[{i}]", origin)


def _coerce(value: Any, hint: Any, path: str) -> Any:  # noqa: C901 - one branch per supported type
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if hint is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _coerce(value, arg, path)
            except PipelineConfigError as err:
                errors.append(str(err).split(": ", 1)[-1])
        got = f", got {value!r}"
        if all(e.endswith(got) for e in errors):  # one "got", after every alternative
            _fail(path, " or ".join(e.removesuffix(got) for e in errors) + got)
        _fail(path, " or ".join(errors))
    if origin is typing.Literal:
        if value not in args:
            _fail(path, f"expected one of {list(args)}, got {value!r}")
        return value
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        if not isinstance(value, Mapping):
            _fail(path, f"expected a mapping, got {type(value).__name__} {value!r}")
        return from_mapping(hint, value, path)
    if origin in (dict, Mapping):
        if not isinstance(value, Mapping):
            _fail(path, f"expected a mapping, got {type(value).__name__} {value!r}")
        key_t, val_t = args or (str, Any)
        return {_coerce(k, key_t, path): _coerce(v, val_t, f"{path}.{k}") for k, v in value.items()}
    if origin in (tuple, list):
        if not isinstance(value, list | tuple):
            _fail(path, f"expected a list, got {type(value).__name__} {value!r}")
        item_t = args[0] if args else Any
        return tuple(_coerce(v, item_t, f"{path}[{i}]") for i, v in enumerate(value))
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        try:
            return hint(value)
        except ValueError:
            _fail(path, f"expected one of {[m.value for m in hint]}, got {value!r}")
    if hint is bool:
        if not isinstance(value, bool):
            _fail(path, f"expected true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            _fail(path, f"expected an integer, got {value!r}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(float(value)):
            _fail(path, f"expected a finite number, got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            _fail(path, f"expected a string, got {value!r}")
        return value
    return value


def from_mapping(cls: type[T], data: Mapping[str, Any] | None, path: str = "") -> T:
    """Build dataclass ``cls`` from ``data``, rejecting unknown keys; missing keys take defaults.

    The dataclass's own ``__post_init__`` validation errors are re-raised as
    :class:`PipelineConfigError` prefixed with ``path``.
    """
    if not dataclasses.is_dataclass(cls):
        msg = f"{cls!r} is not a dataclass"
        raise TypeError(msg)
    data = data or {}
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        where = f"{path}.{unknown[0]}" if path else str(unknown[0])
        _fail(where, f"unknown key; known keys here: {sorted(fields)}")
    kwargs = {name: _coerce(value, hints[name], f"{path}.{name}" if path else name) for name, value in data.items()}
    for name, value in kwargs.items():
        _check_bound(cls, name, value, f"{path}.{name}" if path else name)
    try:
        return cls(**kwargs)
    except PipelineConfigError as err:
        text = str(err)
        raise PipelineConfigError(text if not path or text.startswith(path) else f"{path}.{text}") from None
    except (ValueError, TypeError) as err:
        _fail(path, str(err))


def to_mapping(obj: Any) -> Any:
    """Dataclass (nested) -> plain YAML-able data; enums become their values, tuples lists."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_mapping(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.init}
    if isinstance(obj, enum.Enum):
        return obj.value
    if isinstance(obj, Mapping):
        return {str(k): to_mapping(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_mapping(v) for v in obj]
    return obj
