"""Warnings about what a log claims: counted, reported, never silently taken as fact.

A :class:`Finding` is one kind of implausible content on one topic (a summary whose CRC does
not match, a quaternion that is not of unit length, a TF loop, stamps that go backwards, ...)
with how often it was seen and the index of the first message it was seen in. Readers, the
pose source and the decoders collect them in a :class:`Findings`; ``info``, ``convert`` and
``run`` report them under ``warnings`` (``--strict`` turns any of them into exit code 1).

:data:`KINDS` says, for every kind, what is checked and what fencesctl does about it; the
README's table says the same.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any

KINDS: dict[str, str] = {
    "summary_crc": "MCAP summary section fails its CRC (footer): the summary is ignored and every figure "
    "comes from a scan of the data section",
    "metadata_count": "ROS 2 metadata.yaml claims other message counts or times than the storage holds: "
    "the counted figures are used",
    "truncated": "a recovered MCAP file is cut: messages up to the cut are used",
    "out_of_order": "log times go backwards in a linearly read MCAP file: messages are used in file order",
    "bad_quaternion": "a TF / static TF / odometry / pose quaternion is not of unit length (|q|^2 off by more "
    "than 0.01, as tf2 rejects): the transform or pose is skipped; closer ones are normalised",
    "invalid_pose": "a TF / odometry / pose sample holds NaN or inf: the sample is skipped",
    "tf_loop": "TF edges form a loop: the loop's static edge seen last (else its dynamic edge seen last) is "
    "ignored, and the pose source is chosen without it",
    "pose_stamp_backwards": "a pose or TF sample is stamped before the previous one on its topic and edge: "
    "samples are sorted by stamp",
    "pose_stamp_duplicate": "a pose or TF sample repeats the stamp of another: the last one in the log is kept",
    "stamp_backwards": "a reading is stamped before the previous reading of its sensor (topic and frame): "
    "it is skipped",
    "stamp_duplicate": "a reading repeats the stamp of the previous reading of its sensor: it is skipped",
    "implausible_fov": "a Range / MultiEchoRange field_of_view outside (0, pi] rad: the reading is skipped",
    "implausible_limits": "range_min >= range_max (or a limit not finite or negative): the reading is skipped",
    "malformed_reading": "a reading whose fields contradict each other (beam count vs angles, no beams, "
    "amplitudes vs ranges, non-finite angles): the reading is skipped",
}
"""Every kind of finding and what fencesctl does with it."""


@dataclass(frozen=True)
class Finding:
    """One kind of implausible content on one topic.

    Attributes:
        kind: a key of :data:`KINDS`.
        topic: the topic it was seen on (``""`` for the whole file).
        count: how many messages (or samples, edges) it concerns.
        first_index: index within the topic of the first message concerned (``None`` when
            it is not about single messages, e.g. a summary CRC).
        detail: one line for a person: what was seen and what was done.
    """

    kind: str
    topic: str
    count: int
    first_index: int | None
    detail: str

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready ``{kind, topic, count, first_index, detail}``."""
        return {
            "kind": self.kind,
            "topic": self.topic,
            "count": self.count,
            "first_index": self.first_index,
            "detail": self.detail,
        }


class Findings:
    """Findings merged by ``(kind, topic)``: counts add up, the first index and detail stay the first."""

    def __init__(self, items: Iterable[Finding] = ()) -> None:
        self._items: dict[tuple[str, str], Finding] = {}
        self.extend(items)

    def add(self, kind: str, topic: str, count: int = 1, first_index: int | None = None, detail: str = "") -> None:
        """Record ``count`` more occurrences of ``kind`` on ``topic``.

        Raises:
            ValueError: for a kind not in :data:`KINDS` (a programming error).
        """
        if kind not in KINDS:
            msg = f"unknown finding kind {kind!r}; known: {sorted(KINDS)}"
            raise ValueError(msg)
        if count <= 0:
            return
        key = (kind, topic)
        prev = self._items.get(key)
        if prev is None:
            self._items[key] = Finding(kind, topic, int(count), first_index, detail or KINDS[kind])
            return
        first = prev.first_index
        if first_index is not None and (first is None or first_index < first):
            first = first_index
        self._items[key] = Finding(kind, topic, prev.count + int(count), first, prev.detail)

    def extend(self, items: Iterable[Finding]) -> None:
        """Merge other findings in."""
        for f in items:
            self.add(f.kind, f.topic, f.count, f.first_index, f.detail)

    def __iter__(self) -> Iterator[Finding]:
        return iter(self._items.values())

    def __len__(self) -> int:
        return len(self._items)

    def __bool__(self) -> bool:
        return bool(self._items)

    def as_list(self) -> list[dict[str, Any]]:
        """JSON-ready list, in the order the findings were first made."""
        return [f.as_dict() for f in self]
