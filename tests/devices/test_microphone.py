"""The live microphone path: PortAudio (sounddevice) recording ALSA's ``pulse`` device from
a PulseAudio null sink's monitor while paplay plays real speech into the sink.  Also a
missing device and a sound server that goes away and comes back."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from faced.core import lipsync as ls
from faced.devices import audio
from faced.errors import DeviceError
from support.wait import until


class Recorder:
    """Runs ``MicrophoneInput.blocks`` on a thread; keeps blocks, states and counters."""

    def __init__(self, **kw) -> None:
        self.states: list[tuple[str, str]] = []
        self.counts: dict[str, int] = {}
        self.blocks: list[audio.AudioBlock] = []
        self.error: BaseException | None = None
        self.mic = audio.MicrophoneInput(on_state=lambda s, m: self.states.append((s, m)),
                                         on_count=self._count, **kw)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _count(self, name: str, n: int) -> None:
        self.counts[name] = self.counts.get(name, 0) + n

    def _run(self) -> None:
        try:
            for b in self.mic.blocks(self.stop):
                self.blocks.append(b)
        except BaseException as err:  # noqa: BLE001 - reported by the test
            self.error = err

    def __enter__(self) -> Recorder:
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop.set()
        self.thread.join(10)
        assert not self.thread.is_alive()

    def wait_for(self, pred, timeout=15.0) -> bool:
        return until(pred, timeout, 0.05)


def test_device_listing_sees_the_sound_server(pulse_env):
    devices = audio.list_audio_devices()
    portaudio = [d for d in devices if d["index"] is not None]
    assert "pulse" in [d["name"] for d in portaudio]
    assert all(d["channels"] > 0 and d["hostapi"] == "ALSA" for d in portaudio)
    idx = audio.resolve_device("pulse")
    assert [d["name"] for d in portaudio if d["index"] == idx] == ["pulse"]
    # the sound server's own sources, with the settings that select them
    server = [d for d in devices if d["hostapi"] == "PulseAudio"]
    assert {"name": "vsink.monitor", "device": "pulse", "pulse_source": "vsink.monitor",
            "channels": 1, "default_rate": 48000.0}.items() <= next(
        d for d in server if d["name"] == "vsink.monitor").items()
    assert audio.resolve_device(str(idx)) == idx and audio.resolve_device("PULS") == idx


def test_microphone_records_speech_played_into_the_null_sink(pulse_env, speech48):
    with Recorder(device="pulse", rate=48000, block=480, pulse_source="vsink.monitor") as rec:
        assert rec.wait_for(lambda: len(rec.blocks) > 20), (rec.states, rec.error)
        assert rec.states[0][0] == "ok" and "pulse" in rec.states[0][1]
        player = pulse_env.play(speech48)
        assert player.wait(30) == 0, player.stderr.read()
        time.sleep(0.3)
    assert rec.error is None
    assert all(b.rate == 48000 and b.samples.dtype == np.float32 for b in rec.blocks)
    x = np.concatenate([b.samples for b in rec.blocks])
    assert x.size > 48000 * 4
    frames = ls.LipsyncAnalyser(48000).feed(x)
    assert any(f.voice for f in frames) and not frames[0].voice
    assert max(f.jaw for f in frames) > 0.15
    # what came through the server is the same speech: its loudest second is as loud
    ref = np.concatenate([b.samples for b in audio.FileInput(speech48, realtime=False).blocks()])
    assert abs(np.abs(x).max() - np.abs(ref).max()) < 0.05
    t = [b.t for b in rec.blocks]
    assert all(b >= a for a, b in zip(t, t[1:]))


def test_missing_device_is_reported_and_retried(pulse_env):
    with Recorder(device="no-such-microphone", backoff=(0.1, 0.2)) as rec:
        assert rec.wait_for(lambda: rec.counts.get("open_failures", 0) >= 3)
    assert rec.error is None and rec.blocks == []
    state, msg = rec.states[0]
    assert state == "waiting"
    assert "'no-such-microphone' not found" in msg and "pulse" in msg and "retrying in" in msg


def test_vanishing_sound_server_is_reconnected(pulse_env):
    with Recorder(device="pulse", rate=48000, block=480, stall_s=0.5, backoff=(0.2, 0.5)) as rec:
        assert rec.wait_for(lambda: len(rec.blocks) > 10), (rec.states, rec.error)
        pulse_env.stop()                       # the "microphone" disappears
        assert rec.wait_for(lambda: rec.counts.get("reconnects", 0) >= 1), rec.states
        assert rec.wait_for(lambda: rec.counts.get("open_failures", 0) >= 1), rec.states
        assert any(s == "waiting" and "lost" in m for s, m in rec.states)
        n = len(rec.blocks)
        pulse_env.start()                      # and comes back
        assert rec.wait_for(lambda: len(rec.blocks) > n + 10, timeout=20), rec.states
    assert rec.error is None
    assert [s for s, _ in rec.states][-1] == "ok"


class NoInputs:
    """sounddevice's two queries on a machine with no input device (PortAudio's answers)."""

    class default:
        device = [-1, -1]

    @staticmethod
    def query_devices():
        return [{"name": "HDMI 0", "max_input_channels": 0, "max_output_channels": 2}]


@pytest.mark.parametrize("device, tail", [
    ("usb mic", "none is present now (`faced devices` lists them)"),
    ("3", "none is present now (`faced devices` lists them)"),
    ("pulse", "none is present now (`faced devices` lists them; is the sound server running?)"),
])
def test_no_input_device_at_all_is_said_in_words(device, tail):
    with pytest.raises(DeviceError) as ei:
        audio.resolve_device(device, NoInputs)
    msg = str(ei.value)
    assert msg.endswith("allowed: the name or index of an input device, and " + tail), msg
