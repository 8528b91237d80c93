"""Where `fencesctl convert` spends its time: reading+decoding vs sensor models vs poses vs writing.

    .venv/bin/python benchmarks/bench_convert.py [LOG ...] [--no-foxglove]

Default log: sample_logs/street.mcap. For each log it runs, in this process, (a) a baseline
pass that only reads and decodes every reading (fencesctl.io.decode.iter_readings) and (b) the
full convert stage into a temporary folder, and prints readings/s and each step's share of
the convert time, plus convert time as a multiple of the read-only baseline.

``--writers N``: also time, on the first N sensor sets of each log, the Foxglove scene update
(columns + compiled field writer) against the SDK's one object per vertex
(``scene_update_sdk``, the baseline), and the Fences CDR builder against rosbags' serialiser,
interleaved, best of 5, in this process; and the scene updates of 50 sets at a time
(``scene_updates``, as the views writer encodes them) against one at a time; prints the ratios
(the bytes are checked equal).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from fencesctl.core.fences import Fences
from fencesctl.io import foxglove
from fencesctl.io.decode import iter_readings
from fencesctl.io.fences_cdr import fences_cdr
from fencesctl.io.fences_mcap import _to_message
from fencesctl.io.reader import open_log
from fencesctl.io.schemas import FENCES_MSGTYPE, typestore
from fencesctl.pipeline import stages
from fencesctl.pipeline.config import PipelineConfig, parse_config
from fencesctl.pipeline.sensor_stage import SensorStage, plan_topics

ROOT = Path(__file__).resolve().parent.parent
_VIEW_BATCH = 50
"""Sets per scene_updates call (the street's views file holds about 45 sets per 256-message hand-over)."""


def read_only(log_path: Path, topics: list[str]) -> tuple[int, float]:
    start = time.perf_counter()
    n = 0
    with open_log(log_path) as log:
        for _ in iter_readings(log, topics):
            n += 1
    return n, time.perf_counter() - start


def _best(fn: Callable[[Fences], bytes], sets: list[Fences]) -> float:
    start = time.perf_counter()
    for fences in sets:
        fn(fences)
    return (time.perf_counter() - start) / max(1, len(sets))


def writers(log_path: Path, n_sets: int, config: PipelineConfig) -> None:
    """Per-set writer costs against their baselines, in this process (see the module docstring)."""
    with open_log(log_path) as log:
        sets = [f for _, f in zip(range(n_sets), SensorStage(log, config), strict=False)]
    store = typestore()
    pairs: dict[str, tuple[Callable[[Fences], bytes], Callable[[Fences], bytes]]] = {
        "scene update": (foxglove.scene_update, foxglove.scene_update_sdk),
        "Fences CDR": (
            lambda f: fences_cdr(f, 0),
            lambda f: bytes(store.serialize_cdr(_to_message(f, 0), FENCES_MSGTYPE)),
        ),
    }
    for name, (fast, base) in pairs.items():
        assert all(fast(f) == base(f) for f in sets), name
        best = [float("inf"), float("inf")]
        for _ in range(5):
            best = [min(best[0], _best(fast, sets)), min(best[1], _best(base, sets))]
        print(
            f"  {name}: {best[0] * 1e6:.1f} us per set against {best[1] * 1e6:.1f} us for the baseline "
            f"= {best[0] / best[1]:.2f}x ({len(sets)} sets, same bytes)"
        )
    # the views writer's way: one scene_updates call for the sets of each hand-over batch
    chunks = [sets[i : i + _VIEW_BATCH] for i in range(0, len(sets), _VIEW_BATCH)]
    assert [b for chunk in chunks for b in foxglove.scene_updates(chunk)] == [foxglove.scene_update(f) for f in sets]
    best = [float("inf"), float("inf")]
    for _ in range(5):
        start = time.perf_counter()
        for chunk in chunks:
            foxglove.scene_updates(chunk)
        batched = (time.perf_counter() - start) / max(1, len(sets))
        best = [min(best[0], batched), min(best[1], _best(foxglove.scene_update, sets))]
    print(
        f"  scene updates {_VIEW_BATCH} sets at a time: {best[0] * 1e6:.1f} us per set against {best[1] * 1e6:.1f} us "
        f"one set at a time = {best[0] / best[1]:.2f}x (same bytes)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("logs", nargs="*", type=Path, default=[ROOT / "sample_logs" / "street.mcap"])
    parser.add_argument("--no-foxglove", action="store_true", help="Write no Foxglove views.")
    parser.add_argument("--writers", type=int, default=0, metavar="N", help="Also time the writers on N sets.")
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
        if args.writers:
            writers(log_path, args.writers, config)
        sys.stdout.flush()


if __name__ == "__main__":
    main()
