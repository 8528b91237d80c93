#!/usr/bin/env python3
"""Regenerate the sample logs of this folder, byte for byte (see README.md).

    .venv/bin/python sample_logs/make_samples.py [--check]

Each log is what ``fencesctl simulate`` writes for the listed arguments; ``--check`` rebuilds
them in a temporary folder and reports whether every file is identical to the committed one.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from fencesctl.pipeline.simulate import SimulationConfig, simulate_log

HERE = Path(__file__).resolve().parent

SAMPLES: list[tuple[str, str, SimulationConfig]] = [
    # (output name, format, configuration); fencesctl simulate SCENARIO -o NAME --seed S --duration D
    ("street.mcap", "mcap", SimulationConfig("street", seed=1, duration_s=30.0)),
    ("car_park.bag", "ros1", SimulationConfig("car_park", seed=2, duration_s=20.0)),
    ("indoor", "ros2", SimulationConfig("indoor", seed=3, duration_s=20.0)),
    ("parking.mcap", "mcap", SimulationConfig("parking", seed=4, duration_s=65.5)),
]


def build(folder: Path) -> None:
    """Write every sample log into ``folder``."""
    for name, fmt, config in SAMPLES:
        summary = simulate_log(config, folder / name, fmt)
        print(f"{name}: {summary.messages} messages, {summary.duration_s:.1f} s, {summary.bytes} bytes")


def main() -> int:
    """Build (or check) the samples; exit status 1 if a check finds a difference."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare a fresh build with the committed logs")
    args = parser.parse_args()
    if not args.check:
        build(HERE)
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        build(Path(tmp))
        same = True
        for name, _, _ in SAMPLES:
            fresh, kept = Path(tmp) / name, HERE / name
            files = sorted(p.relative_to(fresh) for p in fresh.rglob("*")) if fresh.is_dir() else [Path()]
            for rel in files:
                equal = (kept / rel).is_file() and (fresh / rel).read_bytes() == (kept / rel).read_bytes()
                print(f"{kept / rel}: {'identical' if equal else 'DIFFERENT'}")
                same &= equal
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
