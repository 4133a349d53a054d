"""Offline processing: run faced's pure analyses over files as fast as they can be read.

``faced process`` (faced/commands/process.py) writes what these generators yield as
JSON lines.  :func:`process_audio` handles ``--audio FILE``.
"""

from faced.offline.audio import process_audio

__all__ = ["process_audio"]
