"""Every bad input through every command: no traceback, a documented exit code, one line, nothing left behind.

For each case of :mod:`tests.corpus.make_corpus` the seven commands ``info``, ``convert``,
``run``, ``render``, ``fuse``, ``extract`` and ``metrics grid`` run in-process (Typer's
CliRunner); a pipeline case replaces ``info`` by ``pipeline validate`` and ``pipeline show``
and is given with ``--pipeline`` to the others, on a valid log or stage folder. Each run must:

* raise no exception but ``SystemExit`` and print no traceback;
* exit with 0, 1 (bad input) or 4 (nothing usable);
* on failure print exactly one line on stderr, ``fencesctl <command>: ...``, naming one of the
  paths it was given, and leave its output folder without a file;
* on success leave no hidden temporary in its output folder;
* leave every input byte-identical.

The default suite runs a representative subset (every kind of class, 41 cases, ~290 runs); set
``FENCESCTL_FULL_CORPUS=1`` for all of them (205 cases, ~1,460 runs).
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from fencesctl.cli.app import app
from tests.corpus.make_corpus import Case, build_corpus

FULL = os.environ.get("FENCESCTL_FULL_CORPUS") == "1"
DOCUMENTED_EXITS = {0, 1, 4}
runner = CliRunner()


def _good_stage(log: Path) -> Path:
    out = log.parent / "valid_stage"
    result = runner.invoke(app, ["run", str(log), "-o", str(out), "-q"])
    assert result.exit_code == 0, result.stderr
    return out


@pytest.fixture(scope="session")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Case]:
    root = tmp_path_factory.mktemp("corpus")
    return {c.name: c for c in build_corpus(root, _good_stage, full=FULL)}


SHARDS = 8
"""The cases are run in this many tests (case ``i`` in shard ``i % SHARDS``), so that xdist spreads
them over its workers without listing the generated cases at collection time."""


def _digest(path: Path) -> dict[str, str]:
    """Hash of every file at or below ``path`` (empty for a missing path)."""
    if path.is_file():
        return {path.name: hashlib.sha256(path.read_bytes()).hexdigest()}
    if path.is_dir():
        return {
            str(p.relative_to(path)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(path.rglob("*"))
            if p.is_file()
        }
    return {}


def _commands(case: Case, valid_log: Path, valid_stage: Path, out: Path) -> list[tuple[str, list[str], Path | None]]:
    """``(command name, argv, output path or None)`` for every run of one case."""
    p = str(case.path)
    if case.kind == "pipeline":
        log, stage, extra = str(valid_log), str(valid_stage), ["--pipeline", p]
        first: list[tuple[str, list[str], Path | None]] = [
            ("pipeline validate", ["pipeline", "validate", p], None),
            ("pipeline show", ["pipeline", "show", p], None),
        ]
    else:
        log, stage, extra = p, p, []
        first = [("info", ["info", p, "--json"], None)]
    return [
        *first,
        ("convert", ["convert", log, "-o", str(out / "convert"), "-q", *extra], out / "convert"),
        ("run", ["run", log, "-o", str(out / "run"), "-q", *extra], out / "run"),
        # small pictures: the corpus tests the error paths, not the drawing
        (
            "render",
            [
                "render",
                log,
                "-o",
                str(out / "render"),
                "--limit",
                "1",
                "--extent-m",
                "3",
                "--resolution-m",
                "0.1",
                *extra,
            ],
            out / "render",
        ),
        ("fuse", ["fuse", stage, "-o", str(out / "fuse"), "-q", *extra], out / "fuse"),
        ("extract", ["extract", stage, "-o", str(out / "extract"), *extra], out / "extract"),
        (
            "metrics grid",
            ["metrics", "grid", stage, "--json", "--parquet", str(out / "metrics" / "m.parquet"), *extra],
            out / "metrics",
        ),
    ]


def _files_below(path: Path) -> list[Path]:
    return [p for p in path.rglob("*") if p.is_file()] if path.is_dir() else ([path] if path.exists() else [])


@pytest.mark.parametrize("shard", range(SHARDS))
def test_bad_input_through_every_command(corpus: dict[str, Case], shard: int, tmp_path: Path) -> None:
    cases = list(corpus.values())[shard::SHARDS]
    assert cases
    problems: list[str] = []
    for case in cases:
        problems += _check_case(case, tmp_path)
    assert not problems, "\n".join(problems)


def test_corpus_holds_every_class(corpus: dict[str, Case]) -> None:
    names = set(corpus)
    kinds = {c.kind for c in corpus.values()}
    assert kinds == {"log", "stage", "pipeline"}
    assert len(corpus) >= (200 if FULL else 35)
    for prefix in (
        "mcap_truncated",
        "ros1_truncated",
        "ros2_truncated",
        "mcap_flipped",
        "ros1_flipped",
        "ros2_flipped",
    ):
        assert any(n.startswith(prefix) for n in names), prefix
    for name in (
        "scan_all_nan",
        "multi_echo_5000_echoes",
        "tf_loop_3",
        "odom_all_nan",
        "pipeline_not_utf8",
        "grid_nan",
    ):
        assert name in names


def _check_case(case: Case, tmp_path: Path) -> list[str]:
    name = case.name
    valid_log = case.path.parent / "valid_mcap.mcap"
    valid_stage = valid_log.parent / "valid_stage"
    inputs = [case.path, valid_log, valid_stage]
    before = {str(p): _digest(p) for p in inputs}
    problems: list[str] = []
    for command, argv, out in _commands(case, valid_log, valid_stage, tmp_path / "out"):
        result = runner.invoke(app, argv)
        text = f"{command} on {name}: exit {result.exit_code}"
        if result.exception is not None and not isinstance(result.exception, SystemExit):
            problems.append(f"{text}: raised {type(result.exception).__name__}: {result.exception}")
            continue
        if "Traceback" in result.output or "Traceback" in result.stderr:
            problems.append(f"{text}: printed a traceback")
        if result.exit_code not in DOCUMENTED_EXITS:
            problems.append(f"{text}: not a documented exit code")
        leftovers = [p for p in _files_below(out) if p.name.startswith(".")] if out is not None else []
        if result.exit_code != 0:
            lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
            if len(lines) != 1 or not lines[0].startswith(f"fencesctl {command}: "):
                problems.append(f"{text}: stderr is not one 'fencesctl {command}:' line: {lines!r}")
            named = [str(case.path), case.path.name, str(valid_log), str(valid_stage)]
            if lines and not any(n in lines[0] for n in named):
                problems.append(f"{text}: the error line names no input: {lines[0]!r}")
            if out is not None and _files_below(out):
                problems.append(f"{text}: left files in its output folder: {_files_below(out)}")
        if leftovers:
            problems.append(f"{text}: left temporaries {leftovers}")
        if out is not None and out.exists():
            shutil.rmtree(out)
    after = {str(p): _digest(p) for p in inputs}
    if after != before:
        problems.append(f"{name}: an input changed")
    return problems
