"""The pipeline config imports no fusion, extraction or log-reading machinery; the lazy packages still export every name."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

NOT_FOR_A_CONFIG = (
    "scipy.ndimage",
    "scipy.spatial",
    "pyarrow",
    "numba",
    "mcap",
    "rosbags.highlevel",
    "fencesctl.io.reader",
    "fencesctl.fusion.rasterise",
    "fencesctl.fusion.tiled_grid",
    "fencesctl.extraction.extractor",
)


def test_reading_a_pipeline_config_imports_no_fusion_extraction_or_reader() -> None:
    code = (
        "import sys\n"
        "from fencesctl.pipeline.config import load_config\n"
        "load_config(None)\n"
        f"print(sorted(m for m in {NOT_FOR_A_CONFIG!r} if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


@pytest.mark.parametrize("package", ["fencesctl.extraction", "fencesctl.fusion"])
def test_every_exported_name_resolves(package: str) -> None:
    module = importlib.import_module(package)
    table = module._LAZY
    assert set(table) == set(module.__all__)
    for name in module.__all__:
        assert getattr(module, name) is getattr(importlib.import_module(f"{package}.{table[name]}"), name)
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        module.nothing  # noqa: B018
