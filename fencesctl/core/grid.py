"""Grid geometry: the one place where metres meet cells.

Convention (used by every grid in fencesctl):

* arrays are indexed ``[row, col]``; ``row`` grows with +y, ``col`` grows with +x of
  ``frame_id`` (so a picture must be flipped vertically to show +y up);
* ``(origin_x_m, origin_y_m)`` is the outer *corner* of cell ``[0, 0]``: cell ``[r, c]``
  covers ``x in [ox + c*res, ox + (c+1)*res)`` and ``y in [oy + r*res, oy + (r+1)*res)``;
* the *centre* of cell ``[r, c]`` is ``(ox + (c + 0.5)*res, oy + (r + 0.5)*res)``;
* continuous cell coordinates (:meth:`GridSpec.to_cell_coords`) put cell centres on integers,
  which is OpenCV's pixel convention: ``u = (x - ox)/res - 0.5`` (column), ``v = (y - oy)/res - 0.5`` (row).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fencesctl.core.errors import FencesValidationError


@dataclass(frozen=True)
class GridSpec:
    """Placement and size of a regular 2D grid in a named frame.

    Args:
        origin_x_m: x of the outer corner of cell ``[0, 0]``, metres.
        origin_y_m: y of the outer corner of cell ``[0, 0]``, metres.
        resolution_m: edge length of a square cell, metres (> 0).
        rows: number of rows (along +y).
        cols: number of columns (along +x).
        frame_id: frame the grid lives in.
    """

    origin_x_m: float
    origin_y_m: float
    resolution_m: float
    rows: int
    cols: int
    frame_id: str = ""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.resolution_m) and self.resolution_m > 0):
            msg = f"GridSpec: resolution_m must be finite and > 0, got {self.resolution_m!r}"
            raise FencesValidationError(msg)
        if not (math.isfinite(self.origin_x_m) and math.isfinite(self.origin_y_m)):
            msg = f"GridSpec: origin must be finite, got ({self.origin_x_m!r}, {self.origin_y_m!r})"
            raise FencesValidationError(msg)
        if self.rows < 0 or self.cols < 0:
            msg = f"GridSpec: rows and cols must be >= 0, got {self.rows} x {self.cols}"
            raise FencesValidationError(msg)

    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, cols)``, the shape of arrays on this grid."""
        return (self.rows, self.cols)

    @property
    def extent_m(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the grid's outer edges, metres."""
        return (
            self.origin_x_m,
            self.origin_x_m + self.cols * self.resolution_m,
            self.origin_y_m,
            self.origin_y_m + self.rows * self.resolution_m,
        )

    def to_cell_coords(self, points: ArrayLike) -> NDArray[np.float64]:
        """``(N, 2)`` metres -> ``(N, 2)`` continuous ``(col, row)`` with centres on integers."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        out = np.empty_like(p)
        out[:, 0] = (p[:, 0] - self.origin_x_m) / self.resolution_m - 0.5
        out[:, 1] = (p[:, 1] - self.origin_y_m) / self.resolution_m - 0.5
        return out

    def from_cell_coords(self, cells: ArrayLike) -> NDArray[np.float64]:
        """Inverse of :meth:`to_cell_coords`: continuous ``(col, row)`` -> metres."""
        c = np.asarray(cells, dtype=np.float64).reshape(-1, 2)
        out = np.empty_like(c)
        out[:, 0] = (c[:, 0] + 0.5) * self.resolution_m + self.origin_x_m
        out[:, 1] = (c[:, 1] + 0.5) * self.resolution_m + self.origin_y_m
        return out

    def cell_of(self, points: ArrayLike) -> NDArray[np.int64]:
        """``(N, 2)`` metres -> ``(N, 2)`` integer ``(row, col)`` of the cell containing each point."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        col = np.floor((p[:, 0] - self.origin_x_m) / self.resolution_m)
        row = np.floor((p[:, 1] - self.origin_y_m) / self.resolution_m)
        return np.column_stack([row, col]).astype(np.int64)

    def cell_centres(self, rows: ArrayLike, cols: ArrayLike) -> NDArray[np.float64]:
        """Centres in metres, ``(N, 2)`` ``(x, y)``, of cells ``[rows, cols]``."""
        r = np.asarray(rows, dtype=np.float64).reshape(-1)
        c = np.asarray(cols, dtype=np.float64).reshape(-1)
        return np.column_stack(
            [self.origin_x_m + (c + 0.5) * self.resolution_m, self.origin_y_m + (r + 0.5) * self.resolution_m]
        )

    def contains(self, rows: ArrayLike, cols: ArrayLike) -> NDArray[np.bool_]:
        """Whether integer cells lie inside the grid."""
        r = np.asarray(rows)
        c = np.asarray(cols)
        return np.asarray((r >= 0) & (r < self.rows) & (c >= 0) & (c < self.cols))

    @classmethod
    def covering(
        cls, x_min: float, y_min: float, x_max: float, y_max: float, resolution_m: float, frame_id: str = ""
    ) -> GridSpec:
        """Smallest grid aligned to multiples of ``resolution_m`` that covers the box."""
        ox = math.floor(x_min / resolution_m) * resolution_m
        oy = math.floor(y_min / resolution_m) * resolution_m
        cols = max(1, math.ceil((x_max - ox) / resolution_m))
        rows = max(1, math.ceil((y_max - oy) / resolution_m))
        return cls(ox, oy, resolution_m, rows, cols, frame_id)


def check_probabilities(prob: ArrayLike, who: str, name: str = "prob") -> None:
    """Refuse a grid of occupancy probabilities holding NaN, inf or values outside ``[0, 1]``.

    The one check that extraction and the grid metrics share, so both refuse the same grids.

    Args:
        prob: ``(rows, cols)`` ``P(occ)``.
        who: the caller, first word of the message (``extract``, ``grid_metrics``).
        name: the array's name in the message.

    Raises:
        FencesValidationError: naming the first bad cell ``[row, col]`` and its value.
    """
    p = np.asarray(prob)
    with np.errstate(invalid="ignore"):
        bad = ~np.isfinite(p) | (p < 0.0) | (p > 1.0)
    if np.any(bad):
        r, c = (int(v) for v in np.argwhere(bad)[0])
        n = int(np.count_nonzero(bad))
        msg = (
            f"{who}: grid {name!r} cell [{r}, {c}] is {float(p[r, c])!r}, expected a probability in [0, 1] "
            f"({n} of {p.size} cells are not)"
        )
        raise FencesValidationError(msg)
