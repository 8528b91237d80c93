"""A writer whose ``__enter__`` fails half way leaves nothing and raises what interrupted it.

Before, the half-entered contexts were closed as if they had succeeded (``ExitStack.close``):
an atomic output entered before the failure renamed its temporary file onto its target, or
tried to rename one that did not exist yet, and the ``FileNotFoundError`` replaced the Ctrl-C
(seen as an exit 1 in the signal test of ``tests/cli/test_hardening.py``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from fencesctl.io import fences_mcap, fences_parquet
from fencesctl.io.fences_files import FencesOutputs
from fencesctl.io.fences_mcap import FencesMcapWriter
from fencesctl.io.fences_parquet import FencesParquetWriter


def _fail_on_call(monkeypatch: pytest.MonkeyPatch, owner: Any, name: str, n: int) -> None:
    """Make ``owner.name`` raise KeyboardInterrupt on its ``n``-th call (as Ctrl-C arriving there would)."""
    real = getattr(owner, name)
    calls = [0]

    def wrapped(*args: Any, **kwargs: Any) -> Any:
        calls[0] += 1
        if calls[0] == n:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(owner, name, wrapped)


@pytest.mark.parametrize("n", [1, 2])
def test_parquet_writer_interrupted_while_opening_its_files(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, n: int
) -> None:
    _fail_on_call(monkeypatch, fences_parquet._TableFile, "__init__", n)
    with pytest.raises(KeyboardInterrupt), FencesParquetWriter(tmp_path):
        pass
    assert sorted(p.name for p in tmp_path.iterdir()) == []


@pytest.mark.parametrize("n", [1, 2])
def test_mcap_writer_interrupted_while_opening_its_files(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, n: int
) -> None:
    _fail_on_call(monkeypatch, fences_mcap._McapFile, "__init__", n)
    with pytest.raises(KeyboardInterrupt), FencesMcapWriter(tmp_path / "fences.mcap"):
        pass
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_outputs_interrupted_while_opening_the_tables(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _fail_on_call(monkeypatch, FencesParquetWriter, "__enter__", 1)
    with pytest.raises(KeyboardInterrupt), FencesOutputs(tmp_path):
        pass
    assert sorted(p.name for p in tmp_path.iterdir()) == []
