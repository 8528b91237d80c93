"""Package attributes that load their module on first use (PEP 562), so that importing a package is light.

A package lists ``name -> submodule`` and sets ``__getattr__ = lazy_attributes(__name__, table)``;
``from package import name`` then imports only the submodule that defines ``name`` (and caches
it in the package). The package keeps the same names under ``if TYPE_CHECKING:`` imports, so
type checkers see them as before. Used where a command's ``--help`` or the error types must not
pull in numpy, OpenCV or shapely.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from typing import Any


def lazy_attributes(package: str, table: Mapping[str, str]) -> Callable[[str], Any]:
    """A module ``__getattr__`` for ``package`` that imports ``package.<table[name]>`` on first use of ``name``."""

    def attribute(name: str) -> Any:
        module = table.get(name)
        if module is None:
            msg = f"module {package!r} has no attribute {name!r}"
            raise AttributeError(msg)
        value = getattr(importlib.import_module(f"{package}.{module}"), name)
        setattr(sys.modules[package], name, value)
        return value

    return attribute
