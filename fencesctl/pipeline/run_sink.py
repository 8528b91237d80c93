"""What ``run`` writes beside fusion, and when it extracts: shared by the one-process and two-process runs.

The two-process run (:mod:`fencesctl.pipeline.producer`) writes the sensor sets in the
producer and fuses in the main process; both sides take the same decisions from the same
stamps with these classes, so the files are those of the one-process run byte for byte.
"""

from __future__ import annotations

import math
from pathlib import Path

from fencesctl.core.fences import Fences
from fencesctl.core.readings import StampedPose
from fencesctl.io.fences_files import FencesOutputs
from fencesctl.io.fences_mcap import FUSED_SOURCE
from fencesctl.pipeline.config import PipelineConfig


def fences_outputs(outdir: Path, config: PipelineConfig, *, sensor_tables: bool = True) -> FencesOutputs:
    """The Fences files of a stage in ``outdir`` as ``config.outputs`` selects them."""
    o = config.outputs
    tables = None if sensor_tables or not o.mcap else {FUSED_SOURCE}  # sensor sets stay in fences.mcap
    return FencesOutputs(
        outdir,
        mcap=o.mcap,
        parquet=o.parquet,
        foxglove=o.foxglove and o.mcap,
        sensor_geometry=o.sensor_geometry,
        table_sources=tables,
    )


class ViewThrottle:
    """Decides which sensor sets get a Foxglove view: at most one per source per period of log time."""

    def __init__(self, period_s: float) -> None:
        self.period_ns = round(period_s * 1e9)
        self._last: dict[str, int] = {}

    def __call__(self, fences: Fences) -> bool:
        """Whether ``fences`` gets a view (and, if so, remember its stamp)."""
        last = self._last.get(fences.source)
        if last is not None and 0 <= fences.stamp_ns - last < self.period_ns:
            return False
        self._last[fences.source] = fences.stamp_ns
        return True


class SensorWriter:
    """Writes the sensor sets (``run``: with ``outputs.sensor_fences``; ``every_set``: always) and the vehicle's pose at each new stamp."""

    def __init__(self, out: FencesOutputs, config: PipelineConfig, *, every_set: bool = False) -> None:
        self.out = out
        self.enabled = every_set or config.outputs.sensor_fences
        self.poses = config.outputs.foxglove and config.outputs.mcap
        self.views = ViewThrottle(config.outputs.foxglove_sensor_period_s)
        self._last_base_ns: int | None = None

    def write(self, fences: Fences, base: StampedPose | None) -> None:
        """One sensor set; ``base`` is the base frame's pose at its stamp (``None``: unknown)."""
        if not self.enabled:
            return
        self.out.write(fences, view=self.views(fences))
        # the vehicle's pose as a Foxglove frame transform, so viewers can follow the drive (once per stamp)
        stamp_ns = fences.stamp_ns
        if self.poses and base is not None and base.stamp_ns == stamp_ns and stamp_ns != self._last_base_ns:
            self._last_base_ns = stamp_ns
            self.out.write_poses([base])


class PeriodicExtraction:
    """When ``run`` extracts a periodic fused set (``run.extract_every_s``), decided from the sets' stamps alone.

    A periodic set is extracted once every reading of its stamp is fused (several sensors share
    a stamp): when a later reading arrives (:meth:`before`), or as the final set at the log's end.
    """

    def __init__(self, extract_every_s: float | None) -> None:
        self.every_ns = None if extract_every_s is None else round(extract_every_s * 1e9)
        self._next: int | None = None
        self._due: int | None = None

    def before(self, stamp_ns: int) -> int | None:
        """The stamp of a set to extract before the set stamped ``stamp_ns`` is written and fused, if one is due."""
        due = self._due
        if due is None or stamp_ns <= due:
            return None
        self._due = None
        return due

    def after(self, stamp_ns: int) -> None:
        """Count the set stamped ``stamp_ns`` (fused): a periodic set may now be due at its stamp."""
        every = self.every_ns
        if every is None:
            return
        self._next = stamp_ns + every if self._next is None else self._next
        if stamp_ns >= self._next:
            self._due = stamp_ns
            self._next += every * max(1, math.ceil((stamp_ns - self._next + 1) / every))
