"""Test-wide settings: Hypothesis explores new examples locally and a fixed set in CI."""

from __future__ import annotations

import os

from hypothesis import settings

# Locally every run draws new examples (and finds new bugs); CI (CI=true) replays a fixed,
# derandomised set so that a green run is reproducible.
settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("dev", deadline=None)
settings.load_profile("ci" if os.environ.get("CI") else "dev")
