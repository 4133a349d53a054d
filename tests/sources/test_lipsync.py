"""The lipsync source in-process: audio blocks in through its seam, samples out; the
fusion fading it in and out over a lower layer; commands; bad input."""

from __future__ import annotations

import io
import struct
import sys
import time

import numpy as np
import pytest
import soundfile as sf

from faced import channels, schema
from faced.core import lipsync as ls
from faced.core.frame import Sample
from faced.core.fusion import Fusion, Layer
from faced.errors import ConfigErrors, ControlError
from faced.sources.base import SourceContext
from faced.sources.lipsync import LipsyncOptions, LipsyncSource
from support.wait import until

J = channels.INDEX["jawOpen"]


class FakeClock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def make(clock=None, **opts) -> LipsyncSource:
    """The source; by default the energy method analysed once per hop (the paper's
    arithmetic these tests check exactly; tests/sources/test_lipsync_live.py covers the rest)."""
    opts.setdefault("method", "energy")
    opts.setdefault("analysis", "hop")
    o = schema.build(LipsyncOptions, opts, "sources.lipsync")
    return LipsyncSource("lipsync", o, SourceContext(clock=clock or time.monotonic))


def wait_for(pred, timeout=20.0):
    return until(pred, timeout)


def blocks_of(path, block=512):
    x, rate = sf.read(path, dtype="float32")
    for i in range(0, x.size, block):
        yield x[i:i + block], rate, (i + block) / rate


def test_layer_defaults():
    d = LipsyncSource.LAYER_DEFAULTS
    assert d["priority"] == 50 and d["mode"] == "override" and d["mask"] == ["mouth", "jaw"]


def test_speech_drives_the_mouth_and_silence_hands_it_back(two_sentences):
    clock = FakeClock()
    src = make(clock)
    mapping = ls.LipsyncMapping()
    below = Sample.from_weights({"jawOpen": 0.1, "mouthSmileLeft": 0.4}, 0.0)
    d = LipsyncSource.LAYER_DEFAULTS
    fusion = Fusion([Layer("webcam", priority=20),
                     Layer("lipsync", priority=d["priority"], mask=tuple(d["mask"]),
                           fade_ms=d["fade_ms"], stale_ms=d["stale_ms"])])
    trace = []
    an = ls.LipsyncAnalyser(48000)
    for x, rate, t in blocks_of(two_sentences):
        clock.now = 1000.0 + t
        src.feed(x, rate, clock.now)
        frames = an.feed(x)
        s = src.sample(clock.now)
        below = Sample(below.values, below.mask, clock.now)
        r = fusion.step(clock.now, {"webcam": below, "lipsync": s})
        trace.append((t, s, r, frames[-1] if frames else None))
    voiced = [(s, r, f) for t, s, r, f in trace if s is not None and s.confidence == 1.0]
    assert len(voiced) > 100
    # a voiced sample is exactly the mapping of the analysis, over the mapped channels only
    # (a 512-sample block ends an 800-sample hop only on some blocks: check those, all of them)
    analysed = [(s, f) for s, _, f in voiced if f is not None]
    assert len(analysed) > 50
    for s, f in analysed:
        v, _ = mapping.vector(f.kiss, f.lips_closed, f.jaw)
        assert np.array_equal(s.mask, mapping.mask)
        assert np.allclose(s.values[mapping.mask], v[mapping.mask])
    s, r, f = voiced[len(voiced) // 2]
    assert s.extra["voice"] is True and set(s.extra["shapes"]) == {"kiss", "lipsClosed", "jaw"}
    assert len(s.extra["energies"]) == 4 and s.extra["via"] == "audio"
    # while talking the lipsync layer drives the jaw; the smile from below passes through
    talking = [r for _, s, r, _ in trace if r.alphas["lipsync"] == 1.0]
    assert talking and all(r.drivers["jaw"] == "lipsync" for r in talking)
    assert all(r.values[channels.INDEX["mouthSmileLeft"]] == pytest.approx(0.4) for r in talking)
    assert max(r.values[J] for r in talking) > 0.3
    # in the gap the layer fades out (no snap) and the webcam's jaw comes back
    alphas = [r.alphas["lipsync"] for _, _, r, _ in trace]
    drops = [a - b for a, b in zip(alphas, alphas[1:]) if b < a]
    assert drops and max(drops) <= (512 / 48000) / (d["fade_ms"] / 1000) + 1e-9
    gap = [r for t, s, r, _ in trace if 2.5 < t < 3.3]
    assert gap and all(r.alphas["lipsync"] == 0 and r.values[J] == pytest.approx(0.1) for r in gap)
    assert src.health()["counters"]["blocks"] == len(trace)


def test_file_input_runs_on_its_thread_and_reports_the_end(speech48):
    src = make(input="file", file=str(speech48), realtime=False)
    seen = []
    src.start()
    try:
        assert wait_for(lambda: "end of input" in src.health()["message"]), src.health()
        seen.append(src.sample(time.monotonic()))
    finally:
        src.stop()
    h = src.health()
    assert h["counters"]["blocks"] > 500 and h["rate"] == 48000 and h["input"].startswith("file")
    assert seen[0] is not None and seen[0].confidence == 0.0   # the gate closed at the end


def test_missing_file_is_reported_counted_and_retried(tmp_path):
    path = tmp_path / "nope.wav"
    src = make(input="file", file=str(path), retry_s=0.1)
    src.start()
    try:
        assert wait_for(lambda: src.health()["counters"].get("input_errors", 0) >= 3)
        h = src.health()
        assert h["state"] == "error" and "does not exist" in h["message"] and str(path) in h["message"]
        assert src.sample(time.monotonic()) is None
        # the file appears: the source picks it up
        sf.write(path, np.zeros(4800, dtype=np.float32), 48000)
        assert wait_for(lambda: "end of input" in src.health()["message"]), src.health()
    finally:
        src.stop()
    assert src.health()["state"] == "stopped"


def _stdin_source(monkeypatch, tmp_path, raw: bytes, **opts) -> LipsyncSource:
    """Standard input redirected from a raw file (``faced run < speech.raw``)."""
    path = tmp_path / "stdin.raw"
    path.write_bytes(raw)
    stream = open(path, "rb")  # closed by monkeypatch's teardown below
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(stream))
    return make(input="stdin", realtime=False, **opts)


def test_stdin_pcm_drives_the_source(monkeypatch, tmp_path, vowel48):
    x, _ = sf.read(vowel48, dtype="int16")
    src = _stdin_source(monkeypatch, tmp_path, x.tobytes(), pcm_format="s16le", pcm_rate=48000)
    src.start()
    try:
        assert wait_for(lambda: "end of input" in src.health()["message"]), src.health()
    finally:
        src.stop()
    h = src.health()
    assert h["rate"] == 48000 and h["counters"]["blocks"] > 50 and h["counters"]["samples"] > 20


def test_wrong_sample_format_is_counted_not_fatal(monkeypatch, tmp_path, speech48):
    x, _ = sf.read(speech48, dtype="int16")
    src = _stdin_source(monkeypatch, tmp_path, x.tobytes(), pcm_format="f32le", pcm_rate=48000)
    src.start()
    try:
        assert wait_for(lambda: "end of input" in src.health()["message"]), src.health()
    finally:
        src.stop()
    c = src.health()["counters"]
    assert c["blocks"] > 100 and c.get("clipped_samples", 0) + c.get("bad_samples", 0) > 1000
    assert "input_errors" not in c
    assert any("pcm_format" in w or "clipping" in w for w in src.health()["warnings"])


def test_dc_offset_and_clipping_are_counted(vowel48):
    src = make()
    for x, rate, t in blocks_of(vowel48):
        src.feed(np.clip(x * 6 + 0.2, -1, 1), rate, t)
    h = src.health()
    c = h["counters"]
    assert c["dc_windows"] > 10 and c["clipped_samples"] > 100
    assert len(h["warnings"]) == 2 and "lower the input gain" in h["warnings"][0]


def test_sample_rate_change_restarts_the_analysis(speech_wavs):
    src = make()
    for rate in (48000, 16000):
        for x, r, t in blocks_of(speech_wavs[rate]):
            src.feed(x, r, t)
        assert src.health()["rate"] == rate


# ---- commands ------------------------------------------------------------------------------
def test_viseme_commands_drive_the_mouth_then_expire():
    clock = FakeClock()
    src = make(clock, command_hold_ms=200)
    out = src.command("viseme", {"args": ["aa", 0.5]})
    assert out["weights"]["jawOpen"] == pytest.approx(0.35)
    s = src.sample(clock.now)
    assert s.values[J] == pytest.approx(0.35) and s.extra["via"] == "viseme"
    assert s.mask[channels.INDEX["mouthPucker"]] and s.values[channels.INDEX["mouthPucker"]] == 0
    assert src.health()["command"] == "viseme"
    clock.now += 0.25
    assert src.sample(clock.now) is None           # expired, no audio: nothing
    # named arguments (control endpoint) and blends
    src.command("lipsync.viseme", {"viseme": "ou"})
    assert src.sample(clock.now).values[channels.INDEX["mouthPucker"]] == pytest.approx(0.8)
    src.command("visemes", {"args": ["aa", 0.5, "ou", 0.5]})
    assert src.sample(clock.now).values[J] == pytest.approx(0.45)
    src.command("visemes", {"visemes": {"PP": 1.0}})
    assert src.sample(clock.now).values[channels.INDEX["mouthPressLeft"]] == pytest.approx(0.6)
    assert src.command("release", {"args": []}) == {"released": True}
    assert src.sample(clock.now) is None


def test_weights_energies_shapes_commands():
    clock = FakeClock()
    src = make(clock)
    src.command("weights", {"args": ["jawOpen", 0.3, "mouthFunnel", 0.2, "mouthSmile_L", 0.1]})
    s = src.sample(clock.now)
    assert s.as_dict() == pytest.approx({"jawOpen": 0.3, "mouthFunnel": 0.2, "mouthSmileLeft": 0.1})
    src.command("weights", {"weights": {"jawOpen": 0.6}})
    assert src.sample(clock.now).as_dict() == {"jawOpen": 0.6}
    out = src.command("energies", {"args": [0.5, 0.1, 0.1]})
    kiss, closed, jaw = ls.lip_shapes([0, 0.5, 0.1, 0.1])
    assert src.sample(clock.now).extra["shapes"] == pytest.approx({"kiss": kiss, "lipsClosed": closed, "jaw": jaw})
    assert out["weights"]["jawOpen"] == pytest.approx(min(1, 2 * jaw), abs=1e-4)
    src.command("energies", {"args": [0.0, 0.5, 0.1, 0.1]})    # four energies, e0 first
    assert src.sample(clock.now).extra["shapes"]["jaw"] == pytest.approx(jaw)
    src.command("shapes", {"args": [0.0, 0.0, 0.5]})
    assert src.sample(clock.now).values[J] == pytest.approx(1.0)


def test_params_command_changes_the_analysis_live():
    src = make()
    out = src.command("params", {"args": [0.6, 0.3]})
    assert out == {"threshold": 0.6, "smoothness": 0.3, "vocal_tract": 1.0}
    src.feed(np.zeros(4800, dtype=np.float32), 48000, 1.0)
    src.command("params", {"vocal_tract": 1.2})
    assert src.health()["params"] == {"threshold": 0.6, "smoothness": 0.3, "vocal_tract": 1.2}
    assert src._analyser.params.vocal_tract == 1.2


@pytest.mark.parametrize("name, args, match", [
    ("viseme", {"args": ["zz", 1.0]}, "OVRLipSync viseme"),
    ("viseme", {"args": ["aa", 1.5]}, "0 .. 1"),
    ("viseme", {"args": []}, "OVRLipSync viseme"),
    ("viseme", {"args": ["aa", 1, 2]}, r"lipsync.viseme.args: got \['aa', 1, 2\]; allowed: \(s viseme"),
    ("visemes", {"args": ["aa"]}, "pairs"),
    ("weights", {"args": ["notAShape", 0.5]}, "weights: got 'notAShape'; allowed: an ARKit"),
    ("weights", {"args": ["jawOpen", float("nan")]}, "finite"),
    ("weights", {"args": ["jawOpen", "x"]}, "finite"),
    ("energies", {"args": [0.1, 0.2]}, "3 band energies"),
    ("shapes", {"args": [0.1]}, "kiss"),
    ("params", {"args": [5.0]}, "threshold"),
    ("params", {"pitch": 1.0}, r"unknown field\(s\) \['pitch'\]; allowed: threshold"),
])
def test_bad_commands_are_clear_errors_and_counted(name, args, match):
    src = make()
    with pytest.raises(ControlError, match=match):
        src.command(name, args)
    assert src.health()["counters"]["bad_commands"] == 1


def test_unknown_command_uses_the_base_message():
    with pytest.raises(ControlError, match="has no command 'dance'"):
        make().command("dance", {})


# ---- options -------------------------------------------------------------------------------
@pytest.mark.parametrize("opts, path", [
    ({"input": "file"}, "sources.lipsync.file"),
    ({"input": "speaker"}, "sources.lipsync.input"),
    ({"threshold": 3.0}, "sources.lipsync.threshold"),
    ({"gate": {"open_db": -60, "close_db": -40}}, "sources.lipsync.gate.close_db"),
    ({"gate": {"loudness": 1}}, "sources.lipsync.gate.loudness"),
    ({"mapping": {"jaw": {"notAChannel": 1.0}}}, "sources.lipsync"),
    ({"pcm_format": "mp3"}, "sources.lipsync.pcm_format"),
    ({"latency": "medium"}, "sources.lipsync.latency"),
    ({"channels": 0}, "sources.lipsync.channels"),
])
def test_bad_options_name_the_key(opts, path):
    with pytest.raises(ConfigErrors) as err:
        schema.build(LipsyncOptions, opts, "sources.lipsync")
    assert any(e.path.startswith(path) for e in err.value.errors), err.value


def test_input_none_listens_to_nothing():
    src = make()
    src.start()
    try:
        h = src.health()
        assert h["state"] == "ok" and "commands only" in h["message"] and src._thread is None
    finally:
        src.stop()


def test_pcm_struct_sanity():
    # the stdin tests above rely on native int16 being little-endian here
    assert struct.pack("<h", 1) == np.array([1], dtype=np.int16).tobytes()


@pytest.mark.parametrize("name, args, unknown, allowed", [
    ("viseme", {"viseme": "aa", "wieght": 0.5}, "['wieght']", "viseme, weight"),
    ("shapes", {"kiss": 0.2, "lips_closed": 0.5}, "['lips_closed']", "jaw, kiss, lipsClosed"),
    ("release", {"now": True}, "['now']", "none"),
])
def test_a_mistyped_field_is_an_error_not_ignored(name, args, unknown, allowed):
    # 'wieght' drove the viseme at full strength; 'lips_closed' left the lips open
    src = make()
    with pytest.raises(ControlError) as ei:
        src.command(name, args)
    assert str(ei.value) == f"lipsync.{name}: unknown field(s) {unknown}; allowed: {allowed}"
    assert src.health()["counters"]["bad_commands"] == 1
    assert src.command("viseme", {"viseme": "aa", "weight": 0.5, "name": "lipsync"})["weights"]["jawOpen"] > 0
