"""Grid -> fused Fences (paper Fig. 10): free-space contours, obstacle medial axes, simplification."""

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
