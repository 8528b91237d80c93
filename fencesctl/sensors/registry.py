"""Registry of sensor models: a new model is one module plus one :func:`register_model` call.

The built-in models (``"lidar"``, ``"ultrasonic"``) register themselves when
:mod:`fencesctl.sensors` is imported, which happens before this module can be used. The
registry is the one piece of module state in the package; it holds factories only, no data.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from fencesctl.core.errors import PipelineConfigError
from fencesctl.sensors.base import SensorModel, params_of_type, params_to_mapping


@dataclass(frozen=True)
class ModelEntry:
    """A registered model: its factory and the parameter dataclass the factory takes."""

    name: str
    factory: Callable[[Any], SensorModel[Any]]
    params_type: type[Any]


_MODELS: dict[str, ModelEntry] = {}


def register_model(name: str, factory: Callable[[Any], SensorModel[Any]], params_type: type[Any]) -> None:
    """Make a model available under ``name`` for configs and :func:`get_model`.

    Args:
        name: registry name used in pipeline configs (``model: lidar``).
        factory: builds the model from an instance of ``params_type``.
        params_type: frozen dataclass of the model parameters; every field needs a default.

    Raises:
        ValueError: if ``name`` is already taken by a different factory.
    """
    entry = ModelEntry(name, factory, params_type)
    known = _MODELS.get(name)
    if known is not None and (known.factory is not factory or known.params_type is not params_type):
        msg = f"sensor model {name!r} is already registered by {known.factory!r}"
        raise ValueError(msg)
    _MODELS[name] = entry


def unregister_model(name: str) -> None:
    """Remove model ``name`` from the registry (plug-in tests); unknown names are ignored."""
    _MODELS.pop(name, None)


def model_names() -> tuple[str, ...]:
    """Names of all registered models, sorted."""
    return tuple(sorted(_MODELS))


def _entry(name: str, path: str) -> ModelEntry:
    try:
        return _MODELS[name]
    except KeyError:
        msg = f"{path}: unknown sensor model {name!r} (known: {', '.join(model_names())})"
        raise PipelineConfigError(msg) from None


def params_from_mapping(name: str, mapping: Mapping[str, Any] | None = None, path: str = "sensors") -> Any:
    """Typed parameters of model ``name`` from a plain mapping (YAML), unknown keys rejected.

    Args:
        name: registry name of the model.
        mapping: parameter keys; ``None`` or empty gives the defaults.
        path: key path of ``mapping`` in the config (e.g. ``"sensors./scan"``) for messages.

    Raises:
        PipelineConfigError: unknown model, unknown key or bad value, naming ``path.key``.
    """
    entry = _entry(name, path)
    return params_of_type(entry.params_type, mapping or {}, path)


def default_params(name: str) -> dict[str, Any]:
    """The default parameters of model ``name`` as a plain dict (for ``fencesctl pipeline show``).

    Raises:
        PipelineConfigError: for an unknown model.
    """
    return params_to_mapping(_entry(name, "sensors").params_type())


def get_model(
    name: str, params: Mapping[str, Any] | object | None = None, *, path: str = "sensors"
) -> SensorModel[Any]:
    """Build model ``name`` from a parameter mapping or an instance of its parameter dataclass.

    Args:
        name: registry name (``"lidar"``, ``"ultrasonic"``, ...).
        params: a mapping (validated by :func:`params_from_mapping`), an instance of the
            model's parameter dataclass, or ``None`` for the defaults.
        path: key path for error messages.

    Raises:
        PipelineConfigError: unknown model, or invalid parameters naming the key.
    """
    entry = _entry(name, path)
    if params is None or isinstance(params, Mapping):
        typed = params_of_type(entry.params_type, params or {}, path)
    elif isinstance(params, entry.params_type):
        typed = params
    else:
        msg = f"{path}: parameters of model {name!r} must be a mapping or {entry.params_type.__name__}, got {type(params).__name__}"
        raise PipelineConfigError(msg)
    return entry.factory(typed)
