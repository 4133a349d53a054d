"""The lipsync source inside a real ``faced run`` process: a WAV played into a PulseAudio
null sink moves the published mouth channels; a looping file does too and hands the
mouth back between sentences; OSC viseme commands from liblo's oscsend drive it; bad
input is reported while the daemon keeps publishing."""

from __future__ import annotations

import json
import subprocess
import time

import pytest

from faced.testing import DaemonProcess

BELOW = """
[sources.constant]
weights = { jawOpen = 0.05, mouthSmileLeft = 0.3 }
"""


def file_input(path, **keys) -> str:
    """BELOW plus a lip-sync source reading ``path``, with more ``[sources.lipsync]`` keys."""
    more = "".join(f"{k} = {json.dumps(v)}\n" for k, v in keys.items())
    return BELOW + f'[sources.lipsync]\ninput = "file"\nfile = "{path}"\n' + more


def status(d) -> dict:
    r = d.ctl("status")
    assert r["ok"], r
    return r.get("status", r)


def lipsync_health(d) -> dict:
    return status(d)["sources"]["lipsync"]


def wait_health(d, pred, timeout=20.0) -> dict:
    deadline = time.monotonic() + timeout
    h = {}
    while time.monotonic() < deadline:
        h = lipsync_health(d)
        if pred(h):
            return h
        time.sleep(0.1)
    raise AssertionError(f"lipsync health never matched: {h}\n{d.log()}")


def collect(sub, seconds: float) -> list[dict]:
    out = []
    deadline = time.monotonic() + seconds
    while (left := deadline - time.monotonic()) > 0:
        f = sub.next_frame(left)
        if f is not None:
            out.append(f)
    return out


@pytest.mark.slow
def test_speech_into_the_null_sink_moves_the_published_mouth(pulse, speech48):
    extra = BELOW + """
[sources.lipsync]
device = "pulse"
pulse_source = "vsink.monitor"
rate = 48000
block = 480
"""
    # `faced run --mic` (the opt-in flag) sets input = "mic"
    with DaemonProcess(extra=extra, disable=("idle",), args=("--mic",), env=pulse.env) as d:
        h = wait_health(d, lambda h: h["state"] == "ok" and h["rate"] == 48000)
        assert h["input"] == "mic pulse"
        with d.subscriber(topics=("frame",)) as sub:
            # the constant layer fades in after the start (a loaded machine can still be
            # inside that fade here): from the first frame that shows it whole, silence
            # from the microphone leaves it alone
            assert sub.wait_for(lambda f: abs(f["weights"]["jawOpen"] - 0.05) < 1e-6, 10), d.log()
            quiet = collect(sub, 0.5)
            assert quiet and all(f["sources"]["regions"]["jaw"] == "constant" for f in quiet)
            assert all(abs(f["weights"]["jawOpen"] - 0.05) < 1e-6 for f in quiet), \
                ([f["weights"]["jawOpen"] for f in quiet], [f.get("extra", {}).get("lipsync") for f in quiet])
            player = pulse.play(speech48)
            frames = collect(sub, 5.0)
            assert player.wait(20) == 0
            tail = collect(sub, 1.0)          # the file ends with 1 s of silence
        talking = [f for f in frames if f["sources"]["regions"]["jaw"] == "lipsync"]
        assert len(talking) > 60, d.log()
        jaws = [f["weights"]["jawOpen"] for f in talking]
        assert max(jaws) > 0.3 and len({round(j, 3) for j in jaws}) > 20
        assert all(abs(f["weights"]["mouthSmileLeft"] - 0.3) < 1e-6 for f in talking)  # not masked by lipsync
        voiced = [f["extra"]["lipsync"] for f in talking if "lipsync" in f.get("extra", {})]
        assert voiced and any(v["voice"] for v in voiced)
        assert all(set(v["shapes"]) == {"kiss", "lipsClosed", "jaw"} for v in voiced)
        assert any(len(v.get("energies", [])) == 4 for v in voiced)
        # after the sentence the mouth goes back to the layer below
        assert tail[-1]["sources"]["regions"]["jaw"] == "constant"
        assert abs(tail[-1]["weights"]["jawOpen"] - 0.05) < 1e-6
        # the sound server goes away: reported, the daemon keeps publishing
        pulse.stop()
        wait_health(d, lambda h: h["state"] == "waiting" and "microphone" in h["message"])
        with d.subscriber(topics=("frame",)) as sub:
            assert len(collect(sub, 0.5)) > 10
        assert lipsync_health(d)["counters"].get("reconnects", 0) >= 1
        assert d.stop() == 0


@pytest.mark.slow
def test_looping_file_drives_the_mouth_and_hands_it_back_between_sentences(two_sentences):
    extra = file_input(two_sentences, loop=True)
    with DaemonProcess(extra=extra, disable=("idle",)) as d:
        with d.subscriber(topics=("frame",)) as sub:
            frames = collect(sub, 6.0)
        drivers = [f["sources"]["regions"]["jaw"] for f in frames]
        assert drivers.count("lipsync") > 60 and drivers.count("constant") > 30, d.log()
        # the hand-over fades: the lipsync layer's strength passes through values between 0 and 1
        alphas = [f["sources"]["alpha"]["lipsync"] for f in frames]
        assert any(0.05 < a < 0.95 for a in alphas)
        assert max(f["weights"]["jawOpen"] for f in frames) > 0.3
        h = lipsync_health(d)
        assert h["input"].startswith("file") and h["counters"]["blocks"] > 100


@pytest.mark.slow
def test_osc_visemes_weights_and_energies_from_a_real_peer(require_tool):
    oscsend = require_tool("oscsend")
    with DaemonProcess(extra=BELOW, disable=("idle",)) as d:
        port = str(d.osc_in_port)

        def send(*args: str) -> None:
            subprocess.run([oscsend, "127.0.0.1", port, *args], check=True, timeout=10)

        with d.subscriber(topics=("frame",)) as sub:
            send("/faced/lipsync/viseme", "sf", "aa", "1.0")
            f = sub.wait_for(lambda f: abs(f["weights"]["jawOpen"] - 0.7) < 1e-3, timeout=3)
            assert f is not None and f["sources"]["regions"]["jaw"] == "lipsync", d.log()
            send("/faced/lipsync/weights", "sfsf", "mouthPucker", "0.9", "jawOpen", "0.2")
            f = sub.wait_for(lambda f: abs(f["weights"]["mouthPucker"] - 0.9) < 1e-3, timeout=3)
            assert f is not None and abs(f["weights"]["jawOpen"] - 0.2) < 1e-3
            send("/faced/lipsync/energies", "fff", "0.5", "0.1", "0.1")
            f = sub.wait_for(lambda f: abs(f["weights"]["jawOpen"] - 0.64) < 1e-3, timeout=3)
            assert f is not None
            # bad commands: counted and reported, frames keep coming
            send("/faced/lipsync/viseme", "sf", "zz", "1.0")
            send("/faced/lipsync/weights", "sf", "notAShape", "0.5")
            assert len(collect(sub, 0.3)) > 5
            # the command expires (command_hold_ms) and the mouth fades back to the layer below
            f = sub.wait_for(lambda f: f["sources"]["regions"]["jaw"] == "constant"
                             and abs(f["weights"]["jawOpen"] - 0.05) < 1e-6, timeout=3)
            assert f is not None
        st = status(d)
        assert st["sources"]["lipsync"]["counters"]["bad_commands"] == 2
        assert st["counters"]["osc_input"]["control_errors"] == 2


@pytest.mark.slow
def test_unreadable_file_is_reported_while_the_daemon_publishes(tmp_path):
    bad = tmp_path / "speech.wav"
    bad.write_text("not audio at all\n" * 50)
    extra = file_input(bad, retry_s=0.2)
    with DaemonProcess(extra=extra, disable=("idle",)) as d:
        h = wait_health(d, lambda h: h["counters"].get("input_errors", 0) >= 2)
        assert h["state"] == "error" and "cannot read audio file" in h["message"] and str(bad) in h["message"]
        with d.subscriber(topics=("frame",)) as sub:
            frames = collect(sub, 0.5)
        assert len(frames) > 10 and all(f["sources"]["regions"]["jaw"] == "constant" for f in frames)
        assert d.stop() == 0


@pytest.mark.slow
def test_clipped_file_with_dc_offset_is_counted_and_explained(vowel48, tmp_path):
    import numpy as np
    import soundfile as sf

    x, rate = sf.read(vowel48, dtype="float32")
    bad = tmp_path / "hot.wav"
    sf.write(bad, np.clip(x * 6 + 0.2, -1, 1), rate, subtype="FLOAT")
    # the energy method: a sustained vowel is not speech-like for 'both' after its onset.
    # The file starts once this subscriber gets frames (source.enable): started with the
    # daemon, it could end before a subscriber joined on a loaded machine (it did at load 7)
    extra = file_input(bad, method="energy", enabled=False)
    with DaemonProcess(extra=extra, disable=("idle",)) as d:
        with d.subscriber(topics=("frame",)) as sub:
            assert sub.next_frame(timeout=10.0) is not None
            assert d.ctl("source.enable", name="lipsync")["ok"]
            frames = collect(sub, 2.5)
        assert max(f["weights"]["jawOpen"] for f in frames) > 0.2   # still analysed
        h = wait_health(d, lambda h: "end of input" in h["message"])
        assert h["counters"]["clipped_samples"] > 100 and h["counters"]["dc_windows"] > 10
        assert any("clipping" in w for w in h["warnings"]) and any("DC offset" in w for w in h["warnings"])
        with d.subscriber(topics=("frame",)) as sub:
            assert len(collect(sub, 0.3)) > 5
        assert d.stop() == 0


@pytest.mark.slow
def test_audiovisual_mode_in_a_running_daemon(two_sentences):
    """No camera here: the camera's trust is 0, so speech drives the mouth over the layer
    below; between the sentences the constant layer's small opening is damped."""
    extra = file_input(two_sentences, loop=True, mode="audiovisual")
    with DaemonProcess(extra=extra, disable=("idle",)) as d:
        h = wait_health(d, lambda h: h.get("mode") == "audiovisual" and h["counters"].get("blocks", 0) > 50)
        assert h["state"] == "ok"
        with d.subscriber(topics=("frame",)) as sub:
            frames = collect(sub, 6.0)
        jaw = [f["weights"]["jawOpen"] for f in frames]
        assert max(jaw) > 0.3                                   # speech opens the mouth
        assert min(jaw) < 0.05 - 1e-3                           # the constant's 0.05 damped in silence
        assert all(abs(f["weights"]["mouthSmileLeft"] - 0.3) < 1e-6 for f in frames)  # smile passes
        assert d.stop() == 0


@pytest.mark.slow
def test_a_tts_engine_sends_its_text_over_osc(two_sentences, require_tool):
    """A running daemon plays espeak-ng speech (looping); `/faced/lipsync/text` from
    liblo's oscsend gives the text: its phones are aligned to what the recogniser hears
    (status `text`), bad text is refused and counted, frames keep coming."""
    oscsend = require_tool("oscsend")
    text = "Hello there, how are you today? I am fine, thank you very much."
    extra = file_input(two_sentences, loop=True)
    with DaemonProcess(extra=extra, disable=("idle",)) as d:
        port = str(d.osc_in_port)
        wait_health(d, lambda h: h.get("phonemes") == "ok" and h["counters"].get("blocks", 0) > 50)
        subprocess.run([oscsend, "127.0.0.1", port, "/faced/lipsync/text", "s", text], check=True, timeout=10)
        h = wait_health(d, lambda h: h.get("text", {}).get("phones", 0) > 0)
        assert h["text"]["words"] == len(text.split()) and h["text"]["unknown_words"] == []
        n = h["text"]["phones"]
        h = wait_health(d, lambda h: h["text"]["done"], timeout=30.0)
        assert h["text"]["placed"] >= 0.8 * n, h["text"]
        subprocess.run([oscsend, "127.0.0.1", port, "/faced/lipsync/text", "f", "1.0"], check=True, timeout=10)
        subprocess.run([oscsend, "127.0.0.1", port, "/faced/lipsync/text", "s", "  ?! "], check=True, timeout=10)
        with d.subscriber(topics=("frame",)) as sub:
            assert len(collect(sub, 0.5)) > 10
        assert wait_health(d, lambda h: h["counters"].get("bad_commands", 0) == 2)["state"] == "ok"
        assert d.stop() == 0
