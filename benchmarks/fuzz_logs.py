"""Fuzz the log readers: byte-mutated MCAP, ROS 1 and ROS 2 logs through ``info --json`` and ``convert``.

Not a test (it runs for minutes); run it by hand or in a nightly job::

    nice -n 10 python benchmarks/fuzz_logs.py --cases 2000          # or --minutes 10
    nice -n 10 python benchmarks/fuzz_logs.py --cases 200 --seed 3 --keep /tmp/fuzz-failures

Each case takes one of three small valid logs (the formats fencesctl reads) and applies one
random mutation to its bytes (the ``.db3`` of the ROS 2 bag, sometimes its ``metadata.yaml``):
flipped bytes, inserted bytes, a deleted range, or a truncation. Both commands then run
in-process (Typer's CliRunner) in a worker process; the parent enforces a per-case timeout and
restarts the worker after a hang. Printed at the end:

* exit codes per command (documented: 0, 1, 4);
* tracebacks: an exception other than ``SystemExit`` escaping a command, or "Traceback" in
  its output;
* hangs: cases over ``--timeout`` seconds;
* partial outputs: files (or hidden temporaries) left in ``convert``'s output folder after a
  failure, or temporaries after a success;
* changed inputs: the mutated log's bytes differ after the commands;
* peak RSS of the worker processes.

Any failing case is copied to ``--keep`` (if given) so it can be replayed. The exit code is 1
when any traceback, hang, partial output or changed input was found.
"""

from __future__ import annotations

import argparse
import hashlib
import math
import multiprocessing as mp
import resource
import shutil
import sys
import tempfile
import time
from collections import Counter
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import numpy as np

DOCUMENTED_EXITS = {0, 1, 4}


def make_base_logs(folder: Path) -> dict[str, Path]:
    """A small valid log in every format: static mount, odometry, TF, a LaserScan and a Range topic."""
    from fencesctl.testing_logs import (
        LASER_SCAN,
        ODOMETRY,
        RANGE,
        TF_MESSAGE,
        laser_scan,
        odometry,
        range_msg,
        tf_message,
        write_log,
    )

    t0 = 1_700_000_000 * 10**9
    entries: list[tuple[str, str, int, Any]] = [
        ("/tf_static", TF_MESSAGE, t0, tf_message([(t0, "base_link", "laser", 0.2, 0.0, 0.0)]))
    ]
    for k in range(12):
        t = t0 + k * 50_000_000
        entries.append(("/odom", ODOMETRY, t, odometry(t, 0.05 * k, 0.0, 0.01 * k)))
        entries.append(("/tf", TF_MESSAGE, t, tf_message([(t, "odom", "base_link", 0.05 * k, 0.0, 0.01 * k)])))
    for i in range(5):
        t = t0 + 25_000_000 + i * 100_000_000
        ranges = 2.0 + 0.3 * np.sin(np.linspace(0, 3, 41) + i)
        ranges[::7] = np.inf
        entries.append(("/scan", LASER_SCAN, t, laser_scan(t, ranges, angle_increment_rad=math.pi / 40)))
        entries.append(("/us", RANGE, t + 1, range_msg(t + 1, 1.2 + 0.1 * i)))
    entries.sort(key=lambda e: e[2])
    return {
        "mcap": write_log(folder / "base.mcap", "mcap", entries),
        "ros1": write_log(folder / "base.bag", "ros1", entries),
        "ros2": write_log(folder / "base_ros2", "ros2", entries),
    }


def _data_file(log: Path, rng: np.random.Generator) -> Path:
    if not log.is_dir():
        return log
    if rng.random() < 0.15:
        return log / "metadata.yaml"
    return next(p for p in sorted(log.iterdir()) if p.suffix in (".db3", ".mcap"))


def mutate(raw: bytes, rng: np.random.Generator) -> tuple[str, bytes]:
    """One random mutation of ``raw``: ``(description, mutated bytes)``."""
    n = len(raw)
    kind = rng.choice(["flip", "flip", "insert", "delete", "truncate"])
    if kind == "flip":
        k = int(rng.integers(1, 9))
        out = bytearray(raw)
        where = [int(i) for i in rng.integers(0, n, k)]
        for i in where:
            out[i] ^= int(rng.integers(1, 256))
        return f"flip {k} bytes at {sorted(where)[:3]}...", bytes(out)
    if kind == "insert":
        at = int(rng.integers(0, n + 1))
        k = int(rng.integers(1, 65))
        junk = rng.integers(0, 256, k, dtype=np.uint8).tobytes()
        return f"insert {k} bytes at {at}", raw[:at] + junk + raw[at:]
    if kind == "delete":
        at = int(rng.integers(0, n))
        k = int(rng.integers(1, min(256, n - at) + 1))
        return f"delete {k} bytes at {at}", raw[:at] + raw[at + k :]
    at = int(rng.integers(0, n))
    return f"truncate to {at} of {n} bytes", raw[:at]


def _digest(path: Path) -> str:
    h = hashlib.sha256()
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for p in files:
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def _worker(conn: Connection) -> None:
    """Run cases sent by the parent: ``(log, outdir)`` -> a result dict per case."""
    from typer.testing import CliRunner

    from fencesctl.cli.app import app

    runner = CliRunner()
    while True:
        job = conn.recv()
        if job is None:
            return
        log, outdir = Path(job[0]), Path(job[1])
        before = _digest(log)
        result: dict[str, Any] = {"exits": {}, "tracebacks": [], "partial": [], "changed": False}
        for command, argv in (
            ("info", ["info", str(log), "--json"]),
            ("convert", ["convert", str(log), "-o", str(outdir), "-q"]),
        ):
            r = runner.invoke(app, argv)
            result["exits"][command] = r.exit_code
            if r.exception is not None and not isinstance(r.exception, SystemExit):
                result["tracebacks"].append(f"{command}: {type(r.exception).__name__}: {r.exception}")
            elif "Traceback" in r.output or "Traceback" in r.stderr:
                result["tracebacks"].append(f"{command}: traceback printed")
            if command == "convert":
                files = [p for p in outdir.rglob("*") if p.is_file()] if outdir.exists() else []
                hidden = [p for p in files if p.name.startswith(".")]
                if (r.exit_code != 0 and files) or hidden:
                    result["partial"].append(f"{command} exit {r.exit_code}: {[p.name for p in files]}")
        result["changed"] = _digest(log) != before
        shutil.rmtree(outdir, ignore_errors=True)
        result["rss_kb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        conn.send(result)


class Worker:
    """A worker process and the parent's end of its pipe."""

    def __init__(self) -> None:
        self.conn, child = mp.Pipe()
        self.proc = mp.get_context("fork").Process(target=_worker, args=(child,), daemon=True)
        self.proc.start()
        self.peak_rss_kb = 0

    def run(self, log: Path, outdir: Path, timeout_s: float) -> dict[str, Any] | None:
        """The case's result, or ``None`` after a hang (the worker is then killed)."""
        self.conn.send((str(log), str(outdir)))
        if not self.conn.poll(timeout_s):
            self.kill()
            return None
        result: dict[str, Any] = self.conn.recv()
        self.peak_rss_kb = max(self.peak_rss_kb, int(result["rss_kb"]))
        return result

    def kill(self) -> None:
        """Stop this worker (by its own process handle)."""
        self.proc.kill()
        self.proc.join()

    def stop(self) -> None:
        """Ask the worker to finish, then wait for it."""
        self.conn.send(None)
        self.proc.join(10)
        if self.proc.is_alive():
            self.kill()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=2000, help="number of mutated logs (default 2000)")
    parser.add_argument("--minutes", type=float, default=None, help="stop after this long instead")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timeout", type=float, default=60.0, help="seconds per case before it counts as a hang")
    parser.add_argument("--keep", type=Path, default=None, help="copy failing cases here")
    args = parser.parse_args(argv)

    rng = np.random.default_rng(args.seed)
    work = Path(tempfile.mkdtemp(prefix="fencesctl-fuzz-"))
    deadline = None if args.minutes is None else time.monotonic() + 60 * args.minutes
    exits: dict[str, Counter[int]] = {"info": Counter(), "convert": Counter()}
    by_format: Counter[str] = Counter()
    tracebacks: list[str] = []
    hangs: list[str] = []
    partial: list[str] = []
    changed: list[str] = []
    peak_rss_kb = 0
    start = time.monotonic()
    done = 0
    try:
        bases = make_base_logs(work / "base")
        worker = Worker()
        while (deadline is None and done < args.cases) or (deadline is not None and time.monotonic() < deadline):
            fmt = str(rng.choice(sorted(bases)))
            base = bases[fmt]
            case = work / f"case{Path(base.name).suffix}" if base.is_file() else work / "case_ros2"
            shutil.rmtree(case, ignore_errors=True) if case.is_dir() else case.unlink(missing_ok=True)
            shutil.copytree(base, case) if base.is_dir() else shutil.copyfile(base, case)
            target = _data_file(case, rng)
            what, data = mutate(target.read_bytes(), rng)
            target.write_bytes(data)
            label = f"case {done} ({fmt}, {target.name}: {what})"
            result = worker.run(case, work / "out", args.timeout)
            bad = False
            if result is None:
                hangs.append(label)
                peak_rss_kb = max(peak_rss_kb, worker.peak_rss_kb)
                worker = Worker()
                bad = True
            else:
                for command, code in result["exits"].items():
                    exits[command][code] += 1
                    if code not in DOCUMENTED_EXITS:
                        tracebacks.append(f"{label}: {command} exit {code} is not documented")
                        bad = True
                tracebacks += [f"{label}: {t}" for t in result["tracebacks"]]
                partial += [f"{label}: {p}" for p in result["partial"]]
                if result["changed"]:
                    changed.append(label)
                bad = bad or bool(result["tracebacks"] or result["partial"] or result["changed"])
            by_format[fmt] += 1
            if bad and args.keep is not None:
                args.keep.mkdir(parents=True, exist_ok=True)
                dst = args.keep / f"case{done:05d}_{fmt}{case.suffix}"
                shutil.copytree(case, dst) if case.is_dir() else shutil.copyfile(case, dst)
            done += 1
            if done % 100 == 0:
                rate = done / (time.monotonic() - start)
                print(f"{done} cases, {rate:.1f}/s, tracebacks {len(tracebacks)}, hangs {len(hangs)}", file=sys.stderr)
        peak_rss_kb = max(peak_rss_kb, worker.peak_rss_kb)
        worker.stop()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    elapsed = time.monotonic() - start
    print(f"fuzz: {done} cases in {elapsed:.0f} s ({dict(sorted(by_format.items()))}), seed {args.seed}")
    for command, counter in exits.items():
        print(f"  {command:8s} exit codes: {dict(sorted(counter.items()))}")
    print(f"  tracebacks      {len(tracebacks)}")
    print(f"  hangs (> {args.timeout:.0f} s) {len(hangs)}")
    print(f"  partial outputs {len(partial)}")
    print(f"  changed inputs  {len(changed)}")
    print(f"  peak RSS        {peak_rss_kb / 1024:.0f} MB (worker process)")
    for line in (tracebacks + hangs + partial + changed)[:20]:
        print(f"    {line}")
    return 1 if (tracebacks or hangs or partial or changed) else 0


if __name__ == "__main__":
    sys.exit(main())
