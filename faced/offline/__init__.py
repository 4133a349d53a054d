"""Offline processing: run faced's pure analyses over files as fast as they can be read.

``faced process`` (faced/commands/process.py) writes what these generators yield as
JSON lines.  :func:`process_audio` handles ``--audio FILE``; :mod:`faced.offline.video`
reads videos, image folders and landmark files.  Submodules are imported when used, so
``faced process VIDEO`` does not import the audio analysis.
"""

from __future__ import annotations

from typing import Any

__all__ = ["process_audio"]


def __getattr__(name: str) -> Any:
    if name == "process_audio":
        from faced.offline.audio import process_audio
        return process_audio
    raise AttributeError(f"module 'faced.offline' has no attribute {name!r}")
