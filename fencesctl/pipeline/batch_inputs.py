"""Which logs a ``fencesctl batch`` runs on, and the output folder name of each.

``LOGS`` arguments are files, folders and glob patterns:

- a file named on the command line is always taken as a log (if it is not one, its row says so);
- a folder is searched recursively for ``*.mcap`` files, ``*.bag`` files and ROS 2 bag folders
  (a folder holding ``metadata.yaml``, not searched further); every other file is ignored and
  counted, and hidden entries (``.name``) are passed over, as is the output root itself, so
  that ``fencesctl batch logs/ -o logs/out`` never reads its own outputs;
- a pattern (``*``, ``?``, ``[``) is expanded (``**`` crosses folders) and each match is taken
  as a folder or a found file, i.e. ``logs/*`` ignores ``logs/README.md``.

The same log named twice is run once. Logs are ordered by their resolved path, so the same
inputs give the same order, names and report rows wherever the batch runs.

Names: a log's output folder is ``OUTROOT/<name>`` with ``name`` the log's file name without
``.mcap`` / ``.bag`` (a ROS 2 bag: its folder name). Logs whose names collide get their parent
folders prepended (``a__drive``, ``b__drive``) until the names differ, then the container
suffix (``drive_mcap``, ``drive_bag``).
"""

from __future__ import annotations

import glob
import os
import re
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from fencesctl.core.errors import FencesError

LOG_SUFFIXES = (".mcap", ".bag")
ROS2_METADATA = "metadata.yaml"
_GLOB_CHARS = re.compile(r"[*?\[]")
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


class BatchInputError(FencesError):
    """A ``LOGS`` argument names nothing, or no log was found at all."""


@dataclass
class Discovery:
    """The logs found for a batch.

    Attributes:
        logs: resolved paths of the logs, sorted.
        ignored_files: files met in searched folders that are not logs, counted.
        ignored_examples: up to five of them, for the report.
        empty_patterns: glob patterns that matched nothing.
    """

    logs: list[Path] = field(default_factory=list)
    ignored_files: int = 0
    ignored_examples: list[str] = field(default_factory=list)
    empty_patterns: list[str] = field(default_factory=list)

    def _ignore(self, path: Path) -> None:
        self.ignored_files += 1
        if len(self.ignored_examples) < 5:
            self.ignored_examples.append(str(path))


def is_ros2_bag(path: Path) -> bool:
    """Whether ``path`` is a folder holding a ROS 2 bag's ``metadata.yaml``."""
    return path.is_dir() and (path / ROS2_METADATA).is_file()


def _inside(path: Path, root: Path | None) -> bool:
    return root is not None and (path == root or root in path.parents)


def _search(folder: Path, found: set[Path], disc: Discovery, exclude: Path | None) -> None:
    """Walk ``folder`` in sorted order; bag folders are taken whole, hidden entries skipped."""
    if is_ros2_bag(folder):
        found.add(folder)
        return
    for dirpath, dirnames, filenames in os.walk(folder, followlinks=False):
        here = Path(dirpath)
        keep = []
        for d in sorted(dirnames):
            sub = here / d
            if d.startswith(".") or _inside(sub.resolve(), exclude):
                continue
            if is_ros2_bag(sub):
                found.add(sub.resolve())
            else:
                keep.append(d)
        dirnames[:] = keep
        for name in sorted(filenames):
            if name.startswith("."):
                continue
            path = here / name
            if path.suffix.lower() in LOG_SUFFIXES:
                found.add(path.resolve())
            else:
                disc._ignore(path)


def discover(args: list[str], *, exclude: Path | None = None) -> Discovery:
    """Expand ``LOGS`` arguments into a sorted, de-duplicated list of logs.

    Args:
        args: files, folders and glob patterns as given on the command line.
        exclude: a folder never searched (the batch's output root).

    Raises:
        BatchInputError: an argument that is no pattern names nothing, or no log was found.
    """
    disc = Discovery()
    found: set[Path] = set()
    excl = exclude.resolve() if exclude is not None else None
    for arg in args:
        if _GLOB_CHARS.search(arg) and not Path(arg).exists():
            matches = sorted(glob.glob(arg, recursive=True))
            if not matches:
                disc.empty_patterns.append(arg)
            for m in matches:
                p = Path(m)
                if _inside(p.resolve(), excl):
                    continue
                if p.is_dir():
                    _search(p, found, disc, excl)
                elif p.suffix.lower() in LOG_SUFFIXES:
                    found.add(p.resolve())
                else:
                    disc._ignore(p)
            continue
        p = Path(arg)
        if not p.exists():
            msg = f"{arg}: no such file or folder"
            raise BatchInputError(msg)
        if p.is_dir():
            _search(p, found, disc, excl)
        else:
            found.add(p.resolve())
    if not found:
        where = ", ".join(args)
        msg = f"no logs found in {where} (looked for *.mcap, *.bag and ROS 2 bag folders; {disc.ignored_files} other files ignored)"
        raise BatchInputError(msg)
    disc.logs = sorted(found)
    return disc


def _stem(path: Path) -> str:
    name = path.name
    if path.suffix.lower() in LOG_SUFFIXES and not path.is_dir():
        name = path.name[: -len(path.suffix)]
    return _UNSAFE.sub("_", name).strip("._") or "log"


def _kind(path: Path) -> str:
    return "ros2" if path.is_dir() else (path.suffix.lower().lstrip(".") or "log")


def unique_names(logs: list[Path]) -> list[str]:
    """One folder name per log, unique (also ignoring case), stable for the same set of logs.

    See the module docstring for the rule.
    """
    stems = [_stem(p) for p in logs]
    # Same folder, same stem (drive.mcap next to drive.bag): only the container tells them apart.
    same_place = Counter((str(p.parent), s.lower()) for p, s in zip(logs, stems, strict=True))
    stems = [
        f"{s}_{_kind(p)}" if same_place[(str(p.parent), s.lower())] > 1 else s for p, s in zip(logs, stems, strict=True)
    ]
    parents = [[q for q in (_UNSAFE.sub("_", d.name).strip("._") for d in p.parents) if q] for p in logs]
    depth = [0] * len(logs)

    def name(i: int) -> str:
        return "__".join([*reversed(parents[i][: depth[i]]), stems[i]])

    names = [name(i) for i in range(len(logs))]
    while True:
        groups: dict[str, list[int]] = {}
        for i, n in enumerate(names):
            groups.setdefault(n.lower(), []).append(i)
        grow = [i for ix in groups.values() if len(ix) > 1 for i in ix if depth[i] < len(parents[i])]
        if not grow:
            break
        for i in grow:
            depth[i] += 1
            names[i] = name(i)
    # Paths that differ only in case or in characters a folder name cannot hold: number them.
    seen: Counter[str] = Counter()
    for i, n in enumerate(names):
        seen[n.lower()] += 1
        if seen[n.lower()] > 1:
            k = seen[n.lower()]
            while f"{n}_{k}".lower() in seen:
                k += 1
            names[i] = f"{n}_{k}"
            seen[names[i].lower()] += 1
    return names
