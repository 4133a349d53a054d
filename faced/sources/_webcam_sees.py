"""What the webcam source sees, said in its status (``status.sources.webcam.sees``).

Consumes the last processed frame's view (a face or not, how many faces the tracker saw,
the retargeter's note) and the retargeter's counters; emits ``{"text", "face", "faces",
"note", "recent"}``: ``recent`` holds the bad-input causes counted since the previous
report (about 0.25 s: the status's rate), ``text`` one line for a person, e.g. ``"no face
(dark frames)"``, ``"2 faces, following one"``, ``"a face (at the frame's edge)"``.
Pure module (stdlib).
"""

from __future__ import annotations

from typing import Any

__all__ = ["CAUSES", "Sees", "neutral_view"]

#: retargeter counters that name a cause of bad input, and how the text says each
CAUSES: dict[str, str] = {
    "no_face": "", "dark_frames": "dark frames", "frozen_frames": "frozen frames: the same points again",
    "frozen_stale": "frozen longer than robust.freeze_ms: fading to rest",
    "face_cut": "cut by the frame's edge", "face_at_edge": "at the frame's edge",
    "low_confidence": "low tracker confidence", "several_faces": "",
    "nonfinite": "bad landmarks", "bad_shape": "bad landmarks", "degenerate": "bad landmarks",
}


class Sees:
    """Keeps the counters of the previous report; :meth:`report` builds the next one."""

    def __init__(self) -> None:
        self._last: dict[str, int] = {}

    def report(self, face: bool | None, faces: int, note: str, counters: dict[str, int]) -> dict[str, Any]:
        """``face`` None: no frame processed yet."""
        recent = {k: v - self._last.get(k, 0) for k, v in counters.items()
                  if (k in CAUSES or k.startswith("implausible_")) and v > self._last.get(k, 0)}
        self._last = dict(counters)
        if face is None:
            return {"text": "nothing yet (no frame processed)", "face": False, "faces": 0, "note": "", "recent": {}}
        if face:          # the followed face is one (dlib's count is its last detection's: 0 after a
            faces = max(faces, 1)    # check that failed while the fit still holds the face)
        why = [CAUSES.get(k) or (f"{k[len('implausible_'):]} implausible, held" if k.startswith("implausible_")
                                 else "") for k in recent]
        why = list(dict.fromkeys(w for w in why if w))
        if not face and faces:          # the tracker found one, the retargeter could not use it
            text = "a face, not usable" if faces == 1 else f"{faces} faces, the one followed not usable"
        elif faces > 1:
            text = f"{faces} faces, following one"
        else:
            text = "a face" if face else "no face"
        if why:
            text += f" ({'; '.join(why)})"
        return {"text": text, "face": bool(face), "faces": int(faces), "note": note, "recent": recent}


def neutral_view(retargeter: Any, origin: str) -> dict[str, Any]:
    """Where the rest face comes from, for ``status.sources.webcam.neutral``: ``text`` (one
    line), ``mode``, ``file`` (the neutral file read at start and written after a capture)
    and ``load_error``.  ``origin``: "saved" (the file was loaded at start), "calibrate" (a
    capture was asked for since), or "" (neither)."""
    n = retargeter.neutral
    mode = n.options.mode
    if n.capturing:
        got, need = n.progress
        text = f"capturing ({got} of {need} face frames)"
    elif n.face is not None:
        text = {"saved": "the saved neutral (loaded at start)", "calibrate": "captured by calibrate"}.get(
            origin, f"captured ({mode} mode)")
    else:
        text = "estimated from the face's own rest (adaptive)" if mode == "adaptive" else f"none yet ({mode} mode)"
    return {"text": text, "mode": mode, "file": str(n.path()), "load_error": retargeter.load_error}
