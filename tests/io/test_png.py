"""PNG quick-looks decode to the same pixels with OpenCV."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from fencesctl.core import OutputError
from fencesctl.io.png import write_png


def test_grey_round_trip(tmp_path: Path) -> None:
    image = np.arange(12 * 7, dtype=np.uint8).reshape(12, 7) * 3
    path = tmp_path / "grey.png"
    write_png(path, image)
    back = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert back is not None
    assert back.dtype == np.uint8
    np.testing.assert_array_equal(back, image)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_rgb_round_trip_channel_order(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    image = rng.integers(0, 256, size=(5, 9, 3), dtype=np.uint8)
    image[0, 0] = (255, 0, 0)  # pure red in RGB
    path = tmp_path / "rgb.png"
    write_png(path, image)
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    assert bgr is not None
    assert tuple(bgr[0, 0]) == (0, 0, 255)
    np.testing.assert_array_equal(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), image)


@pytest.mark.parametrize(
    "image",
    [np.zeros((4, 4), np.float32), np.zeros((4, 4, 4), np.uint8), np.zeros((4,), np.uint8), np.zeros((0, 3), np.uint8)],
)
def test_rejects_bad_images(tmp_path: Path, image: np.ndarray) -> None:
    with pytest.raises(OutputError, match=r"x\.png"):
        write_png(tmp_path / "x.png", image)
    assert list(tmp_path.iterdir()) == []


def test_non_contiguous_view(tmp_path: Path) -> None:
    base = np.arange(6 * 8, dtype=np.uint8).reshape(6, 8)
    view = base[::-1, ::2]  # e.g. a grid flipped to show +y up
    write_png(tmp_path / "v.png", view)
    np.testing.assert_array_equal(cv2.imread(str(tmp_path / "v.png"), cv2.IMREAD_UNCHANGED), view)
