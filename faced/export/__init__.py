"""Recording and export: takes (JSON lines) -> glTF animations and CSV tables.

``read_take(lines)`` -> (Take, Stop | None); ``export_animation(take, character_glb)`` ->
(glb bytes, ExportReport); ``write_csv(take, file)``.  ``faced.export.recorder`` is the
ZeroMQ adapter behind ``faced record``.
"""

from __future__ import annotations

from faced.export.animation import ExportReport, export_animation
from faced.export.table import write_csv
from faced.export.take import Stop, Take, TakeError, read_take

__all__ = ["ExportReport", "Stop", "Take", "TakeError", "export_animation", "read_take", "write_csv"]
