"""Which logs a batch finds, and their output folder names."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from fencesctl.pipeline.batch_inputs import BatchInputError, discover, unique_names


def _tree(root: Path) -> Path:
    (root / "a" / "deep").mkdir(parents=True)
    (root / "a" / "drive.mcap").write_bytes(b"x")
    (root / "a" / "deep" / "car.bag").write_bytes(b"x")
    bag = root / "b" / "indoor"
    bag.mkdir(parents=True)
    (bag / "metadata.yaml").write_text("x")
    (bag / "indoor.db3").write_bytes(b"x")
    (bag / "inner.mcap").write_bytes(b"x")  # part of the bag, not a log of its own
    (root / "notes.txt").write_text("not a log")
    (root / "a" / "README.md").write_text("not a log")
    (root / ".hidden.mcap").write_bytes(b"x")
    (root / "out" / "drive").mkdir(parents=True)
    (root / "out" / "drive" / "fences.mcap").write_bytes(b"x")  # the batch's own output
    return root


def test_folder_search_finds_the_three_formats_and_counts_other_files(tmp_path: Path) -> None:
    root = _tree(tmp_path)
    disc = discover([str(root)], exclude=root / "out")
    assert disc.logs == sorted(
        [
            (root / "a" / "drive.mcap").resolve(),
            (root / "a" / "deep" / "car.bag").resolve(),
            (root / "b" / "indoor").resolve(),
        ]
    )
    assert disc.ignored_files == 2  # notes.txt, README.md; hidden files and the bag's own files are not counted


def test_a_named_file_is_always_a_log_and_duplicates_run_once(tmp_path: Path) -> None:
    root = _tree(tmp_path)
    disc = discover([str(root / "notes.txt"), str(root / "a"), str(root / "a" / "drive.mcap")])
    assert disc.logs == sorted(
        [
            (root / "notes.txt").resolve(),
            (root / "a" / "drive.mcap").resolve(),
            (root / "a" / "deep" / "car.bag").resolve(),
        ]
    )


def test_globs_filter_like_a_folder_search(tmp_path: Path) -> None:
    root = _tree(tmp_path)
    disc = discover([str(root / "a" / "*"), str(root / "nothing*.mcap")])
    # a/* matches drive.mcap, README.md and the folder deep/ (searched)
    assert disc.logs == sorted([(root / "a" / "drive.mcap").resolve(), (root / "a" / "deep" / "car.bag").resolve()])
    assert disc.ignored_files == 1
    assert disc.empty_patterns == [str(root / "nothing*.mcap")]
    recursive = discover([str(root / "**" / "*.bag")])
    assert recursive.logs == [(root / "a" / "deep" / "car.bag").resolve()]


def test_missing_argument_and_no_logs_are_one_clear_error(tmp_path: Path) -> None:
    with pytest.raises(BatchInputError, match=r"nope: no such file or folder"):
        discover([str(tmp_path / "nope")])
    (tmp_path / "x.txt").write_text("x")
    with pytest.raises(BatchInputError, match=r"no logs found .* 1 other files ignored"):
        discover([str(tmp_path)])


def test_names_are_stems_and_collisions_get_parents_then_the_container() -> None:
    logs = [
        Path("/d/a/drive.mcap"),
        Path("/d/b/drive.mcap"),
        Path("/d/c/street.mcap"),
        Path("/d/c/street.bag"),
        Path("/d/c/park.bag"),
    ]
    assert unique_names(logs) == ["a__drive", "b__drive", "street_mcap", "street_bag", "park"]


@given(
    st.lists(
        st.tuples(
            st.sampled_from(["a", "b", "A", "x y"]),
            st.sampled_from(["p", "q", "a"]),
            st.sampled_from(["drive", "Drive", "d.v"]),
            st.sampled_from([".mcap", ".bag", ".MCAP"]),
        ),
        min_size=1,
        max_size=12,
        unique=True,
    )
)
def test_names_are_unique_whatever_the_paths(parts: list[tuple[str, str, str, str]]) -> None:
    logs = [Path("/root") / a / b / f"{c}{s}" for a, b, c, s in parts]
    names = unique_names(logs)
    assert len({n.lower() for n in names}) == len(logs)  # case-insensitive file systems too
    assert all(n and "/" not in n and not n.startswith(".") for n in names)
    assert unique_names(logs) == names  # deterministic
