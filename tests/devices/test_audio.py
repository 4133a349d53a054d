"""Audio inputs through their seam (blocks of mono float32): real files in WAV, FLAC and
OGG, raw PCM from a real pipe (sox), bad files and formats."""

from __future__ import annotations

import struct
import subprocess
import threading
import time

import numpy as np
import pytest
import soundfile as sf

from faced.devices import audio
from faced.errors import DeviceError


def collect(inp, stop=None, limit=None):
    out = []
    for b in inp.blocks(stop):
        out.append(b)
        if limit is not None and len(out) >= limit:
            break
    return out


@pytest.fixture(scope="module")
def encoded(tmp_path_factory, speech48):
    """The speech file re-encoded by libsndfile as FLAC and OGG Vorbis, plus a stereo WAV."""
    d = tmp_path_factory.mktemp("encoded")
    x, rate = sf.read(speech48, dtype="float32")
    sf.write(d / "speech.flac", x, rate, format="FLAC")
    sf.write(d / "speech.ogg", x, rate, format="OGG", subtype="VORBIS")
    sf.write(d / "stereo.wav", np.stack([x, 0.5 * x], axis=1), rate, subtype="FLOAT")
    return {"wav": speech48, "flac": d / "speech.flac", "ogg": d / "speech.ogg", "stereo": d / "stereo.wav"}


@pytest.mark.parametrize("kind", ["wav", "flac", "ogg"])
def test_file_input_reads_every_format_block_by_block(encoded, kind):
    ref, rate = sf.read(encoded["wav"], dtype="float32")
    inp = audio.FileInput(encoded[kind], block=1000, realtime=False).open()
    assert inp.rate == 48000 and inp.channels == 1 and inp.format == kind.upper()
    blocks = collect(inp)
    assert all(b.samples.dtype == np.float32 and b.samples.ndim == 1 and b.rate == 48000 for b in blocks)
    assert all(b.samples.size == 1000 for b in blocks[:-1])
    x = np.concatenate([b.samples for b in blocks])
    if kind == "ogg":  # lossy: same length, same envelope
        assert x.size == ref.size
        assert abs(np.sqrt(np.mean(x ** 2)) - np.sqrt(np.mean(ref ** 2))) < 0.01
    else:
        assert np.array_equal(x, ref)


def test_stereo_files_are_mixed_to_mono(encoded):
    ref, _ = sf.read(encoded["wav"], dtype="float32")
    x = np.concatenate([b.samples for b in collect(audio.FileInput(encoded["stereo"], realtime=False))])
    assert np.allclose(x, 0.75 * ref, atol=1e-6)


def test_realtime_file_blocks_are_due_one_block_apart_and_never_early(audio_dir):
    path = audio_dir / "short.wav"
    sf.write(path, np.zeros(4800, dtype=np.float32), 48000)
    inp = audio.FileInput(path, block=480, realtime=True)
    seen = []
    for b in inp.blocks():
        seen.append((b.t, time.monotonic()))
    assert len(seen) == 10
    due = [t for t, _ in seen]
    assert np.allclose(np.diff(due), 0.01)
    assert all(arrived >= t for t, arrived in seen)


def test_loop_starts_again_and_stop_ends_it(audio_dir):
    path = audio_dir / "ramp.wav"
    ramp = (np.arange(1000, dtype=np.float32) / 2000.0)
    sf.write(path, ramp, 8000, subtype="FLOAT")
    stop = threading.Event()
    got = []
    for b in audio.FileInput(path, block=300, realtime=False, loop=True).blocks(stop):
        got.append(b.samples)
        if sum(s.size for s in got) > 2500:
            stop.set()
    x = np.concatenate(got)
    assert np.array_equal(x[:1000], ramp) and np.array_equal(x[1000:2000], ramp)


@pytest.mark.parametrize("make, match", [
    (lambda d: d / "missing.wav", "does not exist"),
    (lambda d: d, "is a directory"),
    (lambda d: (d / "text.wav").write_text("this is not audio\n" * 20) and d / "text.wav", "cannot read audio file"),
    (lambda d: (d / "noise.mp3").write_bytes(bytes(range(256)) * 8) and d / "noise.mp3", "allowed: WAV, FLAC, OGG"),
])
def test_unreadable_files_are_clear_errors(tmp_path, make, match):
    path = make(tmp_path)
    with pytest.raises(DeviceError, match=match) as err:
        audio.FileInput(path).open()
    assert str(path) in str(err.value)


def test_truncated_wav_is_a_clear_error_or_reads_what_is_there(tmp_path, speech48):
    data = speech48.read_bytes()
    bad = tmp_path / "truncated.wav"
    bad.write_bytes(data[:30])          # header cut in the middle
    with pytest.raises(DeviceError, match="truncated.wav"):
        audio.FileInput(bad).open()
    short = tmp_path / "short.wav"
    short.write_bytes(data[: len(data) // 2 + 1])   # data chunk cut (odd byte count)
    blocks = collect(audio.FileInput(short, realtime=False))
    assert sum(b.samples.size for b in blocks) > 10000


def test_bad_block_size_is_rejected():
    with pytest.raises(DeviceError, match="block size"):
        audio.FileInput("x.wav", block=3)


# ---- raw PCM ------------------------------------------------------------------------------
@pytest.mark.parametrize("fmt, raw, expected", [
    ("s16le", struct.pack("<3h", 0, 16384, -32768), [0.0, 0.5, -1.0]),
    ("s16be", struct.pack(">3h", 0, 16384, -32768), [0.0, 0.5, -1.0]),
    ("s32le", struct.pack("<2i", 1 << 30, -(1 << 31)), [0.5, -1.0]),
    ("s24le", bytes([0, 0, 0x40, 0, 0, 0x80, 0xFF, 0xFF, 0xFF]), [0.5, -1.0, -1 / (1 << 23)]),
    ("f32le", struct.pack("<2f", 0.25, -0.75), [0.25, -0.75]),
    ("f64le", struct.pack("<2d", 0.125, 1.0), [0.125, 1.0]),
    ("u8", bytes([128, 192, 0]), [0.0, 0.5, -1.0]),
])
def test_decode_pcm_golden_values(fmt, raw, expected):
    assert audio.decode_pcm(raw, fmt).tolist() == pytest.approx(expected)


def test_decode_pcm_mixes_channels_and_ignores_a_partial_frame():
    raw = struct.pack("<4h", 16384, -16384, 8192, 8192) + b"\x01"
    assert audio.decode_pcm(raw, "s16le", channels=2).tolist() == pytest.approx([0.0, 0.25])
    with pytest.raises(DeviceError, match="allowed: s16le"):
        audio.decode_pcm(raw, "mp3")


def test_pcm_from_a_real_pipe_matches_the_file(speech48, tmp_path, require_tool):
    sox = require_tool("sox")
    ref16 = tmp_path / "ref16.wav"
    subprocess.run([sox, str(speech48), "-r", "16000", "-b", "16", str(ref16)], check=True)
    ref, _ = sf.read(ref16, dtype="float32")
    proc = subprocess.Popen([sox, str(ref16), "-t", "raw", "-e", "signed-integer", "-b", "16", "-L", "-"],
                            stdout=subprocess.PIPE)
    try:
        counts = {}
        inp = audio.PcmStreamInput(proc.stdout, rate=16000, sample_format="s16le", block=512,
                                   on_count=lambda n, k: counts.__setitem__(n, counts.get(n, 0) + k))
        blocks = collect(inp)
    finally:
        proc.stdout.close()
        proc.wait(10)
    x = np.concatenate([b.samples for b in blocks])
    assert x.size == ref.size and np.allclose(x, ref, atol=1 / 32768)
    assert all(b.rate == 16000 for b in blocks) and counts == {}


def test_pcm_stream_counts_a_partial_last_frame(tmp_path):
    import io

    raw = struct.pack("<100h", *range(100)) + b"\x07"
    counts = {}
    inp = audio.PcmStreamInput(io.BytesIO(raw), rate=8000, block=64,
                               on_count=lambda n, k: counts.__setitem__(n, counts.get(n, 0) + k))
    x = np.concatenate([b.samples for b in collect(inp)])
    assert x.size == 100 and counts == {"partial_frame": 1}


@pytest.mark.parametrize("kw, match", [
    ({"sample_format": "s12"}, "allowed: s16le"),
    ({"rate": 10}, "sample rate"),
    ({"channels": 0}, "channel count"),
])
def test_bad_pcm_options(kw, match):
    with pytest.raises(DeviceError, match=match):
        audio.PcmStreamInput(None, **kw)


def test_microphone_options_are_checked():
    with pytest.raises(DeviceError, match="block size"):
        audio.MicrophoneInput(block=1)
    with pytest.raises(DeviceError, match="sample rate"):
        audio.MicrophoneInput(rate=5)
    with pytest.raises(DeviceError, match="latency"):
        audio.MicrophoneInput(latency="fast")
    with pytest.raises(DeviceError, match="channel count"):
        audio.MicrophoneInput(channels=0)
