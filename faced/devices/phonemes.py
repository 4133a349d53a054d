"""Phone recognition and alignment with PocketSphinx 5 (imported only here).

The PyPI wheel ``pocketsphinx`` ships the en-us acoustic model, the CMU dictionary and
a phone language model (REFERENCES.md 14); nothing is downloaded.  Audio at any rate is
resampled to the model's 16 kHz.

* :class:`PhoneRecogniser` - whole-file phone recognition (allphone search, as Rhubarb
  Lip Sync does) and forced alignment of a known text (``align``: the CMU dictionary's
  pronunciations, and espeak-ng's for words it lacks).  Consumes float audio; emits
  :class:`~faced.core.lipsync_track.Phone` lists with times in seconds.
* :class:`StreamingPhones` - the live form: blocks in, the phones so far out (the
  decoder's partial hypothesis; the utterance restarts after a pause so the work per
  block stays bounded).  Not thread-safe: one thread owns it (the lipsync source runs it
  on its own worker thread, off the tick).

A missing package or a model that fails to load raises :class:`~faced.errors.DeviceError`.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
from typing import Any

import numpy as np

from faced.core.lipsync_track import Phone
from faced.errors import DeviceError

__all__ = ["MODEL_RATE", "PhoneRecogniser", "Resampler", "StreamingPhones", "espeak_phones",
           "load_decoder", "text_phones"]

MODEL_RATE = 16000
FRAME_S = 0.01          # PocketSphinx frames are 10 ms


def _ps() -> Any:
    try:
        import pocketsphinx
    except ImportError as err:
        raise DeviceError("phoneme lip-sync needs the 'pocketsphinx' package (pip install faced[audio]): "
                          f"{err}") from err
    return pocketsphinx


def load_decoder(mode: str = "allphone", lw: float = 2.0, beam: float = 1e-10,
                 pbeam: float = 1e-10, model_dir: str | None = None) -> Any:
    """A PocketSphinx ``Decoder`` for ``mode`` ``"allphone"`` (phone recognition) or
    ``"align"`` (dictionary, for forced alignment).  DeviceError when it cannot load."""
    ps = _ps()
    base = model_dir or os.path.join(ps.get_model_path(), "en-us")
    hmm = os.path.join(base, "en-us")
    if not os.path.isdir(hmm):
        raise DeviceError(f"PocketSphinx acoustic model {hmm!r} is missing; allowed: a directory "
                          "holding en-us/ (the pocketsphinx wheel's model)")
    kw: dict[str, Any] = {"hmm": hmm, "samprate": MODEL_RATE, "loglevel": "FATAL"}
    if mode == "allphone":
        kw.update(allphone=os.path.join(base, "en-us-phone.lm.bin"), lw=lw, beam=beam, pbeam=pbeam)
    elif mode == "align":
        kw.update(lm=None, dict=os.path.join(base, "cmudict-en-us.dict"), beam=beam, wbeam=beam)
    else:
        raise DeviceError(f"decoder mode {mode!r} is unknown; allowed: 'allphone', 'align'")
    try:
        return ps.Decoder(**kw)
    except Exception as err:
        raise DeviceError(f"PocketSphinx failed to load from {base!r}: {err}") from err


class Resampler:
    """Streaming resampling to 16 kHz by windowed-sinc interpolation (numpy only: no
    import of scipy.signal on the recogniser's thread), low-passed at 0.9 of the lower
    Nyquist frequency; the same arithmetic whatever the block sizes.  The rate ratio is
    exact (``up / down`` in lowest terms), so the interpolation weights of the ``up``
    phases are computed once.  ``feed(x)`` -> the int16 samples ready (it waits
    ``half`` input samples of look-ahead)."""

    def __init__(self, rate: int, taps: int = 16) -> None:
        if not isinstance(rate, int) or not 1000 <= rate <= 384000:
            raise DeviceError(f"audio rate {rate!r} is out of range; allowed: 1000 .. 384000 Hz")
        self.rate = rate
        g = math.gcd(rate, MODEL_RATE)
        self.up, self.down = MODEL_RATE // g, rate // g      # output m is at input m * down / up
        step = rate / MODEL_RATE
        cut = 0.9 * min(1.0, 1.0 / step)
        self.half = int(np.ceil(taps * max(1.0, step)))
        self._k = np.arange(-self.half + 1, self.half + 1)
        d = (np.arange(self.up) / self.up)[:, None] - self._k[None, :]
        self._w = cut * np.sinc(cut * d) * (0.5 + 0.5 * np.cos(np.pi * d / self.half))   # (up, 2 half)
        self._buf = np.zeros(self.half)                   # input history, starts with silence
        self._base = -self.half                           # input index of _buf[0]
        self._m = 0                                       # index of the next output sample
        self._w0r = self._w[0][::-1].copy()
        self._dither = _Dither()

    def feed(self, x: np.ndarray) -> np.ndarray:
        self._buf = np.concatenate((self._buf, np.asarray(x, dtype=np.float64).reshape(-1)))
        last = self._base + self._buf.size - self.half    # outputs need base index < last
        m_end = (last * self.up + self.down - 1) // self.down if last > 0 else 0
        n = m_end - self._m
        if n <= 0:
            return np.zeros(0, dtype=np.int16)
        if self.up == 1:        # an integer ratio (48 kHz -> 16 kHz): one phase, a convolution
            first = self._m * self.down + int(self._k[0]) - self._base
            seg = self._buf[first: first + (n - 1) * self.down + self._k.size]
            y = np.convolve(seg, self._w0r, "valid")[:: self.down]
        else:
            m = self._m + np.arange(n)
            base = (m * self.down) // self.up
            phase = (m * self.down) % self.up
            idx = base[:, None] + self._k[None, :] - self._base
            y = (self._buf[idx] * self._w[phase]).sum(axis=1)
        self._m = int(m_end)
        drop = max(0, int((self._m * self.down) // self.up) - self.half - self._base)
        if drop:
            self._buf = self._buf[drop:]
            self._base += drop
        return _pcm16(y, self._dither)


def _to16k(samples: np.ndarray, rate: int) -> np.ndarray:
    from scipy.signal import resample_poly

    x = np.asarray(samples, dtype=np.float64)
    if rate != MODEL_RATE:
        g = math.gcd(int(rate), MODEL_RATE)
        x = resample_poly(x, MODEL_RATE // g, int(rate) // g)
    return _pcm16(x, _Dither())


class _Dither:
    """+-1 LSB of seeded dither, drawn from a table in turn (drawing per block is slow)."""

    def __init__(self, size: int = 1 << 16) -> None:
        self._table = np.random.default_rng(0).integers(-1, 2, size).astype(np.float64)
        self._i = 0

    def take(self, n: int) -> np.ndarray:
        t, i = self._table, self._i
        if n > t.size - i:
            out = np.resize(np.roll(t, -i), n)
            self._i = (i + n) % t.size
            return out
        self._i = i + n
        return t[i: i + n]


def _pcm16(x: np.ndarray, dither: _Dither) -> np.ndarray:
    """int16 with +-1 LSB of (seeded) dither: PocketSphinx's features go wrong on exact
    digital silence (log of zero energy), which synthetic and gated audio contain."""
    d = dither.take(x.size)
    return np.minimum(np.maximum(np.round(x * 32767.0) + d, -32768), 32767).astype(np.int16)


def _phones_of(segs: Any, offset: float = 0.0, min_end: float = -math.inf) -> list[Phone]:
    """Phones of a decoder's segments (those ending at or after ``min_end`` s)."""
    out = []
    first = (min_end - offset) / FRAME_S - 1.0
    for s in segs or []:
        if s.end_frame < first:
            continue
        out.append(Phone(str(s.word), offset + s.start_frame * FRAME_S, offset + (s.end_frame + 1) * FRAME_S, 1.0))
    return out


_WORD = re.compile(r"[a-z][a-z']*")


class PhoneRecogniser:
    """Whole-audio phone recognition and text alignment (see the module docstring)."""

    def __init__(self, lw: float = 2.0, model_dir: str | None = None) -> None:
        self._allphone = load_decoder("allphone", lw=lw, model_dir=model_dir)
        self._model_dir = model_dir

    def recognise(self, samples: np.ndarray, rate: int) -> list[Phone]:
        """Phones of the whole audio (times in s from its first sample)."""
        pcm = _to16k(samples, rate)
        d = self._allphone
        d.start_utt()
        d.process_raw(pcm.tobytes(), full_utt=True)
        d.end_utt()
        return _phones_of(d.seg())

    def align(self, samples: np.ndarray, rate: int, text: str) -> list[Phone]:
        """Phones of ``text`` aligned to the audio.  Words outside the CMU dictionary get
        espeak-ng's pronunciation; DeviceError when the text cannot be aligned."""
        words = _WORD.findall(text.lower())
        if not words:
            raise DeviceError(f"transcript {text[:60]!r} has no words; allowed: English text")
        pcm = _to16k(samples, rate).tobytes()
        alignment = None
        for attempt in range(2):          # a fresh decoder per try: its search state is one-shot
            d = load_decoder("align", beam=1e-48 if attempt == 0 else 1e-80, model_dir=self._model_dir)
            for w in words:
                if d.lookup_word(w) is None:
                    pron = espeak_phones(w)
                    if not pron:
                        raise DeviceError(f"transcript word {w!r} is not in the dictionary and espeak-ng "
                                          "gave no pronunciation for it")
                    d.add_word(w, " ".join(pron), True)
            try:
                d.set_align_text(" ".join(words))
                for second in (False, True):      # the word pass, then the phone pass
                    if second:
                        d.set_alignment()
                    d.start_utt()
                    d.process_raw(pcm, full_utt=True)
                    d.end_utt()
                alignment = d.get_alignment()
                break
            except RuntimeError as err:
                if attempt == 1:
                    raise DeviceError(f"cannot align the transcript to the audio: {err}") from err
        out = []
        for word in alignment or []:
            for ph in word:
                out.append(Phone(str(ph.name), ph.start * FRAME_S, (ph.start + ph.duration) * FRAME_S, 1.0))
        return out


class StreamingPhones:
    """Live phone recognition: ``feed(samples, voice)`` then ``phones()``.

    Times are seconds of audio since the first block fed.  The utterance ends (and its
    final segmentation replaces the partial one) after ``pause_s`` without voice or at
    ``max_utt_s``; phones older than ``keep_s`` are forgotten.  The partial hypothesis is
    refreshed every ``refresh_s`` of audio."""

    def __init__(self, rate: int, decoder: Any = None, pause_s: float = 0.4, max_utt_s: float = 15.0,
                 keep_s: float = 4.0, refresh_s: float = 0.02) -> None:
        self.decoder = decoder if decoder is not None else load_decoder("allphone")
        self.resampler = Resampler(int(rate))
        self.pause_s, self.max_utt_s, self.keep_s, self.refresh_s = pause_s, max_utt_s, keep_s, refresh_s
        self._done: list[Phone] = []          # phones of finished utterances
        self._partial: list[Phone] = []
        self._in_utt = False
        self._utt_start = 0.0                 # s of 16 kHz audio
        self._fed16 = 0                       # 16 kHz samples given to the decoder
        self._quiet = 0.0
        self._since_refresh = 0.0
        self.version = 0                      # changes whenever phones() does

    @property
    def position(self) -> float:
        """Seconds of audio the decoder has consumed (lags the input by the resampler's pad)."""
        return self._fed16 / MODEL_RATE

    def feed(self, samples: np.ndarray, voice: bool = True) -> None:
        pcm = self.resampler.feed(samples)
        if pcm.size == 0:
            return
        dur = pcm.size / MODEL_RATE
        self._quiet = 0.0 if voice else self._quiet + dur
        if not self._in_utt:
            if not voice:
                self._fed16 += pcm.size
                return
            self.decoder.start_utt()
            self._in_utt, self._utt_start, self._since_refresh = True, self.position, 0.0
        self.decoder.process_raw(pcm.tobytes())
        self._fed16 += pcm.size
        self._since_refresh += dur
        if self._quiet >= self.pause_s or self.position - self._utt_start >= self.max_utt_s:
            self.decoder.end_utt()
            self._in_utt = False
            self._done.extend(_phones_of(self.decoder.seg(), self._utt_start))
            self._partial = []
            horizon = self.position - self.keep_s
            self._done = [p for p in self._done if p.end >= horizon]
            self.version += 1
        elif self._since_refresh >= self.refresh_s:
            self._since_refresh = 0.0
            self._partial = _phones_of(self.decoder.seg(), self._utt_start, self.position - self.keep_s)
            self.version += 1

    def phones(self, since: float | None = None) -> list[Phone]:
        """Finished phones plus the current utterance's partial ones (those ending at or
        after ``since`` s, when given)."""
        out = self._done + self._partial
        return out if since is None else [p for p in out if p.end >= since]


# ---------------------------------------------------------------------------------------
# espeak-ng pronunciations for words outside the dictionary
# ---------------------------------------------------------------------------------------
_ESPEAK_ARPA: dict[str, str] = {
    "aI@": "AY ER", "aU@": "AW ER", "aI": "AY", "aU": "AW", "eI": "EY", "OI": "OY", "oU": "OW",
    "e@": "EH R", "i@": "IH R", "U@": "UH R", "o@": "AO R", "O@": "AO R", "A@": "AA R",
    "A:": "AA", "O:": "AO", "i:": "IY", "u:": "UW", "3:": "ER", "@L": "AH L", "a#": "AH",
    "I#": "IH", "I2": "IH", "@2": "AH", "@5": "UH", "tS": "CH", "dZ": "JH",
    "a": "AE", "A": "AA", "0": "AA", "O": "AO", "V": "AH", "@": "AH", "3": "ER", "I": "IH",
    "i": "IY", "E": "EH", "e": "EH", "U": "UH", "u": "UW", "o": "OW",
    "p": "P", "b": "B", "t": "T", "d": "D", "k": "K", "g": "G", "f": "F", "v": "V", "T": "TH",
    "D": "DH", "s": "S", "z": "Z", "S": "SH", "Z": "ZH", "h": "HH", "m": "M", "n": "N", "N": "NG",
    "l": "L", "r": "R", "w": "W", "j": "Y",
}
_KEYS = sorted(_ESPEAK_ARPA, key=len, reverse=True)


def espeak_phones(word: str) -> list[str]:
    """ARPAbet phones for ``word`` from espeak-ng's phoneme mnemonics (``espeak-ng -q -x``);
    empty when espeak-ng is not installed."""
    exe = shutil.which("espeak-ng")
    if exe is None:
        return []
    try:
        r = subprocess.run([exe, "-q", "-x", "-v", "en-us", word], check=False, capture_output=True, text=True,
                           timeout=10)
    except (OSError, subprocess.SubprocessError):
        return []
    out: list[str] = []
    for tok in r.stdout.replace("'", "").replace(",", "").split():
        i = 0
        while i < len(tok):
            key = next((k for k in _KEYS if tok.startswith(k, i)), None)
            if key is None:
                i += 1
                continue
            out.extend(_ESPEAK_ARPA[key].split())
            i += len(key)
    return out


_DICT: dict[str, list[str]] | None = None


def _cmudict() -> dict[str, list[str]]:
    """The CMU dictionary the pocketsphinx wheel ships, read once (word -> phones; the
    first pronunciation)."""
    global _DICT
    if _DICT is None:
        path = os.path.join(_ps().get_model_path(), "en-us", "cmudict-en-us.dict")
        out: dict[str, list[str]] = {}
        try:
            with open(path, encoding="utf-8", errors="replace") as f:
                for line in f:
                    parts = line.split()
                    if len(parts) >= 2 and "(" not in parts[0]:
                        out.setdefault(parts[0], parts[1:])
        except OSError as err:
            raise DeviceError(f"cannot read the pronunciation dictionary {path!r}: {err}") from err
        _DICT = out
    return _DICT


def text_phones(text: str, missing: list[str] | None = None) -> list[str]:
    """ARPAbet phones of ``text`` (the CMU dictionary, espeak-ng for words it lacks; a
    word neither knows is left out and appended to ``missing``)."""
    d = _cmudict()
    out: list[str] = []
    for w in _WORD.findall(text.lower()):
        pron = d.get(w) or espeak_phones(w)
        if not pron and missing is not None:
            missing.append(w)
        out.extend(pron)
    return out
