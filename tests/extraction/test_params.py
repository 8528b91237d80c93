import pytest

from fencesctl.core.errors import PipelineConfigError
from fencesctl.extraction.params import ExtractionParams


def test_defaults_are_the_documented_ones() -> None:
    params = ExtractionParams()
    assert (params.p_free, params.p_occupied, params.method) == (0.3, 0.7, "refined")
    assert params.simplify_tolerance_m is None
    assert params.tolerance_m(0.2) == pytest.approx(0.1)  # half a cell
    assert ExtractionParams(simplify_tolerance_m=0.03).tolerance_m(0.2) == pytest.approx(0.03)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("p_free", 0.5),
        ("p_free", -0.01),
        ("p_free", 0.7),
        ("p_free", float("nan")),
        ("p_occupied", 0.5),
        ("p_occupied", 1.01),
        ("p_occupied", 0.2),
        ("method", "fancy"),
        ("simplify_tolerance_m", -0.1),
        ("min_free_area_m2", -1.0),
        ("min_obstacle_length_m", -1.0),
        ("obstacle_contact_cells", -1),
        ("obstacle_contact_cells", 1.5),
    ],
)
def test_invalid_values_raise_naming_the_key(field: str, value: object) -> None:
    with pytest.raises(PipelineConfigError, match=rf"extraction\.{field}\b") as info:
        ExtractionParams(**{field: value})  # type: ignore[arg-type]
    assert repr(value) in str(info.value)


@pytest.mark.parametrize(("p_free", "p_occupied"), [(0.0, 1.0), (0.49, 0.51), (0.3, 0.7)])
def test_bounds_of_the_paper_are_accepted(p_free: float, p_occupied: float) -> None:
    params = ExtractionParams(p_free=p_free, p_occupied=p_occupied)
    assert params.p_free == p_free
    assert params.p_occupied == p_occupied
