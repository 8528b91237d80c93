"""A memory budget for allocations whose size comes from the input or the configuration.

A grid cell of 1e-7 m, a tile of 1e9 cells or a LiDAR hit at 1e12 m ask numpy for petabytes;
instead of a ``MemoryError`` (or the kernel's SIGKILL) after minutes of work, such sizes are
checked here *before* the arrays are made, and the error names what was too large and the
setting that makes it so.

The budget is ``FENCESCTL_MEMORY_BUDGET_MB`` (megabytes) when that environment variable is
set, else half the physical memory of the machine (4 GiB where it cannot be read).
"""

from __future__ import annotations

import os

from fencesctl.core.errors import FencesError

__all__ = ["BUDGET_ENV", "MemoryBudgetError", "check_allocation", "memory_budget_bytes"]

BUDGET_ENV = "FENCESCTL_MEMORY_BUDGET_MB"
_FALLBACK_BYTES = 4 << 30


class MemoryBudgetError(FencesError):
    """An allocation sized by input or configuration would exceed the memory budget."""


def memory_budget_bytes() -> int:
    """The budget in bytes (see the module docstring)."""
    text = os.environ.get(BUDGET_ENV)
    if text:
        try:
            mb = float(text)
        except ValueError:
            mb = -1.0
        if not mb > 0:
            msg = f"environment variable {BUDGET_ENV}={text!r}: expected a number of megabytes > 0"
            raise MemoryBudgetError(msg)
        return int(mb * 1e6)
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, OSError, ValueError):
        return _FALLBACK_BYTES
    return int(total // 2) if total > 0 else _FALLBACK_BYTES


def _human(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} EiB"  # pragma: no cover - unreachable


def check_allocation(cells: float, bytes_per_cell: float, what: str, hint: str = "") -> None:
    """Raise before allocating ``cells * bytes_per_cell`` bytes if that exceeds the budget.

    Args:
        cells: number of elements (a float, so that absurd sizes do not overflow).
        bytes_per_cell: bytes per element, all arrays of the step together.
        what: what would be allocated, for the message (``"grid tile of 1e9 x 1e9 cells"``).
        hint: the setting or input to change, appended to the message.

    Raises:
        MemoryBudgetError: one line naming ``what``, the size, the budget and ``hint``.
    """
    need = float(cells) * float(bytes_per_cell)
    budget = memory_budget_bytes()
    if need > budget:
        tail = f"; {hint}" if hint else ""
        msg = f"{what} would need {_human(need)}, over the memory budget of {_human(budget)} ({BUDGET_ENV}){tail}"
        raise MemoryBudgetError(msg)
