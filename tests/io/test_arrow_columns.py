"""Arrow arrays built from buffers equal pa.array's, and writing Parquet imports no pandas."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from fencesctl.io.arrow_columns import binary_array, numpy_array, string_array

DTYPES = [np.int8, np.int32, np.int64, np.float64, np.bool_]


@pytest.mark.parametrize("dtype", DTYPES)
@given(data=st.data())
def test_numpy_array_equals_pa_array(dtype: type[np.generic], data: st.DataObject) -> None:
    values = data.draw(hnp.arrays(dtype, st.integers(0, 40)))
    mask = data.draw(hnp.arrays(np.bool_, values.shape)) if data.draw(st.booleans()) else None
    got = numpy_array(values, mask=mask)
    expected = pa.array(values, mask=mask)
    got.validate(full=True)
    assert got.type == expected.type
    assert got.null_count == expected.null_count
    assert _shown(got) == _shown(expected)  # Array.equals is False for NaN; repr tells NaN and -0.0 apart


def _shown(array: pa.Array) -> list[str | None]:
    return [None if v is None else repr(v) for v in array.to_pylist()]


def test_numpy_array_of_a_strided_column_and_its_nulls() -> None:
    xy = np.arange(12.0).reshape(6, 2)
    got = numpy_array(xy[:, 1], mask=np.array([True, False, False, True, False, False]))
    assert got.to_pylist() == [None, 3.0, 5.0, None, 9.0, 11.0]
    assert numpy_array(np.array([True, False, True])).to_pylist() == [True, False, True]


@given(st.lists(st.one_of(st.none(), st.binary(max_size=20)), max_size=30))
def test_binary_array_equals_pa_array(values: list[bytes | None]) -> None:
    got = binary_array(values)
    got.validate(full=True)
    assert got.equals(pa.array(values, type=pa.binary()))
    assert got.null_count == sum(v is None for v in values)


@given(st.lists(st.text(max_size=10), max_size=30))
def test_string_array_equals_pa_array(values: list[str]) -> None:
    got = string_array(values)
    got.validate(full=True)
    assert got.equals(pa.array(values, type=pa.string()))


def test_writing_parquet_tables_imports_no_pandas(tmp_path: Path) -> None:
    code = (
        "import sys\n"
        "from pathlib import Path\n"
        "from fencesctl.io.fences_parquet import FencesParquetWriter\n"
        "from fencesctl.testing import sample_fences\n"
        f"with FencesParquetWriter(Path({str(tmp_path)!r})) as w:\n"
        "    w.write(sample_fences())\n"  # a hole, an obstacle polyline: every column and the hole class
        "    w.write(sample_fences(stamp_ns=2_000_000_000, source='fused'))\n"
        "print('pandas' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False"]
