"""Microphones through PortAudio (``sounddevice``, imported only here) and the listing of
audio input devices.

* :class:`MicrophoneInput` - device by name (substring, as sounddevice matches) or index;
  PulseAudio/PipeWire through ALSA's ``pulse`` (or ``pipewire``) device, with
  ``pulse_source`` naming the PulseAudio source (sets ``PULSE_SOURCE``).  A missing, busy
  or vanished device is retried with exponential backoff (0.5 s doubling to 10 s) and
  reported through ``on_state``; the caller keeps running.  Yields
  :class:`~faced.devices.audio.AudioBlock` objects like the other inputs.
* :func:`list_audio_devices`, :func:`list_pulse_sources` - for ``faced devices``.
"""

from __future__ import annotations

import collections
import os
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from faced.devices.audio import (
    AudioBlock,
    CountCallback,
    StateCallback,
    _mono,
    _noop_count,
    _noop_state,
)
from faced.errors import DeviceError

__all__ = ["MicrophoneInput", "list_audio_devices", "list_pulse_sources", "resolve_device"]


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


def _input_devices(sd: Any) -> list[dict[str, Any]]:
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
    listing = (", ".join(f"{d['index']}: {d['name']!r}" for d in inputs)
               or "the name or index of an input device, and none is present now (`faced devices` lists them"
               + ("; is the sound server running?)" if str(device) in ("pulse", "pipewire") else ")"))
    if device is None or device == "" or device == "default":
        default = sd.default.device[0] if sd.default.device else -1
        if default is None or default < 0:
            if not inputs:
                raise DeviceError("no audio input device is available (input devices: none)")
            return int(inputs[0]["index"])
        return int(default)
    if isinstance(device, int) or (isinstance(device, str) and device.strip().isdigit()):
        idx = int(device)
        if any(d["index"] == idx for d in inputs):
            return idx
        raise DeviceError(f"audio input device index {idx} does not exist or has no input; "
                          f"allowed: {listing}")
    exact = [d for d in inputs if d["name"] == device]
    if exact:
        return int(exact[0]["index"])
    sub = [d for d in inputs if str(device).lower() in d["name"].lower()]
    if len(sub) >= 1:
        return int(sub[0]["index"])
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
def list_pulse_sources(env: dict[str, str] | None = None) -> list[dict[str, Any]]:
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


def list_audio_devices() -> list[dict[str, Any]]:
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
