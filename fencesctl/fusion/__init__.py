"""Grid fusion: rasterise Fences into evidence and fuse it into a tiled Bayesian grid (paper section V)."""

from fencesctl.fusion.logodds import clamp_bounds, decay_factor, expit, logit, update
from fencesctl.fusion.params import FusionParams
from fencesctl.fusion.rasterise import (
    Patch,
    band_probability,
    free_certainty,
    lattice_window,
    rasterise,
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
    "rasterise",
    "rasterise_into",
    "update",
]
