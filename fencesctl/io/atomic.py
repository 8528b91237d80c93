"""Write-then-rename, so that an interrupted run never leaves a half-written output.

Three levels:

* :func:`atomic_path`: one file, written to a hidden temporary beside it and renamed;
* :func:`atomic_named_path`: one file or folder that must keep its name while written (ROS 2 bags);
* :func:`staged_folder`: every file a command writes into an output folder, staged in a hidden
  folder inside it and moved in only when the whole command succeeded, so that a failure half
  way (after the Fences but before the grid, say) leaves the folder exactly as it was.

None of them ever deletes a folder it did not create: a target that is an existing folder is
an :class:`~fencesctl.core.errors.OutputError` (except :func:`atomic_named_path`, whose callers
replace a ROS 2 bag folder only after :mod:`fencesctl.io.paths` allowed it).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import tempfile
import threading
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from types import FrameType

from fencesctl.core.errors import OutputError

STAGING_PREFIX = ".fencesctl-"
"""Name prefix of the hidden staging folders (and temporaries) fencesctl creates."""


def _refuse_folder(target: Path) -> None:
    if target.is_dir() and not target.is_symlink():
        msg = f"{target}: is a folder; fencesctl never replaces a folder with an output file"
        raise OutputError(msg)


@contextlib.contextmanager
def atomic_path(target: Path | str) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; rename it onto ``target`` on success.

    On any exception (including KeyboardInterrupt) the temporary file or folder is removed
    and ``target`` is left as it was.

    Raises:
        OutputError: ``target`` is an existing folder (checked before anything is written).
    """
    target = Path(target)
    _refuse_folder(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=target.parent)
    os.close(fd)
    tmp = Path(name)
    tmp.unlink()  # writers that create folders want the path not to exist
    try:
        yield tmp
        _refuse_folder(target)
        os.replace(tmp, target)
    except BaseException:
        _remove(tmp)
        raise


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


@contextlib.contextmanager
def atomic_named_path(target: Path | str) -> Iterator[Path]:
    """Like :func:`atomic_path`, but the yielded path has the same *name* as ``target``.

    For writers that name inner files after their folder (a ROS 2 bag folder ``x`` holds
    ``x_0.db3``): the path lives in a hidden staging folder beside ``target`` and is renamed
    onto ``target`` on success; the staging folder is always removed. An existing folder at
    ``target`` is replaced: callers check first that it is an earlier output
    (:func:`fencesctl.io.paths.check_output_path`).
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".part", dir=target.parent))
    try:
        inner = staging / target.name
        yield inner
        if target.is_dir() and not target.is_symlink():
            shutil.rmtree(target)
        os.replace(inner, target)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _missing_parents(folder: Path) -> list[Path]:
    """The folders ``mkdir(parents=True)`` would create for ``folder``, outermost first."""
    missing: list[Path] = []
    p = folder.absolute()
    while not p.exists() and p != p.parent:
        missing.append(p)
        p = p.parent
    return missing[::-1]


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Defer SIGINT and SIGTERM (their handlers run afterwards) while a handful of renames run.

    The handlers are swapped for ones that only note the signal, and the noted signal's own
    handler is called when the block ends. Blocking the signals with ``pthread_sigmask`` is not
    enough: it holds them only for the calling thread, so the kernel hands a signal sent to the
    process to any other thread (pyarrow's thread pools, the Parquet writer thread), and Python
    then runs the handler in the main thread anyway, in the middle of the renames.
    """
    held = (signal.SIGINT, signal.SIGTERM)
    if threading.current_thread() is not threading.main_thread() or any(signal.getsignal(s) is None for s in held):
        yield  # signal handlers can only be swapped in the main thread, and a C-level one not restored
        return
    noted: list[tuple[int, FrameType | None]] = []

    def note(signum: int, frame: FrameType | None) -> None:
        noted.append((signum, frame))

    previous = {sig: signal.signal(sig, note) for sig in held}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if noted:
        signum, frame = noted[0]
        handler = previous[signal.Signals(signum)]
        if callable(handler):
            handler(signum, frame)
        elif handler == signal.SIG_DFL:
            signal.raise_signal(signum)


@contextlib.contextmanager
def staged_folder(outdir: Path | str, *, replace: bool = True) -> Iterator[Path]:
    """Stage every output of a command in a hidden folder inside ``outdir``; move them in on success.

    Yields the staging folder: the command writes there exactly as it would into ``outdir``
    (files only, no sub-folders). When the block ends without error the staged files are
    renamed into ``outdir`` (on one file system, with SIGINT/SIGTERM held for the few renames);
    on any exception, Ctrl-C or SIGTERM the staging folder is removed, and so are the folders
    this call created, so ``outdir`` is left exactly as it was.

    Args:
        outdir: the output folder (created, with its parents, if missing).
        replace: whether a staged file may replace a file of the same name already in
            ``outdir`` (an earlier output); if not, that is an :class:`OutputError` and
            nothing is moved.

    Raises:
        OutputError: ``outdir`` is not a folder, a staged name is a folder in ``outdir``, or
            (``replace=False``) a staged name already exists there.
    """
    outdir = Path(outdir)
    if outdir.exists() and not outdir.is_dir():
        msg = f"{outdir}: exists and is not a folder"
        raise OutputError(msg)
    created = _missing_parents(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, suffix=".part", dir=outdir))
    try:
        yield staging
        if not _commit(staging, outdir, replace=replace):
            with _signals_held():
                shutil.rmtree(staging, ignore_errors=True)
                _remove_created(created)  # nothing written: leave no empty folder either
    except BaseException:
        with _signals_held():  # a second signal must not stop the clean-up half way
            shutil.rmtree(staging, ignore_errors=True)
            _remove_created(created)
        raise
    finally:
        with _signals_held():
            shutil.rmtree(staging, ignore_errors=True)


def _remove_created(created: list[Path]) -> None:
    for folder in reversed(created):
        try:
            folder.rmdir()  # only if empty: never a file we did not write
        except OSError:
            break


def _commit(staging: Path, outdir: Path, *, replace: bool) -> int:
    """Move the staged files into ``outdir``; returns how many."""
    staged = sorted(staging.iterdir())
    for item in staged:
        target = outdir / item.name
        if item.is_dir():
            msg = f"{target}: a command staged a folder; only files are moved into an output folder"
            raise OutputError(msg)
        _refuse_folder(target)
        if not replace and (target.exists() or target.is_symlink()):
            msg = f"{target}: exists (an earlier output?); pass --force to replace it"
            raise OutputError(msg)
    with _signals_held():
        for item in staged:
            os.replace(item, outdir / item.name)
    return len(staged)


def join_writer_thread(executor: ThreadPoolExecutor) -> BaseException | None:
    """Shut ``executor`` down and wait for its work, even when Ctrl-C or SIGTERM interrupts the wait.

    Returns the first interruption (the caller raises it once its file is closed), so that no
    writer thread is still writing into a file when the caller closes it and removes it or
    its staging folder.
    """
    interrupted: BaseException | None = None
    while True:
        try:
            executor.shutdown(wait=True)
        except BaseException as err:  # KeyboardInterrupt / Terminated during the join: join again
            interrupted = interrupted or err
        else:
            return interrupted


def unwind(stack: contextlib.ExitStack, err: BaseException) -> None:
    """Exit what ``stack`` entered as having failed with ``err``, for a ``__enter__`` that fails half way.

    ``stack.close()`` would exit them as if they had succeeded: an :func:`atomic_path` entered
    before the failure would rename its temporary file (missing, or half-written) onto its
    target. Each context sees ``err`` instead and removes what it wrote.
    """
    stack.__exit__(type(err), err, err.__traceback__)
