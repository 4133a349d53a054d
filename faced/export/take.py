"""Takes: recorded frames as JSON lines, and reading them back into arrays.

A take file (``faced record``) is UTF-8 JSON lines: line 1 is a header
``{"faced_take": 1, "zmq": ..., "started": unix s, "version": ..., "protocol": 1}``,
then one line per published frame ``{"recv": unix s, "frame": {protocol frame map}}``.
A line holding a bare frame map (with ``weights``) is accepted too.

:func:`read_take` consumes the lines and emits a :class:`Take` (times, 52 weights, head
angles and quaternions, gaze) plus, if the file stops being valid (a truncated last
line, a corrupt line), a :class:`Stop` saying at which line and why: everything before
it is kept.  Pure module (standard library, numpy).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from faced import channels, jsonlines
from faced.errors import FacedError

TAKE_FORMAT = 1


class TakeError(FacedError):
    """A take file has no usable frame."""


@dataclass(frozen=True)
class Stop:
    line: int          # 1-based line number of the first line that is not a valid frame
    reason: str

    def __str__(self) -> str:
        return f"line {self.line}: {self.reason}"


@dataclass(frozen=True)
class Take:
    """Frames of a take as arrays (n frames)."""

    times: np.ndarray        # (n,) seconds from the first frame, strictly increasing
    t0: float                # Unix seconds of the first frame
    seq: np.ndarray          # (n,) int
    weights: np.ndarray      # (n, 52) in ARKIT_NAMES order, clipped to [0, 1]
    head: np.ndarray         # (n, 3) yaw, pitch, roll degrees
    head_quat: np.ndarray    # (n, 4) x, y, z, w (glTF frame)
    gaze: np.ndarray         # (n, 4) left yaw, left pitch, right yaw, right pitch (NaN if unknown)
    dropped_times: int = 0   # frames skipped because their time did not increase
    last_line: int = 0       # line number of the last frame read

    @property
    def n(self) -> int:
        return int(self.times.size)

    @property
    def duration(self) -> float:
        return float(self.times[-1]) if self.n else 0.0

    @property
    def gaze_known(self) -> np.ndarray:
        return ~np.isnan(self.gaze[:, 0])


def header(zmq: str, started: float, version: str, protocol: int) -> dict:
    return {"faced_take": TAKE_FORMAT, "zmq": zmq, "started": started, "version": version,
            "protocol": protocol}


@functools.lru_cache(maxsize=1024)
def _arkit_index(name: str) -> int | None:
    canon = channels.canonical(name)
    if canon is None or channels.INDEX[canon] >= channels.N_ARKIT:
        return None
    return channels.INDEX[canon]


def _num(x: object) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def parse_frame(obj: object) -> tuple[float, int, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t, seq, weights[52], head[3], quat[4], gaze[4]) of one line's object; ValueError
    says what is wrong."""
    if not isinstance(obj, dict):
        raise ValueError(f"expected a JSON object, got {type(obj).__name__}")
    frame = obj.get("frame", obj)
    if not isinstance(frame, dict) or not isinstance(frame.get("weights"), dict):
        raise ValueError("no frame with a 'weights' map")
    t_raw = frame.get("t", obj.get("recv"))
    if not _num(t_raw):
        raise ValueError(f"frame time 't' = {t_raw!r}; allowed: Unix seconds")
    t = float(t_raw)  # type: ignore[arg-type]  # _num checked it
    w = np.zeros(channels.N_ARKIT)
    idx, vals, names = [], [], []
    for name, value in frame["weights"].items():
        i = _arkit_index(str(name))
        if i is not None:
            idx.append(i)
            vals.append(value)
            names.append(name)
    try:
        arr = np.array(vals, dtype=float)
        ok = bool(np.isfinite(arr).all()) and not any(type(v) is bool for v in vals)
    except (TypeError, ValueError):
        ok = False
    if not ok:
        bad = next(k for k, v in enumerate(vals) if not _num(v))
        raise ValueError(f"weight {names[bad]} = {vals[bad]!r}; allowed: a number in [0, 1]")
    w[idx] = arr
    np.clip(w, 0.0, 1.0, out=w)
    head = frame.get("head") or {}
    angles = np.array([float(head.get(k, 0.0)) if _num(head.get(k, 0.0)) else math.nan
                       for k in ("yaw", "pitch", "roll")])
    if np.isnan(angles).any():
        raise ValueError(f"head angles {head!r}; allowed: numbers (degrees)")
    q = head.get("quat")
    if isinstance(q, list) and len(q) == 4 and all(_num(v) for v in q) and any(q):
        quat = np.array(q, dtype=float)
        quat /= np.linalg.norm(quat)
    else:
        quat = np.array(channels.euler_to_quat(*angles))
    gaze = np.full(4, math.nan)
    g = frame.get("gaze")
    if isinstance(g, dict):
        for i, side in enumerate(("left", "right")):
            e = g.get(side) or {}
            if _num(e.get("yaw")) and _num(e.get("pitch")):
                gaze[2 * i], gaze[2 * i + 1] = float(e["yaw"]), float(e["pitch"])
    seq = frame.get("seq", -1)
    return float(t), int(seq) if _num(seq) else -1, w, angles, quat, gaze


def read_take(lines: Iterable[str]) -> tuple[Take, Stop | None]:
    """Read take lines; stops at the first invalid line and reports it."""
    ts: list[float] = []
    seqs: list[int] = []
    ws: list[Any] = []
    heads: list[Any] = []
    quats: list[Any] = []
    gazes: list[Any] = []
    stop: Stop | None = None
    dropped = 0
    last_line = 0
    for number, obj in jsonlines.records(lines):
        if isinstance(obj, jsonlines.BadLine):
            stop = Stop(number, f"not valid JSON ({obj.msg} at column {obj.colno}); "
                                "the recording looks truncated or corrupt here")
            break
        if isinstance(obj, dict) and "faced_take" in obj:
            if obj["faced_take"] != TAKE_FORMAT:
                stop = Stop(number, f"take format {obj['faced_take']!r}; allowed: {TAKE_FORMAT}")
                break
            continue
        try:
            t, seq, w, h, q, g = parse_frame(obj)
        except (ValueError, TypeError) as err:
            stop = Stop(number, str(err))
            break
        if ts and t <= ts[-1]:
            dropped += 1
            continue
        ts.append(t)
        seqs.append(seq)
        ws.append(w)
        heads.append(h)
        quats.append(q)
        gazes.append(g)
        last_line = number
    if not ts:
        where = f" ({stop})" if stop else ""
        raise TakeError(f"no valid frame in the take{where}; allowed: lines written by `faced record`")
    times = np.array(ts)
    take = Take(times=times - times[0], t0=float(times[0]), seq=np.array(seqs), weights=np.array(ws),
                head=np.array(heads), head_quat=np.array(quats), gaze=np.array(gazes),
                dropped_times=dropped, last_line=last_line)
    return take, stop


__all__ = ["TAKE_FORMAT", "TakeError", "Stop", "Take", "header", "parse_frame", "read_take"]
