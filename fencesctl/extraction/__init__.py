"""Grid -> fused Fences (paper Fig. 10): free-space contours, obstacle medial axes, simplification.

Every name loads its module on first use (PEP 562, :mod:`fencesctl.core.lazy`): the pipeline
config needs only :mod:`fencesctl.extraction.params`, and commands that read a config without
extracting (``info``, ``pipeline``) then import neither scipy.ndimage, OpenCV nor shapely.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from fencesctl.core.lazy import lazy_attributes

if TYPE_CHECKING:
    from fencesctl.extraction.extractor import FencesExtractor, extract_fences, prepare_grid
    from fencesctl.extraction.free_space import extract_free_space, trace_free_rings
    from fencesctl.extraction.obstacles import extract_obstacles
    from fencesctl.extraction.params import ExtractionMethod, ExtractionParams
    from fencesctl.extraction.simplify import simplify_ragged
    from fencesctl.extraction.skeleton import TracedSkeleton, thin, trace

__all__ = [
    "ExtractionMethod",
    "ExtractionParams",
    "FencesExtractor",
    "TracedSkeleton",
    "extract_fences",
    "extract_free_space",
    "extract_obstacles",
    "prepare_grid",
    "simplify_ragged",
    "thin",
    "trace",
    "trace_free_rings",
]

_LAZY: dict[str, str] = {
    **dict.fromkeys(("FencesExtractor", "extract_fences", "prepare_grid"), "extractor"),
    **dict.fromkeys(("extract_free_space", "trace_free_rings"), "free_space"),
    "extract_obstacles": "obstacles",
    **dict.fromkeys(("ExtractionMethod", "ExtractionParams"), "params"),
    "simplify_ragged": "simplify",
    **dict.fromkeys(("TracedSkeleton", "thin", "trace"), "skeleton"),
}

__getattr__ = lazy_attributes(__name__, _LAZY)
