"""Arrow arrays from numpy columns and short string lists, built from their buffers.

``pa.array`` asks pyarrow's pandas shim whether its argument is a pandas object, and the
first such question imports pandas (about 0.2 s of CPU, measured in this process: a run of
``fencesctl run`` that writes Parquet and never uses pandas paid it). ``pa.Array.from_buffers``
takes the Arrow buffers as they are (a validity bitmap, then the values, or offsets and bytes
for strings) and asks nothing. The arrays equal ``pa.array``'s (``Array.equals``, tested on
every dtype the writers use, with and without nulls), so the files written from them are the
same bytes.

Layouts (Arrow columnar format): the validity bitmap and boolean values are bits, least
significant first (``np.packbits(..., bitorder="little")``); a string or binary array is int32
offsets (``n + 1``, starting at 0) into one data buffer.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray

__all__ = ["binary_array", "numpy_array", "string_array"]


def _bits(flags: NDArray[np.bool_]) -> pa.Buffer:
    return pa.py_buffer(np.packbits(flags, bitorder="little"))


def numpy_array(values: NDArray[Any], mask: NDArray[np.bool_] | None = None) -> pa.Array:
    """``pa.array(values, mask=mask)`` of a 1-D numeric or boolean array (``mask`` True = null)."""
    flat = np.ascontiguousarray(values).reshape(-1)
    n = flat.size
    validity = None
    null_count = 0
    if mask is not None:
        null = np.asarray(mask, dtype=bool).reshape(-1)
        null_count = int(np.count_nonzero(null))
        if null_count:
            validity = _bits(~null)
    if flat.dtype == np.bool_:
        return pa.Array.from_buffers(pa.bool_(), n, [validity, _bits(flat)], null_count=null_count)
    return pa.Array.from_buffers(
        pa.from_numpy_dtype(flat.dtype), n, [validity, pa.py_buffer(flat)], null_count=null_count
    )


def binary_array(values: Sequence[bytes | None], kind: pa.DataType | None = None) -> pa.Array:
    """``pa.array(values, type=kind)`` of byte strings (``None`` = null); ``kind`` binary (default) or string."""
    n = len(values)
    lengths = np.fromiter((0 if v is None else len(v) for v in values), dtype=np.int64, count=n)
    ends = np.cumsum(lengths)
    if n and ends[-1] > np.iinfo(np.int32).max:
        msg = f"{n} values of {int(ends[-1])} bytes in all do not fit one Arrow binary array (int32 offsets)"
        raise ValueError(msg)
    offsets = np.concatenate([np.zeros(1, dtype=np.int32), ends.astype(np.int32)])
    null = np.fromiter((v is None for v in values), dtype=bool, count=n)
    null_count = int(np.count_nonzero(null))
    validity = _bits(~null) if null_count else None
    data = pa.py_buffer(b"".join(v for v in values if v is not None))
    return pa.Array.from_buffers(
        pa.binary() if kind is None else kind, n, [validity, pa.py_buffer(offsets), data], null_count=null_count
    )


def string_array(values: Sequence[str]) -> pa.Array:
    """``pa.array(values, type=pa.string())`` of Python strings (UTF-8)."""
    return binary_array([v.encode() for v in values], pa.string())
