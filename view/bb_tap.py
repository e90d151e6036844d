"""Reads the blackboard writes of each tick from py_trees' activity stream without taking them
from anyone else.

The episode logger drains the activity stream every tick by swapping in a new list
(``items, stream.data = stream.data, []``). The web view must see the same writes whether a
logger runs before it, after it, or not at all, so this tap never swaps: it remembers the list it
was reading and how far it got. When the list was swapped since, it reads the rest of the old one
(the logger does not change it in place) and starts on the new one. With no logger, nobody
swaps; the tap trims what it has read once the list grows long.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import py_trees

#: The activity types that change a key (reads and refusals are not shown).
WRITES = frozenset({"INITIALISED", "WRITE", "UNSET"})
#: Read items kept in an activity list nobody drains before they are trimmed.
TRIM_AT = 4096


@dataclass
class Write:
    """One change of a key: ``op`` (INITIALISED, WRITE, UNSET), the writer and the new value."""

    key: str
    op: str
    client: str
    value: Any


_BB = py_trees.blackboard.Blackboard


def _stream(tap: ActivityTap) -> Any:
    bb = _BB
    if bb.activity_stream is None:  # off, or cleared by Blackboard.clear(): (re-)enable
        bb.enable_activity_stream(maximum_size=10**7)
        tap.enabled_it = True
    return bb.activity_stream


class ActivityTap:
    """Non-consuming reader of py_trees' blackboard activity stream (enabled if it is off); it
    follows the stream from when it is made, so make it before the run's first tick."""

    def __init__(self) -> None:
        #: The tap turned the stream on (and turns it off again in :meth:`close`).
        self.enabled_it = False
        data = _stream(self).data
        self._list: list[Any] | None = data
        self._seen = len(data)
        #: The list was swapped by someone else since the last read before this one or at it
        #: (an episode logger drains the stream: read it every tick).
        self.swapped = False

    def has_new(self) -> bool:
        """Whether :meth:`read` would find anything (cheap: most ticks write nothing)."""
        stream = _BB.activity_stream
        return stream is None or stream.data is not self._list or len(stream.data) != self._seen

    def read(self) -> list[Write]:
        """The writes since the last call, in order."""
        stream = _BB.activity_stream
        data: list[Any] = stream.data if stream is not None else _stream(self).data
        if data is self._list and len(data) == self._seen:
            return []  # nothing new (most ticks)
        items: list[Any] = []
        self.swapped = data is not self._list
        if self._list is not None and data is not self._list:
            items.extend(self._list[self._seen :])  # the rest of the list someone swapped out
            self._seen = 0
        self._list = data
        items.extend(data[self._seen :])
        self._seen = len(data)
        if self._seen > TRIM_AT:  # nobody drains this list: drop what has been read
            del data[: self._seen]
            self._seen = 0
        return [
            Write(it.key, it.activity_type, it.client_name, it.current_value)
            for it in items
            if it.activity_type in WRITES
        ]

    def close(self) -> None:
        """Stop following; turn the stream off if this tap turned it on (nobody else would drain
        it, and every blackboard access of later runs would be kept)."""
        if self.enabled_it and _BB.activity_stream is not None:
            _BB.disable_activity_stream()
        self.enabled_it = False
        self._list = None
