"""Pictures of single readings and their sensor Fences (paper figs. 6-8), straight from a log."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fencesctl.core.errors import PipelineConfigError
from fencesctl.core.grid import GridSpec
from fencesctl.io.atomic import staged_folder
from fencesctl.io.decode import DecodeStats, iter_readings
from fencesctl.io.png import write_png
from fencesctl.io.reader import open_log
from fencesctl.pipeline.config import PipelineConfig
from fencesctl.pipeline.sensor_stage import plan_topics
from fencesctl.render.sensor import reading_picture
from fencesctl.sensors import get_model


def render_readings(
    log_path: Path,
    outdir: Path,
    config: PipelineConfig,
    *,
    topics: list[str] | None = None,
    indices: list[int] | None = None,
    every: int = 0,
    limit: int = 3,
    resolution_m: float | None = None,
    extent_m: float | None = None,
    replace: bool = True,
) -> list[dict[str, Any]]:
    """Write ``<source>_<index>_field.png`` and ``<source>_<index>_fences.png`` for chosen readings.

    Readings are chosen per topic: the given message ``indices``, or every ``every``-th
    reading, or the first ``limit`` readings; at most ``limit`` per topic unless indices are
    given. Pictures are in the sensor frame (+x forward, +y left, up in the picture) and cover
    the whole field of view, or the square of half-size ``extent_m`` around the sensor.
    The pictures are staged and moved into ``outdir`` only when all are drawn; ``replace=False``
    refuses to replace pictures of an earlier call.

    Returns:
        One record per written picture pair: topic, index, stamp and paths.

    Raises:
        PipelineConfigError: a requested topic is not a reading topic of the log.
    """
    written: list[dict[str, Any]] = []
    with open_log(log_path) as log, staged_folder(outdir, replace=replace) as staging:
        plans = {p.topic: p for p in plan_topics(log, config)}
        chosen = topics or list(plans)
        for topic in chosen:
            if topic not in plans:
                msg = f"{log_path}: topic {topic!r} is not a LiDAR or ultrasonic topic (readings: {sorted(plans)})"
                raise PipelineConfigError(msg)
        view = None
        if extent_m is not None:
            res = resolution_m if resolution_m is not None else extent_m / 400.0
            view = GridSpec.covering(-extent_m, -extent_m, extent_m, extent_m, res)
        models = {t: get_model(plans[t].model, config.model_params(t, plans[t].model)) for t in chosen}
        done: dict[str, int] = dict.fromkeys(chosen, 0)
        wanted = set(indices or [])
        for reading in iter_readings(log, chosen, stats=DecodeStats(), limits=config.limits):
            topic = reading.topic
            if indices:
                if reading.index not in wanted:
                    continue
            elif (every and reading.index % every) or done[topic] >= limit:
                continue
            source = plans[topic].source
            stem = f"{source}_{reading.index:06d}"
            model = models[topic]
            paths = []
            for suffix, with_fences in (("field", False), ("fences", True)):
                title = f"{topic} #{reading.index} ({plans[topic].model}) {'Fences' if with_fences else 'certainty'}"
                image = reading_picture(
                    model, reading, source=source, grid=view, resolution_m=resolution_m, fences=with_fences, title=title
                )
                name = f"{stem}_{suffix}.png"
                write_png(staging / name, image)
                paths.append(str(outdir / name))
            written.append({"topic": topic, "index": reading.index, "stamp_ns": reading.stamp_ns, "files": paths})
            done[topic] += 1
            if not indices and all(n >= limit for n in done.values()):
                break
    return written
