"""A known text's phones aligned to a recognised phone stream (pure code, hand-made
phones; the live path with real speech is in tests/sources/test_lipsync_live.py)."""

from __future__ import annotations

from faced.core.lipsync_text import TextAligner
from faced.core.lipsync_track import Phone


def heard(*items):
    return [Phone(p, a, b) for p, a, b in items]


def test_the_text_names_the_phones_the_recogniser_misheard():
    # "Bob map": B AA B  M AE P; the recogniser hears the b's as silence, m as a vowel
    h = heard(("SIL", 0.0, 0.3), ("K", 0.3, 0.36), ("AA", 0.36, 0.5), ("SIL", 0.5, 0.56), ("UW", 0.6, 0.68),
              ("AE", 0.68, 0.85), ("T", 0.85, 0.9), ("SIL", 0.9, 2.0))
    al = TextAligner(["B", "AA", "B", "M", "AE", "P"])
    out = al.update(h)
    names = [p.phone for p in out if p.phone != "SIL"]
    assert names == ["B", "AA", "B", "M", "AE", "P"]
    b1 = next(p for p in out if p.phone == "B")
    assert (b1.start, b1.end) == (0.3, 0.36)                 # the heard K's time
    m = next(p for p in out if p.phone == "M")
    assert (m.start, m.end) == (0.6, 0.68)
    assert al.done and al.matched == 6


def test_speech_before_the_text_is_skipped_and_the_rest_waits():
    al = TextAligner(["HH", "AH", "L", "OW", "W", "ER", "L", "D"], start=1.0)
    h = heard(("S", 0.2, 0.3), ("IY", 0.3, 0.5),                  # before the text arrived
              ("SIL", 1.0, 1.4), ("HH", 1.4, 1.45), ("AH", 1.45, 1.55), ("L", 1.55, 1.6), ("OW", 1.6, 1.8))
    out = al.update(h)
    assert [p.phone for p in out if p.phone != "SIL"] == ["HH", "AH", "L", "OW"]
    assert all(p.start >= 1.0 for p in out)
    assert not al.done and al.matched == 4                   # "world" not spoken yet
    h += heard(("W", 1.8, 1.85), ("ER", 1.85, 2.0), ("L", 2.0, 2.05), ("D", 2.05, 2.1), ("SIL", 2.1, 3.0))
    out = al.update(h)
    assert [p.phone for p in out if p.phone != "SIL"] == ["HH", "AH", "L", "OW", "W", "ER", "L", "D"]
    assert al.done


def test_progressive_updates_commit_and_agree_with_one_pass():
    text = ["B", "AA", "B", "B", "AO", "T", "AH", "M", "AE", "P"]
    h = heard(("SIL", 0.0, 0.1), ("B", 0.1, 0.15), ("AA", 0.15, 0.3), ("SIL", 0.3, 0.35), ("B", 0.35, 0.4),
              ("AO", 0.4, 0.55), ("T", 0.55, 0.6), ("AH", 0.6, 0.65), ("N", 0.65, 0.72), ("AE", 0.72, 0.9),
              ("SIL", 0.9, 0.97), ("SIL", 0.97, 2.0))
    one = [p.phone for p in TextAligner(text).update(h) if p.phone != "SIL"]
    al = TextAligner(text)
    for k in range(1, len(h) + 1):
        out = al.update(h[:k])
    assert [p.phone for p in out if p.phone != "SIL"] == one
    assert one[:3] == ["B", "AA", "B"] and "M" in one and one[-1] == "P"
    assert al.cursor > 0 and al.committed                      # the settled part was committed
    starts = [p.start for p in out]
    assert starts == sorted(starts)
