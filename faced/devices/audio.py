"""Audio inputs with the seam at the audio block.

Every input yields :class:`AudioBlock` objects: a mono ``float32`` numpy array (values
nominally in [-1, 1]), its sample rate and the monotonic time at which its last sample
was captured (or, for a paced file, was due).  The lip-sync source consumes blocks from
any of them the same way; tests feed real files and real PulseAudio streams through the
same code.

* :class:`~faced.devices.microphone.MicrophoneInput` - PortAudio through
  ``sounddevice`` (in :mod:`faced.devices.microphone`; its names stay importable here).
* :class:`FileInput` - WAV/FLAC/OGG (anything libsndfile reads) through ``soundfile``,
  paced in real time or as fast as possible, optionally looping.
* :class:`PcmStreamInput` - raw interleaved PCM from a binary stream (standard input):
  s16le, s16be, s24le, s32le, f32le, f64le, u8.

``blocks(stop)`` is a generator run on the caller's thread; it returns when ``stop`` is
set (or the file ends).  Errors that end an input raise :class:`~faced.errors.DeviceError`
with what failed, the value and what is allowed.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, BinaryIO

import numpy as np

from faced.errors import DeviceError

__all__ = ["FILE_FORMATS", "PCM_FORMATS", "AudioBlock", "FileInput", "PcmStreamInput", "decode_pcm",
           "read_file"]

StateCallback = Callable[[str, str], None]      # (state, message): "ok" | "waiting" | "error"
CountCallback = Callable[[str, int], None]      # (counter name, increment)

FILE_FORMATS = ("WAV", "FLAC", "OGG")
PCM_FORMATS: dict[str, tuple[str, int]] = {
    # name: (numpy dtype or "s24", bytes per sample)
    "s16le": ("<i2", 2), "s16be": (">i2", 2), "s24le": ("s24", 3), "s32le": ("<i4", 4),
    "f32le": ("<f4", 4), "f64le": ("<f8", 8), "u8": ("u1", 1),
}


@dataclass(frozen=True, slots=True)
class AudioBlock:
    """``samples``: mono float32; ``rate``: Hz; ``t``: monotonic time of the last sample."""

    samples: np.ndarray
    rate: int
    t: float


def _mono(a: np.ndarray) -> np.ndarray:
    if a.ndim == 2:
        a = a[:, 0] if a.shape[1] == 1 else a.mean(axis=1)
    return np.ascontiguousarray(a, dtype=np.float32)


def _noop_state(state: str, message: str) -> None:
    pass


def _noop_count(name: str, n: int) -> None:
    pass


# ---------------------------------------------------------------------------------------
# Files
# ---------------------------------------------------------------------------------------
class FileInput:
    """An audio file read block by block.

    ``realtime`` paces blocks on the monotonic clock (for the daemon); otherwise blocks
    come as fast as they are read (offline).  ``loop`` starts again at the end.
    ``open()`` checks the file at once and raises DeviceError if it cannot be read.
    """

    def __init__(self, path: str | os.PathLike[str], block: int = 1024, realtime: bool = True,
                 loop: bool = False, clock: Callable[[], float] = time.monotonic) -> None:
        if not isinstance(block, int) or not 16 <= block <= 1 << 20:
            raise DeviceError(f"audio block size {block!r} is out of range; allowed: 16 .. 1048576 frames")
        self.path = os.fspath(path)
        self.block = block
        self.realtime = realtime
        self.loop = loop
        self.clock = clock
        self.rate = 0
        self.channels = 0
        self.frames = 0
        self.format = ""

    def open(self) -> FileInput:
        """Read the header (rate, channels, length); DeviceError if unreadable."""
        info = _file_info(self.path)
        self.rate, self.channels, self.frames, self.format = (
            int(info.samplerate), int(info.channels), int(info.frames), str(info.format))
        return self

    def blocks(self, stop: threading.Event | None = None) -> Iterator[AudioBlock]:
        import soundfile as sf

        if not self.rate:
            self.open()
        stop = stop or threading.Event()
        try:
            f = sf.SoundFile(self.path)
        except Exception as err:
            raise DeviceError(f"cannot open audio file {self.path!r}: {err}") from err
        with f:
            start = self.clock()
            done = 0
            while not stop.is_set():
                try:
                    data = f.read(self.block, dtype="float32", always_2d=True)
                except Exception as err:
                    raise DeviceError(f"cannot read audio file {self.path!r} at frame {done}: {err}") from err
                if data.shape[0] == 0:
                    if self.loop and done > 0:
                        f.seek(0)
                        continue
                    return
                done += data.shape[0]
                due = start + done / self.rate
                if self.realtime:
                    wait = due - self.clock()
                    if wait > 0 and stop.wait(wait):
                        return
                yield AudioBlock(_mono(data), self.rate, due if self.realtime else self.clock())


def _file_info(path: str) -> Any:
    try:
        import soundfile as sf
    except ImportError as err:  # pragma: no cover - depends on the installation
        raise DeviceError("audio files need the 'soundfile' package (pip install faced[audio])") from err
    if not os.path.exists(path):
        raise DeviceError(f"audio file {path!r} does not exist")
    if os.path.isdir(path):
        raise DeviceError(f"audio file {path!r} is a directory; allowed: a {', '.join(FILE_FORMATS)} file")
    try:
        return sf.info(path)
    except Exception as err:
        raise DeviceError(f"cannot read audio file {path!r}: {err}; allowed: "
                          f"{', '.join(FILE_FORMATS)} (any format libsndfile reads)") from err


def read_file(path: str | os.PathLike[str]) -> tuple[np.ndarray, int]:
    """The whole file as mono float32 and its rate (DeviceError if unreadable)."""
    import soundfile as sf

    p = os.fspath(path)
    _file_info(p)
    try:
        data, rate = sf.read(p, dtype="float32", always_2d=True)
    except Exception as err:
        raise DeviceError(f"cannot read audio file {p!r}: {err}") from err
    return _mono(data), int(rate)


# ---------------------------------------------------------------------------------------
# Raw PCM streams (standard input)
# ---------------------------------------------------------------------------------------
def decode_pcm(raw: bytes, sample_format: str, channels: int = 1) -> np.ndarray:
    """Interleaved PCM bytes -> mono float32 in [-1, 1].  Trailing bytes that do not
    make a whole frame are ignored (the caller keeps them for the next read)."""
    if sample_format not in PCM_FORMATS:
        raise DeviceError(f"PCM sample format {sample_format!r} is unknown; allowed: "
                          + ", ".join(PCM_FORMATS))
    if not isinstance(channels, int) or not 1 <= channels <= 64:
        raise DeviceError(f"PCM channel count {channels!r} is out of range; allowed: 1 .. 64")
    dtype, width = PCM_FORMATS[sample_format]
    frame = width * channels
    usable = len(raw) - len(raw) % frame
    buf = raw[:usable]
    if dtype == "s24":
        b = np.frombuffer(buf, dtype=np.uint8).reshape(-1, 3).astype(np.int32)
        v = b[:, 0] | (b[:, 1] << 8) | (b[:, 2] << 16)
        v = np.where(v >= 1 << 23, v - (1 << 24), v)
        x = v.astype(np.float64) / float(1 << 23)
    else:
        a = np.frombuffer(buf, dtype=dtype)
        if a.dtype.kind == "f":
            with np.errstate(invalid="ignore", over="ignore"):   # NaN/inf are counted downstream
                x = a.astype(np.float64)
        elif a.dtype.kind == "u":
            x = (a.astype(np.float64) - 128.0) / 128.0
        else:
            x = a.astype(np.float64) / float(1 << (8 * width - 1))
    x = x.reshape(-1, channels)
    return _mono(x)


class PcmStreamInput:
    """Raw PCM from a binary stream (default: standard input).

    Blocks are ``block`` frames; ``realtime`` paces them (for a producer that writes
    faster than real time, e.g. ``cat file.raw``).  End of stream ends the generator;
    a partial frame at the end is counted as ``partial_frame``.
    """

    def __init__(self, stream: BinaryIO | None = None, rate: int = 16000, channels: int = 1,
                 sample_format: str = "s16le", block: int = 512, realtime: bool = False,
                 on_count: CountCallback = _noop_count,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if sample_format not in PCM_FORMATS:
            raise DeviceError(f"PCM sample format {sample_format!r} is unknown; allowed: "
                              + ", ".join(PCM_FORMATS))
        if not isinstance(rate, int) or not 1000 <= rate <= 384000:
            raise DeviceError(f"PCM sample rate {rate!r} is out of range; allowed: 1000 .. 384000 Hz")
        if not isinstance(channels, int) or not 1 <= channels <= 64:
            raise DeviceError(f"PCM channel count {channels!r} is out of range; allowed: 1 .. 64")
        self.stream = stream
        self.rate, self.channels, self.sample_format, self.block = rate, channels, sample_format, block
        self.realtime = realtime
        self.on_count = on_count
        self.clock = clock

    def blocks(self, stop: threading.Event | None = None) -> Iterator[AudioBlock]:
        stop = stop or threading.Event()
        stream = self.stream if self.stream is not None else sys.stdin.buffer
        width = PCM_FORMATS[self.sample_format][1] * self.channels
        want = self.block * width
        start = self.clock()
        done = 0
        pending = b""
        while not stop.is_set():
            chunk = stream.read(want - len(pending)) if hasattr(stream, "read") else b""
            if not chunk:
                if pending:
                    self.on_count("partial_frame", 1)
                return
            pending += chunk
            usable = len(pending) - len(pending) % width
            if usable < want and len(chunk) > 0 and usable < width * 16:
                continue  # wait for at least a few frames
            raw, pending = pending[:usable], pending[usable:]
            x = decode_pcm(raw, self.sample_format, self.channels)
            done += x.size
            due = start + done / self.rate
            if self.realtime:
                wait = due - self.clock()
                if wait > 0 and stop.wait(wait):
                    return
            yield AudioBlock(x, self.rate, self.clock())


def __getattr__(name: str) -> Any:
    """The microphone names, kept importable from here (they live in devices.microphone)."""
    if name in ("MicrophoneInput", "list_audio_devices", "list_pulse_sources", "resolve_device"):
        from faced.devices import microphone
        return getattr(microphone, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
