"""Input/output path guard: no command may overwrite, replace or write into one of its inputs.

The rule every writing command follows (checked before any work is done):

1. An output path that **is** an input, **contains** one (an output folder holding an input
   file, however deep), or **would replace** one (a file written under the name of an input,
   through a symbolic link too) is refused, ``--force`` or not.
2. An output folder inside an input folder (a ROS 2 bag folder) is refused: it would change the input.
3. A file the command writes that already exists (an earlier output) is replaced only with
   ``--force``; a *folder* in its place is never deleted (except a ROS 2 bag folder written as
   the output of ``simulate --force``, see :func:`check_output_path`).

Inputs are the files a command actually reads: for a stage folder that means its
``fences.mcap`` (or Parquet pair) or ``grid.npz``. So ``extract OUT -o OUT`` and
``fuse OUT -o OUT`` are refused (OUT holds their input): write each stage into its own folder.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from pathlib import Path

from fencesctl.core.errors import OutputError

__all__ = ["check_output_folder", "check_output_path", "looks_like_ros2_bag"]


def _real(path: Path) -> Path:
    return Path(path).expanduser().resolve()


def _within(inner: Path, outer: Path) -> bool:
    """Whether ``inner`` is ``outer`` or lies below it (both resolved)."""
    return inner == outer or outer in inner.parents


def _check_not_input(target: Path, shown: Path, inputs: Sequence[Path]) -> None:
    real = _real(target)
    for raw in inputs:
        inp = _real(raw)
        if inp == real:
            msg = f"{shown}: is the input {raw}; choose another output path (inputs are never overwritten)"
            raise OutputError(msg)
        if _within(inp, real):
            msg = f"{shown}: contains the input {raw}; choose another output path (inputs are never replaced)"
            raise OutputError(msg)


def check_output_folder(outdir: Path, names: Collection[str], inputs: Sequence[Path], *, force: bool) -> None:
    """Check an output folder and the file names a command will write into it.

    Args:
        outdir: the output folder (may not exist yet).
        names: file names the command writes into ``outdir``.
        inputs: the files and folders the command reads.
        force: whether earlier outputs of the same names may be replaced.

    Raises:
        OutputError: one line naming the path and the rule it breaks (see the module docstring).
    """
    outdir = Path(outdir)
    _check_not_input(outdir, outdir, inputs)
    real_out = _real(outdir)
    for raw in inputs:
        inp = _real(raw)
        if inp.is_dir() and _within(real_out, inp):
            msg = f"{outdir}: is inside the input folder {raw}; writing there would change the input"
            raise OutputError(msg)
    if outdir.exists() and not outdir.is_dir():
        msg = f"{outdir}: exists and is not a folder"
        raise OutputError(msg)
    existing: list[str] = []
    for name in names:
        target = outdir / name
        _check_not_input(target, target, inputs)
        if target.is_dir() and not target.is_symlink():
            msg = f"{target}: is a folder; fencesctl never replaces a folder with an output file"
            raise OutputError(msg)
        if target.exists() or target.is_symlink():
            existing.append(name)
    if existing and not force:
        msg = f"{outdir}: holds earlier output ({', '.join(existing)}); pass --force to replace it"
        raise OutputError(msg)


def looks_like_ros2_bag(folder: Path) -> bool:
    """Whether ``folder`` holds only what a ROS 2 bag writer makes (``metadata.yaml`` + storage files)."""
    if not (folder / "metadata.yaml").is_file():
        return False
    return all(p.is_file() and p.suffix in (".yaml", ".db3", ".mcap", ".zstd") for p in folder.iterdir())


def check_output_path(
    target: Path, inputs: Sequence[Path], *, force: bool, bag_folder: bool = False, what: str = "output"
) -> None:
    """Check a single output file (or, with ``bag_folder``, a ROS 2 bag folder).

    Args:
        target: the path the command writes.
        inputs: the files and folders the command reads.
        force: whether an earlier output at ``target`` may be replaced.
        bag_folder: ``target`` is written as a ROS 2 bag folder; with ``force`` an existing
            folder is replaced only if it holds nothing but a ROS 2 bag.
        what: what the path is, for the message (``--parquet file``).

    Raises:
        OutputError: one line naming the path and the rule it breaks.
    """
    target = Path(target)
    _check_not_input(target, target, inputs)
    for raw in inputs:
        inp = _real(raw)
        if inp.is_dir() and _within(_real(target), inp):
            msg = f"{target}: is inside the input folder {raw}; writing there would change the input"
            raise OutputError(msg)
    if target.is_dir() and not target.is_symlink():
        if not bag_folder:
            msg = f"{target}: is a folder; the {what} is a file and fencesctl never replaces a folder with one"
            raise OutputError(msg)
        if not looks_like_ros2_bag(target):
            msg = f"{target}: is a folder that is not a ROS 2 bag; fencesctl never deletes a folder it did not write"
            raise OutputError(msg)
    if (target.exists() or target.is_symlink()) and not force:
        msg = f"{target}: exists (an earlier {what}?); pass --force to replace it"
        raise OutputError(msg)
