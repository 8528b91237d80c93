"""What `fencesctl batch` costs and gains over running `fencesctl run` log by log.

    .venv/bin/python benchmarks/bench_batch.py [--logs 12] [--duration 5] [--metrics truth] [--no-dask]

Simulates ``--logs`` logs (default 12) cycling through the scenarios street, car_park, indoor
and the formats MCAP, ROS 1 and ROS 2 (every scenario in every format, different seeds), then
measures in this process, on the same logs and the same default pipeline:

* baseline: ``fencesctl.pipeline.stages.run`` on each log in turn (what a shell loop over
  ``fencesctl run`` does, minus its interpreter start-up);
* ``batch`` in this process (``--workers 1``);
* ``batch`` on a local process pool of 1 and of 2 workers (fresh ``spawn`` processes);
* ``batch`` on a ``dask.distributed`` LocalCluster of 2 single-threaded worker processes
  (started inside the timing, as ``--scheduler dask-local`` does).

Printed per executor: wall seconds, speed-up (baseline wall / wall), CPU seconds (this
process and its finished child processes, so pool and Dask workers count once they exit) and
the CPU overhead per log, ``(cpu - baseline cpu) / logs``: what each log costs beyond its plain
run (start-up and imports of the workers, pickling, the resume stamp, the rename). CPU time
hardly depends on the load of a shared machine; wall time does, so the baseline is run before
and after the executors and both are printed. Read the ratios, not the times.
"""

from __future__ import annotations

import argparse
import resource
import shutil
import tempfile
import time
from pathlib import Path

from fencesctl.pipeline import batch, stages
from fencesctl.pipeline.batch_task import LogResult
from fencesctl.pipeline.config import PipelineConfig
from fencesctl.pipeline.simulate import SimulationConfig, simulate_log

SCENARIOS = ("street", "car_park", "indoor")
FORMATS = (("mcap", ".mcap"), ("ros1", ".bag"), ("ros2", ""))


def make_logs(root: Path, n: int, duration_s: float) -> list[Path]:
    paths = []
    for i in range(n):
        scenario = SCENARIOS[i % 3]
        fmt, suffix = FORMATS[(i // 3) % 3]
        path = root / f"{i:02d}_{scenario}_{fmt}{suffix}"
        simulate_log(SimulationConfig(scenario=scenario, seed=i, duration_s=duration_s), path, fmt)
        paths.append(path)
    return paths


def cpu_seconds() -> float:
    """CPU time of this process plus its terminated (waited-for) children."""
    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def baseline(logs: list[Path], out: Path, config: PipelineConfig) -> tuple[float, float]:
    cpu, start = cpu_seconds(), time.perf_counter()
    for log in logs:
        stages.run(log, out / log.name, config)
    return time.perf_counter() - start, cpu_seconds() - cpu


def timed_batch(
    logs: list[Path], out: Path, config: PipelineConfig, metrics: list[str], *, workers: int, mode: str
) -> tuple[float, float, int]:
    plan = batch.plan_batch([str(p) for p in logs], out, config, metrics=metrics, resume=False)
    cpu, start = cpu_seconds(), time.perf_counter()
    results: list[LogResult] = []
    if mode == "pool":  # the pool even for one worker (execute() runs one worker in-process)
        batch.run_pool(plan.tasks, workers, lambda _: None, results.append)
    elif mode == "dask":
        results = batch.execute(plan.tasks, workers=workers, scheduler=batch.DASK_LOCAL)
    else:
        results = batch.execute(plan.tasks, workers=1)
    return time.perf_counter() - start, cpu_seconds() - cpu, sum(r.status == "ok" for r in results)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--logs", type=int, default=12, help="Number of simulated logs.")
    parser.add_argument("--duration", type=float, default=5.0, help="Seconds of drive per log.")
    parser.add_argument("--metrics", action="append", default=[], help="Metrics per log (truth, grid).")
    parser.add_argument("--no-dask", action="store_true", help="Leave out the Dask LocalCluster.")
    args = parser.parse_args()
    config = PipelineConfig()
    with tempfile.TemporaryDirectory(prefix="bench_batch_") as tmp:
        root = Path(tmp)
        t = time.perf_counter()
        logs = make_logs(root / "logs", args.logs, args.duration)
        size_mb = sum(f.stat().st_size for p in logs for f in ([p] if p.is_file() else p.iterdir())) / 1e6
        print(
            f"{len(logs)} logs ({args.duration:g} s each, {size_mb:.1f} MB) simulated in {time.perf_counter() - t:.1f} s"
        )
        n = len(logs)
        base_wall, base_cpu = baseline(logs, root / "baseline", config)
        shutil.rmtree(root / "baseline")
        print(
            f"baseline (stages.run log by log): wall {base_wall:.1f} s, cpu {base_cpu:.1f} s ({base_cpu / n:.2f} s/log)"
        )
        runs = [
            ("in-process (--workers 1)", 1, "inprocess"),
            ("pool, 1 worker", 1, "pool"),
            ("pool, 2 workers", 2, "pool"),
        ]
        if not args.no_dask:
            runs.append(("Dask LocalCluster, 2 workers", 2, "dask"))
        print(f"{'executor':30s} {'wall s':>7s} {'speed-up':>9s} {'cpu s':>7s} {'cpu overhead s/log':>19s} {'ok':>3s}")
        for label, workers, mode in runs:
            out = root / f"out_{mode}_{workers}"
            wall, cpu, ok = timed_batch(logs, out, config, args.metrics, workers=workers, mode=mode)
            print(
                f"{label:30s} {wall:7.1f} {base_wall / wall:8.2f}x {cpu:7.1f} {(cpu - base_cpu) / n:19.2f} {ok:3d}",
                flush=True,
            )
            shutil.rmtree(out)
        again_wall, again_cpu = baseline(logs, root / "baseline", config)
        print(f"baseline again: wall {again_wall:.1f} s, cpu {again_cpu:.1f} s (the spread is the machine's noise)")


if __name__ == "__main__":
    main()
