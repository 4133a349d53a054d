"""A take as a spreadsheet-friendly CSV table.

Consumes a :class:`~faced.export.take.Take`; emits CSV text with a header row:
``time_s, seq, <52 ARKit names>, headYaw, headPitch, headRoll, eyeYawLeft, eyePitchLeft,
eyeYawRight, eyePitchRight`` (gaze cells empty where unknown).  Pure module.
"""

from __future__ import annotations

import csv
import io
from typing import TextIO

import numpy as np

from faced import channels
from faced.export.take import Take

COLUMNS = ("time_s", "seq") + channels.ARKIT_NAMES + channels.HEAD_NAMES + channels.GAZE_NAMES


def write_csv(take: Take, out: TextIO) -> int:
    """Write the table; returns the number of data rows."""
    w = csv.writer(out, lineterminator="\n")
    w.writerow(COLUMNS)
    for i in range(take.n):
        gaze = ["" if np.isnan(v) else f"{v:.4f}" for v in take.gaze[i]]
        w.writerow([f"{take.times[i]:.6f}", int(take.seq[i])]
                   + [f"{v:.5f}" for v in take.weights[i]]
                   + [f"{v:.4f}" for v in take.head[i]] + gaze)
    return take.n


def csv_text(take: Take) -> str:
    buf = io.StringIO()
    write_csv(take, buf)
    return buf.getvalue()


__all__ = ["COLUMNS", "write_csv", "csv_text"]
