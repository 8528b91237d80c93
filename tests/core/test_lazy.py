"""Lazy package attributes (core/lazy.py): loaded on first use, cached, unknown names fail as usual."""

from __future__ import annotations

import sys
import types

import pytest

from fencesctl.core.lazy import lazy_attributes


def test_a_name_loads_its_module_once_and_unknown_names_raise() -> None:
    package = types.ModuleType("fencesctl_lazy_probe")
    package.__path__ = []  # a package, so that importlib can resolve its submodules
    sys.modules["fencesctl_lazy_probe"] = package
    sub = types.ModuleType("fencesctl_lazy_probe.sub")
    sub.VALUE = 42  # type: ignore[attr-defined]
    sys.modules["fencesctl_lazy_probe.sub"] = sub
    try:
        attribute = lazy_attributes("fencesctl_lazy_probe", {"VALUE": "sub"})
        assert attribute("VALUE") == 42
        assert package.__dict__["VALUE"] == 42  # cached: the next access does not come back here
        with pytest.raises(AttributeError, match="'fencesctl_lazy_probe' has no attribute 'OTHER'"):
            attribute("OTHER")
    finally:
        del sys.modules["fencesctl_lazy_probe"], sys.modules["fencesctl_lazy_probe.sub"]


def test_the_real_packages_resolve_every_listed_name() -> None:
    import fencesctl.coarsening
    import fencesctl.core
    import fencesctl.functions

    for package in (fencesctl.core, fencesctl.functions, fencesctl.coarsening):
        for name in package.__all__:
            assert getattr(package, name) is not None, (package.__name__, name)
