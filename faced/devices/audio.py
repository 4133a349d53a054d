"""Audio inputs with the seam at the audio block.

Every input yields :class:`AudioBlock` objects: a mono ``float32`` numpy array (values
nominally in [-1, 1]), its sample rate and the monotonic time at which its last sample
was captured (or, for a paced file, was due).  The lip-sync source consumes blocks from
any of them the same way; tests feed real files and real PulseAudio streams through the
same code.

* :class:`MicrophoneInput` - PortAudio through ``sounddevice`` (imported only here):
  device by name (substring, as sounddevice matches) or index; PulseAudio/PipeWire
  through ALSA's ``pulse`` (or ``pipewire``) device, with ``pulse_source`` naming the
  PulseAudio source (sets ``PULSE_SOURCE``).  A missing, busy or vanished device is
  retried with exponential backoff (0.5 s doubling to 10 s) and reported through
  ``on_state``; the caller keeps running.
* :class:`FileInput` - WAV/FLAC/OGG (anything libsndfile reads) through ``soundfile``,
  paced in real time or as fast as possible, optionally looping.
* :class:`PcmStreamInput` - raw interleaved PCM from a binary stream (standard input):
  s16le, s16be, s24le, s32le, f32le, f64le, u8.

``blocks(stop)`` is a generator run on the caller's thread; it returns when ``stop`` is
set (or the file ends).  Errors that end an input raise :class:`~faced.errors.DeviceError`
with what failed, the value and what is allowed.
"""

from __future__ import annotations

import collections
import os
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, BinaryIO

import numpy as np

from faced.errors import DeviceError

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

    def __init__(self, path: str | os.PathLike, block: int = 1024, realtime: bool = True,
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
        except Exception as err:  # noqa: BLE001 - libsndfile raises several types
            raise DeviceError(f"cannot open audio file {self.path!r}: {err}") from err
        with f:
            start = self.clock()
            done = 0
            while not stop.is_set():
                try:
                    data = f.read(self.block, dtype="float32", always_2d=True)
                except Exception as err:  # noqa: BLE001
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
    except Exception as err:  # noqa: BLE001 - LibsndfileError, RuntimeError, TypeError
        raise DeviceError(f"cannot read audio file {path!r}: {err}; allowed: "
                          f"{', '.join(FILE_FORMATS)} (any format libsndfile reads)") from err


def read_file(path: str | os.PathLike) -> tuple[np.ndarray, int]:
    """The whole file as mono float32 and its rate (DeviceError if unreadable)."""
    import soundfile as sf

    p = os.fspath(path)
    _file_info(p)
    try:
        data, rate = sf.read(p, dtype="float32", always_2d=True)
    except Exception as err:  # noqa: BLE001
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


# ---------------------------------------------------------------------------------------
# Microphones (PortAudio)
# ---------------------------------------------------------------------------------------
def _sd() -> Any:
    try:
        import sounddevice as sd
    except (ImportError, OSError) as err:
        raise DeviceError(f"microphones need the 'sounddevice' package and PortAudio "
                          f"(pip install faced[audio]; apt install libportaudio2): {err}") from err
    return sd


def _rescan(sd: Any) -> None:
    """Make PortAudio enumerate devices again (it lists them once at initialisation)."""
    try:
        sd._terminate()
        sd._initialize()
    except Exception:  # noqa: BLE001 - a failed rescan shows up as a missing device
        pass


def _input_devices(sd: Any) -> list[dict]:
    out = []
    for i, d in enumerate(sd.query_devices()):
        if d.get("max_input_channels", 0) > 0:
            out.append({**d, "index": i})
    return out


def resolve_device(device: str | int | None, sd: Any = None) -> int | None:
    """The PortAudio index for ``device`` (None = the default input).  A name matches
    exactly first, then as a case-insensitive substring.  DeviceError lists the inputs."""
    sd = sd or _sd()
    inputs = _input_devices(sd)
    listing = ", ".join(f"{d['index']}: {d['name']!r}" for d in inputs) or "none"
    if device is None or device == "" or device == "default":
        default = sd.default.device[0] if sd.default.device else -1
        if default is None or default < 0:
            if not inputs:
                raise DeviceError("no audio input device is available (input devices: none)")
            return inputs[0]["index"]
        return int(default)
    if isinstance(device, int) or (isinstance(device, str) and device.strip().isdigit()):
        idx = int(device)
        if any(d["index"] == idx for d in inputs):
            return idx
        raise DeviceError(f"audio input device index {idx} does not exist or has no input; "
                          f"allowed: {listing}")
    exact = [d for d in inputs if d["name"] == device]
    if exact:
        return exact[0]["index"]
    sub = [d for d in inputs if str(device).lower() in d["name"].lower()]
    if len(sub) >= 1:
        return sub[0]["index"]
    raise DeviceError(f"audio input device {device!r} not found; allowed: {listing}")


class MicrophoneInput:
    """Live audio from a PortAudio input device.

    PortAudio's callback thread copies each block into a bounded queue (the oldest
    block is dropped and counted when the consumer falls behind); ``blocks()`` drains
    it on the caller's thread.  Opening failures and streams that stop delivering for
    ``stall_s`` are retried with backoff, reported through ``on_state("waiting", why)``;
    ``on_state("ok", ...)`` follows a successful (re)open.  Counters: ``overflows``,
    ``dropped_blocks``, ``reconnects``, ``open_failures``.
    """

    def __init__(self, device: str | int | None = None, rate: int | None = None, block: int = 512,
                 channels: int = 1, pulse_source: str | None = None, latency: str = "low",
                 stall_s: float = 2.0,
                 backoff: tuple[float, float] = (0.5, 10.0), queue_blocks: int = 32,
                 on_state: StateCallback = _noop_state, on_count: CountCallback = _noop_count,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if not isinstance(block, int) or not 16 <= block <= 65536:
            raise DeviceError(f"microphone block size {block!r} is out of range; allowed: 16 .. 65536 frames")
        if rate is not None and (not isinstance(rate, int) or not 1000 <= rate <= 384000):
            raise DeviceError(f"microphone sample rate {rate!r} is out of range; allowed: 1000 .. 384000 Hz")
        self.device, self.rate, self.block, self.channels = device, rate, block, channels
        if latency not in ("low", "high"):
            raise DeviceError(f"microphone latency {latency!r} is unknown; allowed: 'low', 'high'")
        if not isinstance(channels, int) or not 1 <= channels <= 64:
            raise DeviceError(f"microphone channel count {channels!r} is out of range; allowed: 1 .. 64")
        self.pulse_source = pulse_source
        self.latency = latency
        self.stall_s = stall_s
        self.backoff = backoff
        self.on_state, self.on_count, self.clock = on_state, on_count, clock
        self._queue: collections.deque[AudioBlock] = collections.deque(maxlen=queue_blocks)
        self._ready = threading.Condition()
        self._stream: Any = None
        self.opened_rate = 0
        self.opened_name = ""

    def _callback(self, indata: np.ndarray, frames: int, time_info: Any, status: Any) -> None:
        if status and getattr(status, "input_overflow", False):
            self.on_count("overflows", 1)
        block = AudioBlock(_mono(indata.copy()), self.opened_rate, self.clock())
        with self._ready:
            if len(self._queue) == self._queue.maxlen:
                self.on_count("dropped_blocks", 1)
            self._queue.append(block)
            self._ready.notify()

    def _open(self, sd: Any) -> None:
        if self.pulse_source:
            os.environ["PULSE_SOURCE"] = self.pulse_source
        idx = resolve_device(self.device, sd)
        info = sd.query_devices(idx)
        rate = self.rate or int(info["default_samplerate"])
        self.opened_rate, self.opened_name = rate, str(info["name"])
        stream = sd.InputStream(device=idx, samplerate=rate, blocksize=self.block, latency=self.latency,
                                channels=self.channels, dtype="float32", callback=self._callback)
        try:
            stream.start()
        except Exception:
            stream.close()
            raise
        self._stream = stream

    def _close_stream(self) -> None:
        stream, self._stream = self._stream, None
        if stream is not None:
            try:
                stream.abort()
                stream.close()
            except Exception:  # noqa: BLE001 - the device may already be gone
                pass

    def describe(self) -> str:
        return f"{self.device!r}" if self.device not in (None, "") else "the default input"

    def blocks(self, stop: threading.Event | None = None) -> Iterator[AudioBlock]:
        stop = stop or threading.Event()
        sd = _sd()
        delay = self.backoff[0]
        first = True
        try:
            while not stop.is_set():
                if self._stream is None:
                    if not first:
                        _rescan(sd)
                    first = False
                    try:
                        self._open(sd)
                    except Exception as err:  # noqa: BLE001 - PortAudioError, DeviceError, ValueError
                        self.on_count("open_failures", 1)
                        self.on_state("waiting", f"microphone {self.describe()} unavailable: {err}; "
                                                 f"retrying in {delay:g} s")
                        if stop.wait(delay):
                            return
                        delay = min(self.backoff[1], delay * 2)
                        continue
                    delay = self.backoff[0]
                    self.on_state("ok", f"recording from {self.opened_name!r} at {self.opened_rate} Hz")
                    last = self.clock()
                with self._ready:
                    if not self._queue:
                        self._ready.wait(0.25)
                    items = list(self._queue)
                    self._queue.clear()
                yield from items
                now = self.clock()
                if items:
                    last = now
                    continue
                stream = self._stream
                dead = stream is None or not stream.active
                if dead or now - last > self.stall_s:
                    why = "stream stopped" if dead else f"no audio for {now - last:.1f} s"
                    self._close_stream()
                    self.on_count("reconnects", 1)
                    self.on_state("waiting", f"microphone {self.describe()} lost ({why}); reconnecting")
        finally:
            self._close_stream()


# ---------------------------------------------------------------------------------------
# Listing
# ---------------------------------------------------------------------------------------
def list_pulse_sources(env: dict | None = None) -> list[dict]:
    """PulseAudio/PipeWire sources (``pactl list short sources``), for ``pulse_source``:
    ``{"name", "hostapi": "PulseAudio", "channels", "default_rate", "device": "pulse",
    "pulse_source"}``.  Empty when pactl or the server is not there."""
    import shutil
    import subprocess

    pactl = shutil.which("pactl")
    if pactl is None:
        return []
    try:
        r = subprocess.run([pactl, "list", "short", "sources"], capture_output=True, text=True,
                           timeout=5, env=env)
    except (OSError, subprocess.SubprocessError):
        return []
    if r.returncode != 0:
        return []
    out = []
    for line in r.stdout.splitlines():
        cols = line.split("\t")
        if len(cols) < 4:
            continue
        spec = cols[3].split()
        ch = next((int(x[:-2]) for x in spec if x.endswith("ch") and x[:-2].isdigit()), 0)
        hz = next((float(x[:-2]) for x in spec if x.endswith("Hz") and x[:-2].isdigit()), 0.0)
        out.append({"index": None, "name": cols[1], "hostapi": "PulseAudio", "channels": ch,
                    "default_rate": hz, "default": False, "device": "pulse", "pulse_source": cols[1]})
    return out


def list_audio_devices() -> list[dict]:
    """Input devices PortAudio can see: ``{"index", "name", "hostapi", "channels",
    "default_rate", "default"}``; when PortAudio reaches a sound server (its ``pulse`` or
    ``pipewire`` device), also the server's sources (see :func:`list_pulse_sources`).
    Raises DeviceError when sounddevice/PortAudio is missing."""
    sd = _sd()
    apis = sd.query_hostapis()
    default = sd.default.device[0] if sd.default.device else -1
    out = []
    for d in _input_devices(sd):
        out.append({
            "index": d["index"], "name": d["name"],
            "hostapi": apis[d["hostapi"]]["name"] if 0 <= d["hostapi"] < len(apis) else "?",
            "channels": int(d["max_input_channels"]),
            "default_rate": float(d["default_samplerate"]),
            "default": d["index"] == default,
        })
    if any(d["name"] in ("pulse", "pipewire") for d in out):
        out += list_pulse_sources()
    return out
