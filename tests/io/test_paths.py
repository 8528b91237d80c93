"""The path guard and the staged output folder: inputs are never replaced, outputs never half-exist."""

from __future__ import annotations

from pathlib import Path

import pytest

from fencesctl.core.errors import OutputError
from fencesctl.io.atomic import atomic_path, staged_folder
from fencesctl.io.paths import check_output_folder, check_output_path, looks_like_ros2_bag


def _file(path: Path, text: str = "x") -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path


def test_output_folder_that_is_or_contains_an_input_is_refused_even_with_force(tmp_path: Path) -> None:
    log = _file(tmp_path / "logs" / "fences.mcap")
    for out in (tmp_path / "logs", tmp_path):
        with pytest.raises(OutputError, match="contains the input"):
            check_output_folder(out, ["fences.mcap"], [log], force=True)
    with pytest.raises(OutputError, match="is the input"):
        check_output_folder(log, [], [log], force=True)


def test_output_name_that_would_replace_an_input_is_refused(tmp_path: Path) -> None:
    log = _file(tmp_path / "a" / "fences.mcap")
    out = tmp_path / "b"
    out.mkdir()
    (out / "fences.mcap").symlink_to(log)  # replacing the link's target would replace the input
    with pytest.raises(OutputError, match="is the input"):
        check_output_folder(out, ["fences.mcap"], [log], force=True)


def test_output_inside_an_input_folder_is_refused(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    _file(bag / "metadata.yaml")
    with pytest.raises(OutputError, match="inside the input folder"):
        check_output_folder(bag / "out", ["fences.mcap"], [bag], force=True)


def test_earlier_outputs_need_force_and_folders_are_never_replaced(tmp_path: Path) -> None:
    log = _file(tmp_path / "log.mcap")
    out = tmp_path / "out"
    _file(out / "fences.mcap")
    with pytest.raises(OutputError, match="--force"):
        check_output_folder(out, ["fences.mcap", "vertices.parquet"], [log], force=False)
    check_output_folder(out, ["fences.mcap", "vertices.parquet"], [log], force=True)
    (out / "vertices.parquet").mkdir()
    with pytest.raises(OutputError, match="is a folder"):
        check_output_folder(out, ["vertices.parquet"], [log], force=True)
    check_output_folder(tmp_path / "new", ["fences.mcap"], [log], force=False)  # a new folder is fine


def test_single_output_file_rules(tmp_path: Path) -> None:
    run = tmp_path / "run"
    fences = _file(run / "fences.mcap")
    with pytest.raises(OutputError, match="contains the input"):
        check_output_path(run, [fences], force=True)
    other = tmp_path / "other"
    other.mkdir()
    with pytest.raises(OutputError, match="is a folder"):
        check_output_path(other, [fences], force=True)
    existing = _file(tmp_path / "m.parquet")
    with pytest.raises(OutputError, match="--force"):
        check_output_path(existing, [fences], force=False)
    check_output_path(existing, [fences], force=True)


def test_only_a_ros2_bag_folder_may_be_replaced_and_only_with_force(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    _file(bag / "metadata.yaml")
    _file(bag / "bag_0.db3")
    assert looks_like_ros2_bag(bag)
    with pytest.raises(OutputError, match="--force"):
        check_output_path(bag, [], force=False, bag_folder=True)
    check_output_path(bag, [], force=True, bag_folder=True)
    _file(bag / "notes.txt")
    assert not looks_like_ros2_bag(bag)
    with pytest.raises(OutputError, match="not a ROS 2 bag"):
        check_output_path(bag, [], force=True, bag_folder=True)


def test_atomic_path_never_replaces_a_folder(tmp_path: Path) -> None:
    (tmp_path / "grid.npz").mkdir()
    _file(tmp_path / "grid.npz" / "keep.txt")
    with pytest.raises(OutputError, match="is a folder"), atomic_path(tmp_path / "grid.npz") as tmp:
        tmp.write_text("new", encoding="utf-8")
    assert (tmp_path / "grid.npz" / "keep.txt").read_text(encoding="utf-8") == "x"


class BoomError(Exception):
    pass


def _stage(out: Path, files: dict[str, str], fail: type[BaseException] | None = None, *, replace: bool = True) -> None:
    """Stage ``files`` into ``out``, raising ``fail`` inside the block if given."""
    with staged_folder(out, replace=replace) as staging:
        for name, text in files.items():
            _file(staging / name, text)
        if fail is not None:
            raise fail


@pytest.mark.parametrize("kind", [BoomError, KeyboardInterrupt])
def test_staged_folder_failure_leaves_the_folder_as_it_was(tmp_path: Path, kind: type[BaseException]) -> None:
    out = tmp_path / "out"
    _file(out / "fences.mcap", "old")
    with pytest.raises(kind):
        _stage(out, {"fences.mcap": "new", "grid.npz": "new"}, kind)
    assert sorted(p.name for p in out.iterdir()) == ["fences.mcap"]
    assert (out / "fences.mcap").read_text(encoding="utf-8") == "old"


def test_staged_folder_removes_the_folders_it_created_on_failure_or_when_empty(tmp_path: Path) -> None:
    out = tmp_path / "a" / "b" / "out"
    with pytest.raises(BoomError):
        _stage(out, {"x.png": "x"}, BoomError)
    assert not (tmp_path / "a").exists()
    with staged_folder(out):
        pass
    assert not (tmp_path / "a").exists()


def test_staged_folder_commits_all_files_and_refuses_replacing_without_replace(tmp_path: Path) -> None:
    out = tmp_path / "out"
    with staged_folder(out) as staging:
        _file(staging / "fences.mcap", "1")
        _file(staging / "grid.npz", "1")
    assert {p.name: p.read_text(encoding="utf-8") for p in out.iterdir()} == {"fences.mcap": "1", "grid.npz": "1"}
    with pytest.raises(OutputError, match="--force"):
        _stage(out, {"grid.png": "2", "grid.npz": "2"}, replace=False)
    assert {p.name: p.read_text(encoding="utf-8") for p in out.iterdir()} == {"fences.mcap": "1", "grid.npz": "1"}
