"""Lip-sync benchmarks.

    .venv/bin/python -m bench.lipsync [--quick]

1. Analysis of one 1024-sample window at 48 kHz (FFT, smoothing, dB, bands, formulas,
   gate), and ``feed()`` of one 1024-sample block at 48 and 16 kHz (target: median
   <= 0.2 ms).
2. Offline ``process_audio`` of a one-minute espeak-ng WAV: real-time factor.
3. Audio-to-publish latency in-process with the real Engine and TickLoop at 60 Hz (ZeroMQ
   and VMC sinks on loopback): blocks of a tone-burst file paced in real time as a
   microphone delivers them, fed to the lipsync source exactly as its input thread does.
   (a) data path: from the capture of a block's first sample to the tick that published
   the analysis of that block (bound: one block + one tick); (b) onset to first visible
   change of the published jawOpen (adds the hop, the Web Audio smoothing and the layer
   fade-in).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import soundfile as sf

from bench._util import fmt, machine, summary
from faced.core import lipsync as ls


def bench_analysis(n: int) -> list[dict]:
    rng = np.random.default_rng(0)
    out = []
    an = ls.LipsyncAnalyser(48000)
    x = rng.standard_normal(1024) * 0.1
    for _ in range(200):
        an.analyse_window(x)
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        an.analyse_window(x)
        ts.append(time.perf_counter() - t0)
    out.append(summary(ts, 1e3, "analyse one 1024-sample window @48k"))
    for rate in (48000, 16000):
        an = ls.LipsyncAnalyser(rate)
        block = (rng.standard_normal(1024) * 0.1).astype(np.float32)
        ts = []
        for _ in range(n):
            t0 = time.perf_counter()
            an.feed(block)
            ts.append(time.perf_counter() - t0)
        out.append(summary(ts, 1e3, f"feed one 1024-sample block @{rate // 1000}k"))
    # per-block analysis (the live path), on a voiced harmonic signal so the voice
    # adaptation (F0 every other voiced window) runs
    from faced.core.lipsync_adapt import AdaptParams
    t = np.arange(48000 * 4) / 48000
    voiced = (0.05 * sum(np.sin(2 * np.pi * 130 * k * t) / k for k in range(1, 30))).astype(np.float32)
    for size in (1024, 256):
        for adapt in (None, AdaptParams()):
            an = ls.LipsyncAnalyser(48000, None, None, adapt)
            ts = []
            for i in range(n):
                j = (i * size) % (voiced.size - size)
                blk = voiced[j: j + size]
                t0 = time.perf_counter()
                an.feed_block(blk)
                ts.append(time.perf_counter() - t0)
            name = f"feed_block {size} @48k, voiced, adapt {'on' if adapt else 'off'}"
            out.append(summary(ts, 1e3, name))
    return out


def _tone_bursts(path: Path, bursts: int, rate: int = 48000) -> list[int]:
    """0.6 s silence + 0.6 s of a loud 600 Hz tone, repeated; returns the onset indices."""
    t = np.arange(int(0.6 * rate)) / rate
    tone = (0.3 * np.sin(2 * np.pi * 600 * t)).astype(np.float32)
    silence = np.zeros_like(tone)
    x = np.concatenate([np.concatenate([silence, tone]) for _ in range(bursts)] + [silence])
    sf.write(path, x, rate, subtype="FLOAT")
    return [k * 2 * tone.size + tone.size for k in range(bursts)]


def bench_latency(block: int, bursts: int, tmp: Path) -> tuple[dict, dict, dict]:
    """The audio -> publish run of bench.latency (one implementation), read two ways."""
    from bench.latency import first_publish_ms, run_audio

    r = run_audio(block, "on_data", bursts, tmp)
    rate = 48000
    # (b) onset to the first published jawOpen above the layer below
    vis = []
    for n0 in r["onsets"]:
        t_on = r["start"] + n0 / rate
        hit = next((pub for pub, jaw, _ in r["published"] if pub >= t_on and jaw > 0.05 + 0.01), None)
        if hit is not None and hit - t_on < 0.6:
            vis.append(hit - t_on)
    return (summary(first_publish_ms(r, block), 1.0, f"block {block}: first sample -> publish"),
            summary(vis, 1e3, f"block {block}: onset -> visible jawOpen"),
            {"block_ms": block / rate * 1e3, "tick_ms": 1e3 / 60, "blocks": len(r["blocks_t"])})


def _minute_wav(tmp: Path) -> Path:
    espeak, sox = shutil.which("espeak-ng"), shutil.which("sox")
    if not espeak or not sox:
        sys.exit("bench.lipsync needs espeak-ng and sox (requirements/apt/lipsync.txt)")
    text = ("The quick brown fox jumps over the lazy dog. Papa moved to Boston in the spring. "
            "She sells sea shells by the sea shore, and the shells she sells are surely sea shells. ") * 8
    raw = tmp / "speech-raw.wav"
    subprocess.run([espeak, "-w", str(raw), text], check=True)
    out = tmp / "minute-48k.wav"
    subprocess.run([sox, str(raw), "-r", "48000", str(out), "trim", "0", "60"], check=True)
    return out


def bench_offline(tmp: Path, repeats: int) -> dict:
    from faced.offline import process_audio

    wav = _minute_wav(tmp)
    dur = sf.info(wav).duration
    times = []
    frames = 0
    for _ in range(repeats):
        t0 = time.perf_counter()
        frames = sum(1 for _ in process_audio(wav))
        times.append(time.perf_counter() - t0)
    med = float(np.median(times))
    return {"duration_s": dur, "frames": frames, "median_s": med, "rtf": med / dur, "speed": dur / med}


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    quick = "--quick" in argv
    print(f"machine: {machine()}")
    print("command: .venv/bin/python -m bench.lipsync" + (" --quick" if quick else ""))
    print("\n1. analysis")
    for s in bench_analysis(2000 if quick else 20000):
        print("  " + fmt(s, "ms"))
    with tempfile.TemporaryDirectory(prefix="faced-bench-lipsync-") as d:
        tmp = Path(d)
        print("\n2. offline process_audio of a one-minute WAV (48 kHz, 60 frames/s)")
        r = bench_offline(tmp, 2 if quick else 5)
        print(f"  {r['duration_s']:.1f} s of audio -> {r['frames']} frames in {r['median_s'] * 1e3:.0f} ms "
              f"(median of runs): real-time factor {r['rtf']:.4f} ({r['speed']:.0f}x faster than real time)")
        print("\n3. audio-to-publish latency (60 Hz ticks, 48 kHz audio paced in real time)")
        for block in (256, 512, 1024):
            a, b, info = bench_latency(block, 6 if quick else 20, tmp)
            print(f"  block {info['block_ms']:.1f} ms + tick {info['tick_ms']:.1f} ms = "
                  f"{info['block_ms'] + info['tick_ms']:.1f} ms bound ({info['blocks']} blocks)")
            print("  " + fmt(a, "ms"))
            print("  " + fmt(b, "ms"))


if __name__ == "__main__":
    main()
