"""PNG quick-looks: encode an 8-bit image with OpenCV and write it atomically."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from fencesctl.core.errors import OutputError
from fencesctl.io.atomic import atomic_path

__all__ = ["write_png"]


def write_png(path: Path | str, image: NDArray[np.uint8]) -> None:
    """Write ``image`` as a lossless PNG.

    Args:
        path: target file.
        image: ``(H, W)`` grey or ``(H, W, 3)`` RGB, uint8. Row 0 is the top of the picture;
            grids (rows along +y) must be flipped by the caller to show +y up.

    Raises:
        OutputError: for another dtype or shape, an encoder failure or a write failure.
    """
    path = Path(path)
    array = np.asarray(image)
    if array.dtype != np.uint8 or not (array.ndim == 2 or (array.ndim == 3 and array.shape[2] == 3)):
        msg = f"{path}: PNG image must be uint8 (H, W) or (H, W, 3) RGB, got {array.dtype} {array.shape}"
        raise OutputError(msg)
    if array.size == 0:
        msg = f"{path}: PNG image is empty ({array.shape})"
        raise OutputError(msg)
    bgr = array if array.ndim == 2 else np.ascontiguousarray(array[:, :, ::-1])  # OpenCV stores BGR
    ok, encoded = cv2.imencode(".png", bgr)
    if not ok:
        msg = f"{path}: OpenCV could not encode the image as PNG"
        raise OutputError(msg)
    try:
        with atomic_path(path) as tmp:
            tmp.write_bytes(encoded.tobytes())
    except OSError as err:
        msg = f"{path}: cannot write PNG: {err}"
        raise OutputError(msg) from err
