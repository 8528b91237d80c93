"""Exception hierarchy shared by every layer.

One root, :class:`FencesError`, so that the command line can turn any expected failure into
one line on stderr and a non-zero exit. Messages name the file, topic, message index, field
and bad value where they are known.
"""

from __future__ import annotations


class FencesError(Exception):
    """Root of every error fencesctl raises on purpose."""


class FencesValidationError(FencesError, ValueError):
    """A Fences set, grid or reading violates its invariants."""


class ReadingError(FencesError, ValueError):
    """A sensor reading cannot be interpreted (bad field, shape or value)."""


class LogReadError(FencesError):
    """A log cannot be opened or read (no log, truncated, corrupt, unknown topic)."""


class SchemaError(FencesError):
    """A message or table schema is missing, malformed or of an unsupported version."""


class PipelineConfigError(FencesError):
    """A pipeline configuration is invalid; the message names the key path."""


class OutputError(FencesError):
    """An output cannot be written."""


class NothingUsableError(FencesError):
    """A valid input holds nothing to work on (no reading converted, no cell observed).

    Not a crash and not corrupt input: the command writes nothing and exits with its own code
    (4) so that scripts can tell an empty or all-invalid log from a broken one.
    """
