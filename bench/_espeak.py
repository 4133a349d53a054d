"""Speech with known phoneme timing: libespeak-ng through ctypes (REFERENCES.md 14).

``synthesise(text, voice, wpm)`` -> (samples float32 mono, rate, phonemes) where each
phoneme is ``(mnemonic, start_s, end_s)`` from espeak-ng's own phoneme events (its
``audio_position``; a phoneme ends where the next event starts).  ``CLASSES`` groups the
mnemonics the accuracy measures use.  Needs the Debian package libespeak-ng1.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import threading

import numpy as np

__all__ = ["CLASSES", "phoneme_class", "synthesise"]

#: Mnemonic groups (REFERENCES.md 14): which phonemes each measure compares.
CLASSES: dict[str, frozenset[str]] = {
    "bilabial": frozenset({"p", "b", "m"}),
    "open": frozenset({"A:", "a", "aI", "aU", "V"}),
    "rounded": frozenset({"u:", "U", "o@", "oU", "O:", "w"}),
    "spread": frozenset({"i:", "I", "eI", "E"}),
    # consonants whose lips stay apart (the closure measure's specificity)
    "consonant": frozenset({"t", "d", "k", "g", "n", "N", "l", "s", "z", "S", "Z", "T", "D", "f", "v", "tS",
                            "dZ", "r", "h"}),
}

_SYNCHRONOUS = 2
_PHONEME_EVENTS = 1
_EV_END, _EV_PHONEME, _EV_MSG_TERMINATED = 0, 7, 6
_RATE_PARAM = 1
_lock = threading.Lock()
_lib: ctypes.CDLL | None = None
_rate = 0


class _Id(ctypes.Union):
    _fields_ = [("number", ctypes.c_int), ("name", ctypes.c_char_p), ("string", ctypes.c_char * 8)]


class _Event(ctypes.Structure):
    _fields_ = [("type", ctypes.c_int), ("unique_identifier", ctypes.c_uint),
                ("text_position", ctypes.c_int), ("length", ctypes.c_int),
                ("audio_position", ctypes.c_int), ("sample", ctypes.c_int),
                ("user_data", ctypes.c_void_p), ("id", _Id)]


_CALLBACK = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(ctypes.c_short), ctypes.c_int,
                             ctypes.POINTER(_Event))


def _load() -> ctypes.CDLL:
    global _lib, _rate
    if _lib is None:
        name = ctypes.util.find_library("espeak-ng") or "libespeak-ng.so.1"
        lib = ctypes.CDLL(name)
        lib.espeak_Initialize.restype = ctypes.c_int
        lib.espeak_Initialize.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_char_p, ctypes.c_int]
        lib.espeak_SetVoiceByName.argtypes = [ctypes.c_char_p]
        lib.espeak_SetParameter.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int]
        lib.espeak_Synth.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_uint, ctypes.c_int,
                                     ctypes.c_uint, ctypes.c_uint, ctypes.c_void_p, ctypes.c_void_p]
        lib.espeak_SetSynthCallback.argtypes = [_CALLBACK]
        _rate = lib.espeak_Initialize(_SYNCHRONOUS, 0, None, _PHONEME_EVENTS)
        if _rate <= 0:
            raise RuntimeError(f"espeak_Initialize failed ({_rate})")
        _lib = lib
    return _lib


def synthesise(text: str, voice: str = "en-us", wpm: int = 175
               ) -> tuple[np.ndarray, int, list[tuple[str, float, float]]]:
    """Speak ``text``; return (samples in [-1, 1], rate, [(mnemonic, start s, end s)])."""
    with _lock:
        lib = _load()
        chunks: list[np.ndarray] = []
        events: list[tuple[str, float]] = []

        def cb(wav, n, ev):
            if n > 0 and wav:
                chunks.append(np.ctypeslib.as_array(wav, shape=(n,)).copy())
            i = 0
            while ev[i].type != _EV_END:
                e = ev[i]
                if e.type == _EV_PHONEME:
                    events.append((e.id.string.decode("ascii", "replace"), e.audio_position / 1000.0))
                i += 1
            return 0

        keep = _CALLBACK(cb)
        lib.espeak_SetSynthCallback(keep)
        if lib.espeak_SetVoiceByName(voice.encode()) != 0:
            raise RuntimeError(f"espeak-ng voice {voice!r} not found")
        lib.espeak_SetParameter(_RATE_PARAM, int(wpm), 0)
        data = text.encode() + b"\0"
        lib.espeak_Synth(data, len(data), 0, 1, 0, 0, None, None)
        lib.espeak_Synchronize()
        samples = (np.concatenate(chunks).astype(np.float32) / 32768.0) if chunks else np.zeros(0, np.float32)
    total = samples.size / _rate
    phonemes = []
    for i, (name, start) in enumerate(events):
        end = events[i + 1][1] if i + 1 < len(events) else total
        if end > start:
            phonemes.append((name, start, min(end, total)))
    return samples, _rate, phonemes


def phoneme_class(mnemonic: str) -> str | None:
    """The class of an espeak-ng mnemonic (stress marks ignored), or None."""
    m = mnemonic.strip().lstrip("',")
    for name, members in CLASSES.items():
        if m in members:
            return name
    return None
