"""Where `fencesctl convert` spends its time: reading+decoding vs sensor models vs poses vs writing.

    .venv/bin/python benchmarks/bench_convert.py [LOG ...] [--no-foxglove]

Default log: sample_logs/street.mcap. For each log it runs, in this process, (a) a baseline
pass that only reads and decodes every reading (fencesctl.io.decode.iter_readings) and (b) the
full convert stage into a temporary folder, and prints readings/s and each step's share of
the convert time, plus convert time as a multiple of the read-only baseline.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from fencesctl.io.decode import iter_readings
from fencesctl.io.reader import open_log
from fencesctl.pipeline import stages
from fencesctl.pipeline.config import parse_config
from fencesctl.pipeline.sensor_stage import plan_topics

ROOT = Path(__file__).resolve().parent.parent


def read_only(log_path: Path, topics: list[str]) -> tuple[int, float]:
    start = time.perf_counter()
    n = 0
    with open_log(log_path) as log:
        for _ in iter_readings(log, topics):
            n += 1
    return n, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("logs", nargs="*", type=Path, default=[ROOT / "sample_logs" / "street.mcap"])
    parser.add_argument("--no-foxglove", action="store_true", help="Write no Foxglove views.")
    args = parser.parse_args()
    config = parse_config({"outputs": {"foxglove": not args.no_foxglove}})
    for log_path in args.logs:
        with open_log(log_path) as log:
            topics = [p.topic for p in plan_topics(log, config)]
        n, base_s = read_only(log_path, topics)
        with tempfile.TemporaryDirectory() as tmp:
            summary = stages.convert(log_path, Path(tmp), config)
        secs = summary["seconds"]
        total = secs["total"]
        print(f"{log_path.name}: {n} readings on {len(topics)} topics, foxglove={not args.no_foxglove}")
        print(f"  read+decode only (baseline): {base_s:.2f} s, {n / base_s:.0f} readings/s")
        print(f"  convert: {total:.2f} s, {n / total:.0f} readings/s = {total / base_s:.1f}x the baseline")
        for step in ("read_decode", "poses", "models", "write"):
            value = secs.get(step, 0.0)
            print(f"    {step:12s} {value:7.2f} s  {100 * value / total:5.1f} %")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
