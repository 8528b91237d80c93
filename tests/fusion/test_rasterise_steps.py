"""The rasteriser's shortcuts give what the plain steps give (``np.unwrap``, both probabilities everywhere)."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import special

from fencesctl.fusion.evidence import free_probability, occupied_probability
from fencesctl.fusion.rasterise import _unwrap, band_probability, free_certainty, lattice_window, rasterise_into
from fencesctl.io.reader import open_log
from fencesctl.pipeline.config import PIPELINES_DIR, load_config
from fencesctl.pipeline.sensor_stage import SensorStage

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-4 * math.pi, 4 * math.pi), min_size=1, max_size=30))
def test_unwrap_is_numpys(angles: list[float]) -> None:
    a = np.asarray(angles)
    # exact multiples of pi as steps exercise the boundary rule
    for values in (a, np.cumsum(np.round(a) * math.pi / 2)):
        np.testing.assert_array_equal(_unwrap(values), np.unwrap(values))


def test_patch_equals_the_two_passes_combined() -> None:
    """``rasterise_into`` against free and band passes run alone and combined with ``np.where`` over every cell."""
    config = load_config(PIPELINES_DIR / "street.yaml")
    params = config.fusion
    with open_log(SAMPLES / "street.mcap") as source:
        sets = list(itertools.islice(SensorStage(source, config), 60))
    kinds = {f.source for f in sets}
    assert len(kinds) > 2  # LiDAR and several ultrasonic sensors
    for fences in sets:
        window = lattice_window(fences, config.grid.resolution_m, params, fences.frame_id)
        assert window is not None
        spec = window[2]
        logodds, observed = rasterise_into(fences, spec, params)
        certainty, free = free_certainty(fences, spec, params)
        band, reach = band_probability(fences, spec, params)
        want_p = np.where(
            band > 0.5, occupied_probability(2.0 * (band - 0.5), params), free_probability(certainty, params)
        )
        want_p32 = np.clip(want_p, params.reading_min_p, params.reading_max_p).astype(np.float32)
        want = np.where(free | reach, special.logit(want_p32), np.float32(0.0))
        np.testing.assert_array_equal(observed, free | reach)
        np.testing.assert_array_equal(logodds, want)
