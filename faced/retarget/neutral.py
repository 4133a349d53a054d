"""The neutral face: captured from the first face frames, re-captured on command, kept
as a running median, saved per user.

Consumes normalised shapes (68, 2) (already frontalised when rotation compensation is
on, see :mod:`faced.retarget.pose`), one per face frame, with the head angles and
gaze offsets of that frame; emits a :class:`faced.retarget.action_units.NeutralFace`
once one is known.

* ``first`` mode (the Intel/paper method): the mean of the first ``frames`` face frames;
  :meth:`NeutralTracker.recapture` starts a new capture.
* ``adaptive`` mode: nothing is captured until :meth:`NeutralTracker.recapture` (the
  pipeline estimates the rest face itself, see :mod:`faced.retarget.baseline`); a
  requested capture then works as in ``first`` mode and wins.
* ``auto`` mode: the per-coordinate median of the shapes kept over the last
  ``auto_window_s`` seconds (one in ``auto_every`` frames), refreshed every
  ``auto_every`` frames; usable from the first ``frames`` kept shapes on.

Every shape is first put in the canonical frame and then aligned to the first shape of
the capture, so head motion during the capture does not blur the mean.  A capture whose
mean is degenerate (closed eyes: a FAPU near zero) is rejected and restarted; the
reason is kept in ``last_error`` and counted.

Files are JSON: ``{"version": 1, "frontal": bool, "shape": [[x, y] * 68], "pose":
[yaw, pitch, roll], "gaze": [[h, v], [h, v]], "frames": n, "created": unix time}``.
The default path is ``$XDG_STATE_HOME/faced/neutral-<user>.json``
(``~/.local/state/faced`` when XDG_STATE_HOME is unset).
"""

from __future__ import annotations

import getpass
import json
import os
import time
from collections import deque
from pathlib import Path

from typing import Any

import numpy as np

from faced.errors import SourceError
from faced.retarget.action_units import NeutralFace, align_to, canonical
from faced.retarget.options import NeutralOptions

__all__ = ["FILE_VERSION", "default_path", "NeutralTracker"]

FILE_VERSION = 1


def default_path(user: str = "") -> Path:
    """``$XDG_STATE_HOME/faced/neutral-<user>.json``."""
    base = os.environ.get("XDG_STATE_HOME") or os.path.join(os.path.expanduser("~"), ".local", "state")
    if not user:
        try:
            user = getpass.getuser()
        except Exception:  # noqa: BLE001 - no login name in some containers
            user = "default"
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in user) or "default"
    return Path(base) / "faced" / f"neutral-{safe}.json"


class NeutralTracker:
    """Collects neutral shapes and owns the current :class:`NeutralFace`.

    ``add(shape, pose, gaze, t)`` feeds one face frame; it returns True when the neutral
    changed on this frame.  ``face`` is the current NeutralFace or None; ``pose`` and
    ``gaze`` hold the neutral capture's mean head angles and iris offsets.
    """

    def __init__(self, options: NeutralOptions, frontal: bool) -> None:
        self.options = options
        self.frontal = frontal
        self.face: NeutralFace | None = None
        self.pose = np.zeros(3)
        self.gaze = np.zeros((2, 2))
        self.last_error = ""
        self.rejected = 0
        self._ref: np.ndarray | None = None
        self._shapes: list[np.ndarray] = []
        self._poses: list[np.ndarray] = []
        self._gazes: list[np.ndarray] = []
        self._capturing = options.mode != "adaptive"     # adaptive: only on calibrate()
        self._auto: deque[tuple[float, np.ndarray, np.ndarray, np.ndarray]] = deque()
        self._seen = 0

    # ---- state --------------------------------------------------------------------------
    @property
    def capturing(self) -> bool:
        return self._capturing

    @property
    def progress(self) -> tuple[int, int]:
        """(frames collected, frames needed) of the running capture."""
        if self.options.mode == "auto":
            return (min(len(self._auto), self.options.frames), self.options.frames)
        return (len(self._shapes), self.options.frames)

    def recapture(self) -> None:
        """Start a new capture (``first`` mode); ``auto`` mode restarts its window.
        The old neutral stays in use until the new one is complete."""
        self._shapes.clear()
        self._poses.clear()
        self._gazes.clear()
        self._auto.clear()
        self._ref = None
        self._capturing = True

    # ---- feeding ------------------------------------------------------------------------
    def _normalise(self, shape: np.ndarray) -> np.ndarray:
        c = canonical(shape)
        if self._ref is None:
            self._ref = c
            return c
        return align_to(c, self._ref)

    def add(self, shape: np.ndarray, pose: Any, gaze: Any, t: float) -> bool:
        """One frame: its shape, head pose (yaw, pitch, roll) and gaze offsets (or None)."""
        if self.options.mode == "auto":
            return self._add_auto(shape, pose, gaze, t)
        if not self._capturing:
            return False
        try:
            self._shapes.append(self._normalise(shape))
        except SourceError as err:
            self.last_error = str(err)
            return False
        self._poses.append(np.asarray(pose, dtype=float))
        self._gazes.append(np.zeros((2, 2)) if gaze is None else np.asarray(gaze, dtype=float))
        if len(self._shapes) < self.options.frames:
            return False
        shapes, poses, gazes = list(self._shapes), list(self._poses), list(self._gazes)
        self.recapture()
        ok = self._set(np.mean(shapes, axis=0), np.mean(poses, axis=0), np.mean(gazes, axis=0))
        self._capturing = not ok
        return ok

    def _add_auto(self, shape: np.ndarray, pose: np.ndarray, gaze: np.ndarray | None, t: float) -> bool:
        self._seen += 1
        if self.face is not None and self._seen % self.options.auto_every:
            return False                      # until the first neutral, every frame counts
        try:
            s = self._normalise(shape)
        except SourceError as err:
            self.last_error = str(err)
            return False
        g = np.zeros((2, 2)) if gaze is None else np.asarray(gaze, dtype=float)
        self._auto.append((t, s, np.asarray(pose, dtype=float), g))
        while self._auto[0][0] < t - self.options.auto_window_s:
            self._auto.popleft()
        if len(self._auto) < self.options.frames and self.face is None:
            return False
        shapes = np.array([a[1] for a in self._auto])
        poses = np.array([a[2] for a in self._auto])
        gazes = np.array([a[3] for a in self._auto])
        ok = self._set(np.median(shapes, axis=0), np.median(poses, axis=0), np.median(gazes, axis=0))
        self._capturing = self.face is None
        return ok

    def _set(self, shape: np.ndarray, pose: np.ndarray, gaze: np.ndarray) -> bool:
        try:
            face = NeutralFace.from_shape(shape)
        except SourceError as err:
            self.last_error = str(err)
            self.rejected += 1
            return False
        self.face, self.pose, self.gaze = face, pose, gaze
        self.last_error = ""
        return True

    def set_shape(self, shape: np.ndarray, pose=(0.0, 0.0, 0.0), gaze=None) -> None:
        """Use a given neutral shape (raises SourceError when degenerate)."""
        face = NeutralFace.from_shape(shape)
        self.face = face
        self.pose = np.asarray(pose, dtype=float)
        self.gaze = np.zeros((2, 2)) if gaze is None else np.asarray(gaze, dtype=float)
        self._capturing = False

    # ---- files --------------------------------------------------------------------------
    def path(self) -> Path:
        return Path(self.options.path) if self.options.path else default_path(self.options.user)

    def save(self, path: str | os.PathLike | None = None) -> Path:
        if self.face is None:
            raise SourceError("no neutral face to save yet (calibration not complete)")
        p = Path(path) if path else self.path()
        data = {
            "version": FILE_VERSION, "frontal": self.frontal,
            "shape": np.round(self.face.shape, 4).tolist(),
            "pose": [round(float(v), 4) for v in self.pose],
            "gaze": np.round(self.gaze, 5).tolist(),
            "frames": self.options.frames, "created": time.time(),
        }
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
            tmp = p.with_name(p.name + ".tmp")
            tmp.write_text(json.dumps(data), encoding="utf-8")
            os.replace(tmp, p)
        except OSError as err:
            raise SourceError(f"cannot save the neutral face to {p}: {err}") from err
        return p

    def load(self, path: str | os.PathLike | None = None) -> bool:
        """Load a saved neutral; False when the file does not exist.  A file that is
        corrupt, degenerate or was captured with the other ``frontal`` setting raises
        SourceError."""
        p = Path(path) if path else self.path()
        try:
            text = p.read_text(encoding="utf-8")
        except FileNotFoundError:
            return False
        except OSError as err:
            raise SourceError(f"cannot read the neutral face {p}: {err}") from err
        try:
            data = json.loads(text)
            version = data["version"]
            shape = np.array(data["shape"], dtype=float)
            pose = np.array(data.get("pose", [0, 0, 0]), dtype=float).reshape(3)
            gaze = np.array(data.get("gaze", [[0, 0], [0, 0]]), dtype=float).reshape(2, 2)
            frontal = bool(data.get("frontal", False))
        except (ValueError, KeyError, TypeError) as err:
            raise SourceError(f"neutral file {p} is not a faced neutral face ({err})") from err
        if version != FILE_VERSION:
            raise SourceError(f"neutral file {p}: version {version!r}; supported: {FILE_VERSION}")
        if frontal != self.frontal:
            raise SourceError(f"neutral file {p} was captured with compensate_rotation={frontal}; "
                              f"the pipeline runs with {self.frontal}: calibrate again")
        self.set_shape(shape, pose, gaze)
        return True
