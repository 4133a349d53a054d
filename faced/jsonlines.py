"""JSON lines (one JSON value per line): the one reader behind faced's line-based files
(takes from ``faced record``, landmark tracks, ``faced fit`` targets).

Pure (standard library).  :func:`records` consumes lines and emits ``(line number, value)``
for every non-blank line; a line that is not valid JSON comes out as a :class:`BadLine`
instead of raising, so each caller keeps its own policy (stop at a truncated take, count
and skip in a track, reject a target file).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any

__all__ = ["BadLine", "records"]


@dataclass(frozen=True)
class BadLine:
    """A line that is not JSON: ``msg`` and ``colno`` from the decoder, ``text`` the line."""

    msg: str
    colno: int
    text: str


def records(lines: Iterable[str]) -> Iterator[tuple[int, Any]]:
    """``(1-based line number, decoded value or BadLine)`` for each non-blank line."""
    for number, line in enumerate(lines, start=1):
        text = line.strip()
        if not text:
            continue
        try:
            yield number, json.loads(text)
        except json.JSONDecodeError as err:
            yield number, BadLine(err.msg, err.colno, text)
