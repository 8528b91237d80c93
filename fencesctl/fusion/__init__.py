"""Grid fusion: rasterise Fences into evidence and fuse it into a tiled Bayesian grid (paper section V).

Every name loads its module on first use (PEP 562, :mod:`fencesctl.core.lazy`): the pipeline
config needs only :mod:`fencesctl.fusion.params`, and commands that read a config without fusing
(``info``, ``pipeline``) then import neither scipy, OpenCV nor shapely. The function
``rasterise`` is not among them: import it from :mod:`fencesctl.fusion.rasterise` (once that
submodule is imported, the package attribute of the same name is the submodule).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from fencesctl.core.lazy import lazy_attributes

if TYPE_CHECKING:
    from fencesctl.fusion.logodds import clamp_bounds, decay_factor, expit, logit, update
    from fencesctl.fusion.params import FusionParams
    from fencesctl.fusion.rasterise import (
        Patch,
        band_probability,
        free_certainty,
        lattice_window,
        rasterise_into,
    )
    from fencesctl.fusion.tiled_grid import Tile, TiledGrid

__all__ = [
    "FusionParams",
    "Patch",
    "Tile",
    "TiledGrid",
    "band_probability",
    "clamp_bounds",
    "decay_factor",
    "expit",
    "free_certainty",
    "lattice_window",
    "logit",
    "rasterise_into",
    "update",
]

_LAZY: dict[str, str] = {
    **dict.fromkeys(("clamp_bounds", "decay_factor", "expit", "logit", "update"), "logodds"),
    "FusionParams": "params",
    **dict.fromkeys(("Patch", "band_probability", "free_certainty", "lattice_window", "rasterise_into"), "rasterise"),
    **dict.fromkeys(("Tile", "TiledGrid"), "tiled_grid"),
}

__getattr__ = lazy_attributes(__name__, _LAZY)
