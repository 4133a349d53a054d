"""Offline lip-sync over an audio file: one dict per output frame, not paced.

Consumes a WAV/FLAC/OGG file (read through :class:`faced.devices.audio.FileInput` in
large blocks, as fast as possible) and emits, for output frame ``i`` at ``t = i / rate``
seconds, the analysis of the window that ends at ``t``::

    {"i": 0, "t": 0.0, "lipsync": {"kiss": .., "lipsClosed": .., "jaw": ..},
     "voice": false, "weights": {ARKit name: value}}

``weights`` are the ``mapping`` of the three shapes while the voice gate is open and 0
(for the same channels) while it is closed; ``lipsync`` is the paper's raw output.  The
analysis runs once per output frame (``analysis_rate = rate``), with ``smoothness``
converted so that it means the same at any ``rate``.  Frame 0 (t = 0, an empty window)
is all zero; the last frame is the last whole ``1 / rate`` step inside the file.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from typing import Any

import numpy as np

from faced.core import lipsync as ls
from faced.errors import ConfigError


def process_audio(path: str | os.PathLike, rate: float = 60.0, *, threshold: float = 0.5,
                  smoothness: float = 0.6, vocal_tract: float = 1.0,
                  gate: ls.GateParams | dict | None = None,
                  mapping: dict[str, dict[str, float]] | None = None,
                  close_within_jaw: bool = True, reference_rate: int = 48000,
                  remove_dc: bool = True, block: int = 1 << 16, digits: int | None = 5,
                  stats: dict[str, Any] | None = None) -> Iterator[dict]:
    """Yield one frame dict per ``1 / rate`` s of the file (see the module docstring).

    Raises :class:`~faced.errors.DeviceError` for an unreadable or unsupported file and
    ConfigError for out-of-range parameters.  If ``stats`` is a dict it is filled with
    the input's ``rate``, ``frames``, ``channels`` and the analyser's counters
    (``clipped_samples``, ``bad_samples``, ``dc_windows``) when the generator finishes.
    """
    from faced.devices.audio import FileInput

    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not 5.0 <= rate <= 1000.0:
        raise ConfigError("rate", rate, "output frames per second in 5 .. 1000")
    if isinstance(gate, dict):
        from faced import schema
        gate = schema.build(ls.GateParams, gate, "gate")
    params = ls.with_params(ls.LipsyncParams(reference_rate=reference_rate, remove_dc=remove_dc),
                            threshold=threshold, smoothness=smoothness, vocal_tract=vocal_tract,
                            analysis_rate=float(rate))
    table = ls.LipsyncMapping(mapping, close_within_jaw)
    zeros = {n: 0.0 for n in table.names}
    src = FileInput(path, block=block, realtime=False).open()
    analyser = ls.LipsyncAnalyser(src.rate, params, gate)

    def r(v: float) -> float:
        return round(v, digits) if digits is not None else v

    def out(i: int, f: ls.LipsyncFrame) -> dict:
        weights = table.weights(f.kiss, f.lips_closed, f.jaw) if f.voice else zeros
        return {"i": i, "t": r(i / rate),
                "lipsync": {"kiss": r(f.kiss), "lipsClosed": r(f.lips_closed), "jaw": r(f.jaw)},
                "voice": bool(f.voice), "weights": {k: r(v) for k, v in weights.items()}}

    i = 0
    yield out(i, analyser.analyse_window(np.zeros(analyser.n_fft), t=0.0))
    for blk in src.blocks():
        for f in analyser.feed(blk.samples):
            i += 1
            yield out(i, f)
    if stats is not None:
        s = analyser.stats
        stats.update({"rate": src.rate, "frames": src.frames, "channels": src.channels,
                      "format": src.format, "clipped_samples": s.clipped_samples,
                      "bad_samples": s.bad_samples, "dc_windows": s.dc_windows,
                      "output_frames": i + 1})
