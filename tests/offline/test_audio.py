"""Offline lip-sync (``faced process --audio``): frame layout, timeline, agreement with
the streaming analyser, rates, bad files; and ``faced devices``."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import soundfile as sf

from faced.core import lipsync as ls
from faced.errors import ConfigError, DeviceError
from faced.offline import process_audio


def test_frames_have_the_documented_layout(speech48):
    frames = list(process_audio(speech48))
    duration = sf.info(speech48).duration
    assert len(frames) == int(duration * 60) + 1
    assert [f["i"] for f in frames] == list(range(len(frames)))
    assert frames[0] == {"i": 0, "t": 0.0, "lipsync": {"kiss": 0.0, "lipsClosed": 0.0, "jaw": 0.0},
                         "voice": False, "weights": dict.fromkeys(ls.LipsyncMapping().names, 0.0)}
    for f in frames:
        assert set(f) == {"i", "t", "lipsync", "voice", "weights"}
        assert f["t"] == pytest.approx(f["i"] / 60, abs=1e-5)
        assert all(0.0 <= v <= 1.0 for v in f["weights"].values())
    json.dumps(frames)  # plain JSON types only
    voiced = [f for f in frames if f["voice"]]
    assert voiced and max(f["weights"]["jawOpen"] for f in voiced) > 0.3
    # silence before and after: closed and still
    assert all(not f["voice"] and set(f["weights"].values()) == {0.0} for f in frames if f["t"] < 0.45)
    assert not frames[-1]["voice"]


def test_offline_equals_the_streaming_analysis(speech48):
    x, rate = sf.read(speech48, dtype="float32")
    stream = ls.LipsyncAnalyser(rate).feed(x)
    frames = list(process_audio(speech48, digits=None, adapt=False))[1:]
    assert len(frames) == len(stream)
    for f, s in zip(frames, stream):
        assert f["lipsync"] == s.shapes() and f["voice"] == s.voice


def test_other_output_rates_and_parameters(speech48):
    f30 = list(process_audio(speech48, rate=30))
    f60 = list(process_audio(speech48, rate=60))
    assert len(f30) == (len(f60) - 1) // 2 + 1
    # same timeline, same shapes within the smoothing difference
    j30 = np.array([f["lipsync"]["jaw"] for f in f30])
    j60 = np.array([f["lipsync"]["jaw"] for f in f60[::2]])[: len(j30)]
    assert np.corrcoef(j30, j60)[0, 1] > 0.8
    hi = list(process_audio(speech48, threshold=0.7))
    assert np.mean([f["lipsync"]["lipsClosed"] for f in hi]) > np.mean([f["lipsync"]["lipsClosed"] for f in f60])
    custom = next(f for f in process_audio(speech48, mapping={"jaw": {"jawOpen": 1.0}}) if f["voice"])
    assert list(custom["weights"]) == ["jawOpen"]
    st = {}
    list(process_audio(speech48, stats=st))
    assert st["rate"] == 48000 and st["output_frames"] == len(f60) and st["clipped_samples"] == 0


@pytest.mark.parametrize("kw, err, match", [
    ({"rate": 0}, ConfigError, "rate"),
    ({"threshold": 9.0}, ConfigError, "threshold"),
    ({"gate": {"open_db": 5}}, Exception, "open_db"),
    ({"mapping": {"jaw": {"nope": 1}}}, ConfigError, "nope"),
])
def test_bad_parameters(speech48, kw, err, match):
    with pytest.raises(err, match=match):
        list(process_audio(speech48, **kw))


def test_unreadable_file(tmp_path):
    bad = tmp_path / "x.flac"
    bad.write_bytes(b"fLaC" + bytes(100))
    with pytest.raises(DeviceError, match="x.flac"):
        list(process_audio(bad))
    with pytest.raises(DeviceError, match="does not exist"):
        list(process_audio(tmp_path / "missing.wav"))


def _devices(env=None, *args):
    r = subprocess.run([sys.executable, "-m", "faced", "devices", *args], capture_output=True, text=True,
                       timeout=60, env=env)
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_faced_devices_lists_every_kind_without_crashing():
    out = json.loads(_devices(None, "--json"))
    assert set(out) == {"cameras", "gamepads", "audio"}
    for info in out.values():
        assert isinstance(info["devices"], list)
        assert "error" not in info or isinstance(info["error"], str)
    table = _devices(None)
    assert "cameras:" in table and "gamepads:" in table and "audio:" in table


def test_faced_devices_shows_the_sound_server(pulse):
    out = json.loads(_devices(pulse.env, "--json", "--kind", "audio"))
    names = [d["name"] for d in out["audio"]["devices"]]
    assert "pulse" in names and set(out) == {"audio"}
    table = _devices(pulse.env, "--kind", "audio")
    assert "pulse  [ALSA" in table
    assert 'vsink.monitor  [PulseAudio, 1 ch, 48000 Hz]  -> device = "pulse", pulse_source = "vsink.monitor"' in table


def test_devices_table_formats_each_kind():
    from faced.commands.devices import format_table

    text = format_table({
        "cameras": {"devices": [{"path": "/dev/video0", "name": "UVC Camera", "capture": True},
                                {"path": "/dev/video1", "name": "UVC Camera", "capture": False}]},
        "gamepads": {"devices": [{"path": "/dev/hidraw3", "product": "Wireless Controller",
                                  "vendor_id": 0x054C, "product_id": 0x09CC, "profile": "dualshock4"}]},
        "audio": {"devices": [], "error": "DeviceError: no PortAudio"},
    })
    assert text.splitlines() == [
        "cameras:", "  /dev/video0  UVC Camera", "  /dev/video1  UVC Camera (no capture)",
        "gamepads:", "  /dev/hidraw3  Wireless Controller  054c:09cc  profile: dualshock4",
        "audio:", "  (cannot list: DeviceError: no PortAudio)",
    ]


def test_faced_process_with_a_transcript(tmp_path):
    from support.audio import synthesise_fresh

    text = "Bob bought a map for Mom."
    x, rate, _ = synthesise_fresh(text, "en-us+f3", 175)
    wav = tmp_path / "tts.wav"
    sf.write(wav, x, rate)
    (tmp_path / "tts.txt").write_text(text + "\n")
    out = tmp_path / "out.jsonl"
    r = subprocess.run([sys.executable, "-m", "faced", "process", "--audio", str(wav), "--out", str(out),
                        "--transcript", str(tmp_path / "tts.txt")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    frames = [json.loads(line) for line in out.read_text().splitlines()]
    assert {f["rhubarb"] for f in frames} >= {"A", "X"}             # p/b/m closed, rest at the ends
    closed = [f for f in frames if f["weights"]["mouthPressLeft"] >= 0.58]      # the lips fully closed
    assert len(closed) >= 10 and all(f["viseme"] == "PP" and f["weights"]["jawOpen"] < 0.05 for f in closed)
    r = subprocess.run([sys.executable, "-m", "faced", "process", "--audio", str(wav), "--out", str(out),
                        "--transcript", str(tmp_path / "nope.txt")], capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and "nope.txt" in r.stderr
