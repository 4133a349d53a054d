"""Lip-sync accuracy against speech whose phoneme timing is known.

    .venv/bin/python -m bench.lipsync_accuracy [--quick] [--text 2] [--only voice:wpm:input,...]

Speech: English sentences spoken by libespeak-ng through ctypes (bench/_espeak.py); the
ground truth is espeak-ng's own phoneme events (each phoneme's audio position).  For
several voices and speeds, clean and with white noise at 10 dB SNR, every method runs
offline (the whole file, ``faced.offline.audio.process_audio``) and live (blocks of 256
samples at 48 kHz through :class:`faced.sources._lipsync_live.LiveLipsync`, the code the
lipsync source runs, its output compared with the audio ``delay`` earlier).

For every ground-truth phoneme of a class the measure is the mean output over the
middle half of the phoneme (at least the nearest frame); three AUCs (Mann-Whitney,
0.5 = chance):

* jaw   - jawOpen on open vowels (A: a aI aU V) > on p/b/m;
* close - mouthClose + press + roll on p/b/m > on open vowels;
* round - mouthPucker + funnel on rounded (u: U o@ oU O: w) > on spread (i: I eI E);
* spec  - (not a target) the closure's specificity: mouthClose + press + roll on p/b/m >
  on the other consonants (t d k g n l s z f v ...), whose lips stay apart;
* rcons - (not a target) rounding on those other consonants: the mean mouthPucker +
  funnel there over the mean on the rounded vowels (how much the lips round where no
  rounded vowel is; rounding does spread into neighbouring consonants in speech).

``--text 2`` speaks a second text (TEXT2), on which no threshold was chosen: the
out-of-sample check of the cues' thresholds.

Also the false opening on music and noise (frames with jawOpen > 0.1) and the speed of
the phoneme path (real-time factor on one core).
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import soundfile as sf

from scipy.signal import resample_poly

from bench._espeak import phoneme_class, synthesise
from bench._util import machine
from faced import channels
from faced.devices.phonemes import PhoneRecogniser
from faced.offline.audio import process_audio
from faced.sources._lipsync_live import LiveLipsync, LiveOptions

TEXT = (
    "Bob bought a map and a big bottle of milk. Mom put the box by the pump. "
    "The moon is blue, who knew you would do it too? Go home, or row the boat slowly. "
    "Please keep the cheese in the freezer, she said. Papa moved to Boston in May. "
    "A tall father walked up the dark path. Maybe Pam will bump the bulb. "
    "Do you want a cup of hot coffee or some warm soup? I saw five wide eyes in the night. "
    "We need to see the three green trees. Put the pen by the paper bag. "
    "Robert wore a wool coat to the pool. My pal Mike might buy a bike."
)
TEXT2 = (
    "Look at the blue shoes on the floor near the window. Ruth took a few good books to school. "
    "We will meet at three, so keep your feet dry. Bring the old rope home before the snow. "
    "Pete and Eve eat green beans each week. Who wants more of the cool juice? "
    "The way to the lake goes west past the gate. Throw the ball to Paul, not to me. "
    "Would you push the wet broom into the room? His baby sleeps in a tiny cradle."
)
VOICES = ("en-us", "en-us+f3", "en-us+m3", "en-us+f5")
SPEEDS = (175, 130, 230)
FPS = 60.0
LIVE_RATE, LIVE_BLOCK = 48000, 256
CLOSE = ("mouthClose", "mouthPressLeft", "mouthPressRight", "mouthRollLower", "mouthRollUpper")
ROUND = ("mouthPucker", "mouthFunnel")


def auc(pos: list[float], neg: list[float]) -> float:
    """P(pos > neg) + 0.5 P(equal) (Mann-Whitney U / (n m))."""
    if not pos or not neg:
        return float("nan")
    p, n = np.asarray(pos), np.asarray(neg)
    gt = (p[:, None] > n[None, :]).sum()
    eq = (p[:, None] == n[None, :]).sum()
    return float((gt + 0.5 * eq) / (p.size * n.size))


def measures(times: np.ndarray, frames: list[dict], truth: list[tuple[str, float, float]],
             delay: float = 0.0) -> dict[str, float]:
    """The three AUCs of weight frames at ``times`` (output time; it shows the audio at
    ``time - delay``) against espeak-ng's phonemes."""
    def col(names: tuple[str, ...]) -> np.ndarray:
        return np.array([sum(f.get(n, 0.0) for n in names) for f in frames])

    jaw, close, rnd = col(("jawOpen",)), col(CLOSE), col(ROUND)
    audio_t = times - delay
    by: dict[str, list[tuple[float, float, float]]] = {"bilabial": [], "open": [], "rounded": [], "spread": [],
                                                       "consonant": []}
    for name, a, b in truth:
        c = phoneme_class(name)
        if c is None:
            continue
        q0, q1 = a + 0.25 * (b - a), b - 0.25 * (b - a)
        sel = np.flatnonzero((audio_t >= q0) & (audio_t <= q1))
        if sel.size == 0:
            sel = np.array([int(np.argmin(np.abs(audio_t - 0.5 * (a + b))))])
        by[c].append((float(jaw[sel].mean()), float(close[sel].mean()), float(rnd[sel].mean())))
    rounded = np.mean([v[2] for v in by["rounded"]]) if by["rounded"] else float("nan")
    return {
        "rcons": float(np.mean([v[2] for v in by["consonant"]]) / rounded) if rounded > 0 else float("nan"),
        "jaw": auc([v[0] for v in by["open"]], [v[0] for v in by["bilabial"]]),
        "close": auc([v[1] for v in by["bilabial"]], [v[1] for v in by["open"]]),
        "round": auc([v[2] for v in by["rounded"]], [v[2] for v in by["spread"]]),
        "spec": auc([v[1] for v in by["bilabial"]], [v[1] for v in by["consonant"]]),
    }


def add_noise(x: np.ndarray, snr_db: float, seed: int = 0) -> np.ndarray:
    """White noise at ``snr_db`` below the speech's RMS (over samples above -50 dBFS)."""
    rng = np.random.default_rng(seed)
    loud = x[np.abs(x) > 10 ** (-50 / 20)]
    rms = float(np.sqrt(np.mean(loud ** 2))) if loud.size else 0.1
    return (x + rng.standard_normal(x.size) * rms * 10 ** (-snr_db / 20)).astype(np.float32)


def offline(path: Path, method: str, transcript: str | None = None) -> tuple[np.ndarray, list[dict]]:
    frames = list(process_audio(path, rate=FPS, method=method, transcript=transcript, digits=None))
    return np.array([f["t"] for f in frames]), [f["weights"] for f in frames]


def live(x: np.ndarray, rate: int, method: str, text: str | None = None
         ) -> tuple[np.ndarray, list[dict], float, float]:
    """Blocks of LIVE_BLOCK at LIVE_RATE through LiveLipsync -> (output times, weights,
    delay s, seconds of CPU per second of audio).  ``text``: sent first, as a TTS engine
    sends ``/faced/lipsync/text`` before it speaks."""
    y = resample_poly(x, LIVE_RATE // 50, rate // 50) if rate != LIVE_RATE else x
    ll = LiveLipsync(LIVE_RATE, LiveOptions(method=method))
    if text:
        ll.set_text(text)
    times, frames = [], []
    names = [channels.CHANNEL_NAMES[i] for i in np.flatnonzero(ll.mask)]
    cols = np.flatnonzero(ll.mask)
    t0 = time.process_time()
    for i in range(0, y.size - LIVE_BLOCK + 1, LIVE_BLOCK):
        ll.feed(y[i: i + LIVE_BLOCK])
        ll.recognise()                    # the worker thread's step, here in line
        out = ll.output()
        if out is None:
            continue
        times.append((i + LIVE_BLOCK) / LIVE_RATE)
        frames.append(dict(zip(names, map(float, out.values[cols]))))
    cpu = (time.process_time() - t0) / (y.size / LIVE_RATE)
    return np.array(times), frames, ll.delay_s, cpu


def conditions(quick: bool) -> list[tuple[str, int, str]]:
    """(voice, words per minute, "clean" | "10dB" (white noise at 10 dB SNR) | "quiet" (-20 dB))."""
    if quick:
        return [("en-us", 175, "clean"), ("en-us+f3", 175, "clean"), ("en-us", 175, "10dB")]
    out = [(v, 175, "clean") for v in VOICES]
    out += [("en-us", s, "clean") for s in SPEEDS[1:]]
    out += [("en-us+f3", 175, "quiet")]
    out += [(v, 175, "10dB") for v in ("en-us", "en-us+f3")]
    return out


def parse_conditions(argv: list[str]) -> list[tuple[str, int, str]] | None:
    """``--only voice:wpm:input,...`` (e.g. ``en-us+f3:175:10dB``), or None."""
    for i, a in enumerate(argv):
        if a == "--only" and i + 1 < len(argv):
            return [(v, int(w), k) for v, w, k in (c.split(":") for c in argv[i + 1].split(","))]
    return None


def main(argv: list[str] | None = None) -> dict:
    argv = sys.argv[1:] if argv is None else argv
    quick = "--quick" in argv
    only = parse_conditions(argv)
    text = TEXT2 if any(a == "--text" and argv[i + 1: i + 2] == ["2"] for i, a in enumerate(argv)) else TEXT
    live_methods = ("energy", "both") if "--no-live-phonemes" in argv else ("energy", "phonemes", "both")
    methods = ("energy", "phonemes", "both")
    rows = []
    tmp = Path(tempfile.mkdtemp(prefix="faced-lsacc-"))
    print(f"machine: {machine()}")
    print(f"text: {'TEXT2 (out of sample)' if text is TEXT2 else 'TEXT'}")
    print(f"{'voice':<10s} {'wpm':>4s} {'input':>5s} {'method':<9s} {'mode':<7s} "
          f"{'jaw':>5s} {'close':>5s} {'round':>5s} {'delay':>6s} {'spec':>5s} {'rcons':>5s}")
    for voice, wpm, noisy in only or conditions(quick):
        x, rate, truth = synthesise(text, voice, wpm)
        if noisy == "10dB":
            x = add_noise(x, 10.0)
        elif noisy == "quiet":
            x = (x * 0.1).astype(np.float32)
        x = np.concatenate((np.zeros(rate // 4, np.float32), x, np.zeros(rate // 4, np.float32)))
        truth = [(n, a + 0.25, b + 0.25) for n, a, b in truth]
        path = tmp / f"{voice}-{wpm}-{noisy}.wav"
        sf.write(path, x, rate, subtype="FLOAT")
        runs = [(m, "offline") for m in methods] + [("text", "offline")] + [(m, "live") for m in live_methods]
        for method, mode in runs:
            if mode == "offline":
                if method == "text":
                    t, fr = offline(path, "both", transcript=text)
                else:
                    t, fr = offline(path, method)
                delay = 0.0
            else:
                t, fr, delay, _ = live(x, rate, method)
            m = measures(t, fr, truth, delay)
            rows.append({"voice": voice, "wpm": wpm, "noise": noisy, "method": method, "mode": mode,
                         **m, "delay_ms": delay * 1000.0})
            print(f"{voice:<10s} {wpm:>4d} {noisy:>5s} {method:<9s} {mode:<7s} "
                  f"{m['jaw']:5.2f} {m['close']:5.2f} {m['round']:5.2f} {delay * 1000:5.0f}ms {m['spec']:5.2f} "
                  f"{m['rcons']:5.2f}",
                  flush=True)
    for method, mode in [(m, "offline") for m in methods] + [("text", "offline")] + \
            [(m, "live") for m in live_methods]:
        sel = [r for r in rows if r["method"] == method and r["mode"] == mode]
        if not sel:
            continue
        worst = {k: min(r[k] for r in sel) for k in ("jaw", "close", "round", "spec")}
        print(f"worst over conditions  {method:<9s} {mode:<7s} jaw {worst['jaw']:.2f} "
              f"close {worst['close']:.2f} round {worst['round']:.2f} (spec {worst['spec']:.2f}, "
              f"rcons at most {max(r['rcons'] for r in sel):.2f})")
    speed = bench_speed(tmp) if "--no-extras" not in argv else {}
    calm = bench_calm(tmp) if "--no-extras" not in argv else {}
    for p in tmp.iterdir():
        os.unlink(p)
    tmp.rmdir()
    return {"rows": rows, "speed": speed, "calm": calm}


def bench_speed(tmp: Path, runs: int = 3) -> dict:
    """Real-time factor of offline phone recognition and of the live path (``runs`` runs
    of it: each, the slowest and the median), one core, CPU time."""
    x, rate, _ = synthesise(TEXT, "en-us", 175)
    dur = x.size / rate
    rec = PhoneRecogniser()
    t0 = time.process_time()
    rec.recognise(x, rate)
    off = dur / (time.process_time() - t0)
    rtfs = []
    for _ in range(runs):
        _, _, _, cpu = live(x, rate, "both")
        rtfs.append(1.0 / cpu if cpu > 0 else float("inf"))
    out = {"offline_rtf": off, "live_rtf": float(np.median(rtfs)), "live_rtf_min": min(rtfs),
           "live_rtfs": rtfs, "audio_s": dur}
    print(f"speed: offline recognition {off:.1f}x real time, live path (energy + phones + track + cues) "
          f"{', '.join(f'{r:.1f}' for r in rtfs)}x real time in {runs} runs (slowest {min(rtfs):.1f}x, "
          f"median {out['live_rtf']:.1f}x; CPU time, {dur:.1f} s of speech)")
    return out


def bench_calm(tmp: Path) -> dict:
    """False opening (jawOpen > 0.1) on music-like tones and on noise, per method."""
    rate = 22050
    t = np.arange(rate * 6) / rate
    rng = np.random.default_rng(1)
    notes = 220.0 * 2 ** (rng.integers(0, 12, 24) / 12.0)
    f = np.repeat(notes, t.size // notes.size + 1)[: t.size]
    music = 0.3 * np.sin(2 * np.pi * np.cumsum(f) / rate) + 0.1 * np.sin(4 * np.pi * np.cumsum(f) / rate)
    music += 0.05 * (rng.random(t.size) < 0.002) * rng.standard_normal(t.size) * 5   # percussion clicks
    noise = 0.1 * rng.standard_normal(t.size)
    out = {}
    for name, sig in (("music", music), ("noise", noise)):
        path = tmp / f"{name}.wav"
        sf.write(path, sig.astype(np.float32), rate, subtype="FLOAT")
        for method in ("energy", "phonemes", "both"):
            _, fr = offline(path, method)
            frac = float(np.mean([w.get("jawOpen", 0.0) > 0.1 for w in fr]))
            out[f"{name}/{method}/offline"] = frac
            _, fl, _, _ = live(sig.astype(np.float32), rate, method)
            out[f"{name}/{method}/live"] = float(np.mean([w.get("jawOpen", 0.0) > 0.1 for w in fl]))
    print("false opening (jawOpen > 0.1): " + ", ".join(f"{k} {v * 100:.1f}%" for k, v in out.items()))
    return out


if __name__ == "__main__":
    main()
