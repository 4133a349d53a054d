"""The ``webcam`` source: a face in front of a camera (or in a video) drives the character.

Consumes frames from one input (:mod:`faced.devices.camera`: a V4L2 camera, or a video
file, image folder or network stream given as ``video``), tracks the face
(:mod:`faced.devices.trackers`: ``dlib`` by default, ``mediapipe``, ``replay``) and runs
the retargeting pipeline (:class:`faced.retarget.pipeline.Retargeter`: action units,
ARKit weights, head pose, gaze).  Emits one sample per processed frame over the
pipeline's ARKit channels, the head angles and (when known) the gaze angles, with the
pipeline's confidence: a lost face fades to 0 so the fusion hands the face back to the
layers below (rig, idle).  ``extra`` carries the AU values, ``face``, ``calibrated``,
the frame index and ``capture_mono`` (the frame's ``time.monotonic()`` at capture, for
latency measurements).

Threads: the capture thread (:class:`LatestFrameGrabber`, newest frame only) and one
processing thread (track -> retarget -> push).  A missing camera is not an error: the
source reports ``waiting`` ("no camera found ...; retrying") and attaches when one
appears; the daemon keeps publishing meanwhile.

Start-up: in its own process (``isolate = true``, the default) the source starts at
once, reports ``waiting`` / ``loading the face model`` while the processing thread
loads the tracker's model (dlib: ~1-1.6 s, holding that process's GIL), then opens the
camera; the daemon publishes its other layers meanwhile.  In the daemon's process
(``isolate = false``) the same happens when the tracker's load holds the GIL only briefly
(``Tracker.prepare_background_load``: dlib with the compiled fit's C library); otherwise
the model loads in ``start``, before the tick loop runs, since a load on a thread would
hold the daemon's GIL and stall its ticks.

Commands: ``calibrate`` (re-capture the neutral face from the next frames), ``state``
(the health map), ``reset`` (forget the tracked face).
"""

from __future__ import annotations

import collections
import importlib
import importlib.util
import logging
import os
import threading
import time
from typing import Any

import numpy as np

from faced import channels
from faced.core.frame import Sample
from faced.devices.camera import FrameInput, FrameInputError, LatestFrameGrabber, first_camera, open_input
from faced.devices.trackers.base import Tracker, TrackerError, tracker_class
from faced.devices.trackers.base import median_p99 as exact_median_p99
from faced.devices.trackers.replay import JsonlWriter
from faced.errors import ControlError, FacedError
from faced.sources._webcam_options import WebcamOptions
from faced.sources._webcam_sees import Sees, neutral_view
from faced.sources.base import Source

log = logging.getLogger("faced.webcam")

_HEAD_IDX = [channels.INDEX[n] for n in channels.HEAD_NAMES]
_GAZE_IDX = [channels.INDEX[n] for n in channels.GAZE_NAMES]

#: the status message while an isolated source loads its tracker's model
LOADING = "loading the face model"


def mouth_visible(face: bool, implausible: tuple[str, ...] = ()) -> float:
    """1 when the tracker measured the face and the retargeter found its mouth plausible;
    0 without a face or while the mouth region is implausible (a hand over it, crossed
    lips: ``RetargetResult.implausible`` names the regions the retargeter holds).  The
    audio-visual fusion (:mod:`faced.core.avfusion`) lets speech take the mouth then."""
    return 1.0 if face and "mouth" not in implausible else 0.0


def median_p99(xs: list[float]) -> dict[str, float]:
    """``{"median", "p99"}`` of ``xs`` (non-empty), numpy's values rounded to 3 decimals,
    from one sort (:func:`faced.devices.trackers.base.median_p99`): health is computed
    every 0.25 s on the tracking process's GIL, and numpy's median + percentile on two
    windows took ~0.35 ms of it."""
    med, p99 = exact_median_p99(xs)
    return {"median": round(med, 3), "p99": round(p99, 3)}


class WebcamSource(Source):
    """Camera/video -> tracker -> Retargeter -> samples (see the module docstring)."""

    kind = "webcam"
    Options = WebcamOptions
    LAYER_DEFAULTS = {"priority": 20, "mask": ["all"], "fade_ms": 300.0, "stale_ms": 500.0, "isolate": True}
    ISOLATABLE = True

    def __init__(self, name: str, options: WebcamOptions | None = None, context: Any = None) -> None:
        super().__init__(name, options, context)
        self._grabber: LatestFrameGrabber | None = None
        self._worker: threading.Thread | None = None
        self._stop = threading.Event()
        self._reported = threading.Event()    # health() was called (the state went out)
        self._reset_due = threading.Event()   # the reset command, done by the tracking thread
        self._load_later = False
        self._tracker: Tracker | None = None
        self._retargeter: Any = None
        self._camera_state = ("stopped", "")
        self._faces: collections.deque[bool] = collections.deque(maxlen=300)
        self._proc_ms: collections.deque[float] = collections.deque(maxlen=300)
        self._latency_ms: collections.deque[float] = collections.deque(maxlen=300)
        self._proc_fps = 0.0
        self._last_note = ""
        self._writer: JsonlWriter | None = None
        self._seen: tuple[bool | None, int, str] = (None, 0, "")    # the last frame: face, faces, note
        self._sees = Sees()
        self._neutral_from = ""        # "saved" (loaded at start) or "calibrate" (asked since): the status

    # ---- lifecycle ----------------------------------------------------------------------
    def _open(self) -> None:
        """Build the pipeline.  The tracker is loaded when there is something to track (a
        video, or a camera present at start); a camera plugged in later loads it on its
        first frame.  In the daemon's process the load happens here, before the tick loop
        runs (the imports and the dlib model load hold the GIL, ~0.5 s and ~1-1.6 s, and
        would stall the ticks if done on a thread); in an isolated source's own process
        the processing thread loads it while the source reports ``loading the face
        model`` (module docstring).  The processing thread starts the capture thread
        once the model is there."""
        o: WebcamOptions = self.options
        self._stop.clear()
        self._reported.clear()
        self._replay_only = o.tracker == "replay" and not o.video
        self._load_later = False
        self._build_ok = self._build()
        if not self._build_ok:
            return
        if not self._replay_only:
            self._grabber = LatestFrameGrabber(
                self._make_input, loop=o.loop, realtime=o.realtime, speed=o.speed,
                retry_min_s=o.retry_min_s, retry_max_s=o.retry_max_s,
                on_state=self._on_camera_state, name=f"{self.name}-capture",
                drop=not (o.every_frame and o.video and "://" not in o.video))   # never for streams
        if self._load_later:
            self._set_state("waiting", LOADING)
        else:
            self._set_state("waiting", "opening the camera" if not o.video else f"opening {o.video}")
        self._worker = threading.Thread(target=self._run, name=f"{self.name}-track", daemon=True)
        self._worker.start()

    def _close(self) -> None:
        self._stop.set()
        if self._grabber is not None:
            self._grabber.stop()         # a grabber stopped before it started never starts
        if self._worker is not None:
            self._worker.join(10.0)
            self._worker = None
        self._grabber = None
        if self._tracker is not None:
            self._tracker.close()
            self._tracker = None
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def _make_input(self) -> FrameInput:
        o: WebcamOptions = self.options
        if o.video:
            return open_input(o.video, fps=o.folder_fps, timeout_s=o.stream_timeout_s)
        device: int | str = str(o.device).strip()
        if device == "auto":
            found = first_camera()
            if found is None:
                raise FrameInputError("no camera found (no V4L2 capture device under /dev/video*)")
            device = found
        return open_input(device, width=o.width, height=o.height, fps=o.fps, mjpg=o.mjpg)

    def _on_camera_state(self, state: str, message: str) -> None:
        self._camera_state = (state, message)
        if state == "ok":
            self._set_state("ok", message)
        elif state == "waiting":
            self.count("camera_retries")
            self._set_state("waiting", message)
        elif state == "ended":
            self._set_state("waiting", f"{message}; nothing more to play (loop = false)")

    # ---- the processing thread ---------------------------------------------------------------
    def _build(self) -> bool:
        """Build the pipeline and check the tracker can start (False: state "error")."""
        from faced.retarget.pipeline import Retargeter

        o: WebcamOptions = self.options
        try:
            self._retargeter = Retargeter(o.retarget)
            self._neutral_from = "saved" if self._retargeter.neutral.face is not None else ""
            self._preflight()
            if self._replay_only or o.video or self._camera_present():
                if not self._replay_only and (self.context.isolated or tracker_class(
                        o.tracker, "tracker").prepare_background_load(o.tracker_options())):
                    self._load_later = True      # the processing thread loads it (_load)
                else:
                    self._tracker = self._make_tracker()
            if o.record:
                self._writer = JsonlWriter(o.record, tracker=o.tracker, source=self.name)
        except (FacedError, OSError) as err:
            self.count("errors")
            self._set_state("error", f"{type(err).__name__}: {err}")
            return False
        return True

    def _camera_present(self) -> bool:
        d = str(self.options.device).strip()
        if d == "auto":
            return first_camera() is not None
        return os.path.exists(f"/dev/video{d}" if d.isdigit() else d)

    def _preflight(self) -> None:
        """Raise TrackerError now if the tracker's library or model is missing."""
        o: WebcamOptions = self.options
        cls = tracker_class(o.tracker, "tracker")
        module = importlib.import_module(cls.__module__)
        lib = {"dlib": "dlib", "mediapipe": "mediapipe"}.get(o.tracker)
        try:
            found = importlib.util.find_spec(lib) is not None if lib else True
        except (ImportError, ValueError):    # a broken or blocked installation
            found = False
        if not found:
            raise TrackerError(f"{o.tracker} tracker: the {lib} package is not installed "
                               + ("(pip install 'faced[webcam]'; in a checkout requirements/capture.txt)"
                                  if lib == "dlib" else "(an optional extra: pip install 'faced[mediapipe]'; "
                                  "in a checkout requirements/nodeps-capture.txt)"))
        find = getattr(module, "find_model", None)
        if find is not None:
            find(o.tracker_options().model)

    def _make_tracker(self) -> Tracker:
        o: WebcamOptions = self.options
        return tracker_class(o.tracker, "tracker")(o.tracker_options())

    def _load(self) -> bool:
        """On the processing thread of an isolated source: load the tracker (False: the
        source is in ``error`` or stopping).  The load holds this process's GIL for about
        a second, so it starts once the ``loading`` state has been reported (the child
        process sends its health right after ``start``; at most 2 s are waited)."""
        self._reported.wait(2.0)
        if self._stop.wait(0.05):      # lets the report leave before the GIL is held
            return False
        try:
            self._tracker = self._make_tracker()
        except FacedError as err:
            self.count("errors")
            self._set_state("error", f"{type(err).__name__}: {err}")
            return False
        o: WebcamOptions = self.options
        if not self._stop.is_set():
            self._set_state("waiting", "opening the camera" if not o.video else f"opening {o.video}")
        return not self._stop.is_set()

    def _run(self) -> None:
        if self._replay_only:
            self._run_replay()
            return
        assert self._grabber is not None
        if self._load_later and not self._load():
            return
        self._grabber.start()
        seq = 0
        last_done = None
        while not self._stop.is_set():
            seq, frame = self._grabber.wait(seq, 0.25)
            if frame is None:
                if self._grabber.state == "ended" and not self._stop.is_set():
                    self._stop.wait(0.1)
                continue
            self._process(frame.image, frame.t, frame.index)
            now = time.monotonic()
            if last_done is not None and now > last_done:
                inst = 1.0 / (now - last_done)
                self._proc_fps = inst if self._proc_fps == 0 else 0.9 * self._proc_fps + 0.1 * inst
            last_done = now

    def _run_replay(self) -> None:
        """tracker = replay without a video: play the landmark file at its own pace."""
        tracker: Any = self._tracker  # a ReplayTracker here
        records = tracker.records
        fps = tracker.track_data.fps or 30.0
        period = 1.0 / (fps * self.options.speed)
        self._set_state("ok", f"replaying {self.options.replay.path} ({len(records)} frames)")
        next_due = time.monotonic()
        played = 0
        while not self._stop.is_set():
            now = time.monotonic()
            if next_due > now and self._stop.wait(next_due - now):
                break
            next_due += period
            t = time.monotonic()
            if getattr(tracker, "ended", False):
                self._set_state("waiting", f"{self.options.replay.path} ended; nothing more to play")
                if self._stop.wait(0.25):
                    break
                continue
            self._process(None, t, played % len(records))
            played += 1

    def _process(self, image: np.ndarray | None, t: float, index: int) -> None:
        t0 = time.perf_counter()
        tracker = self._tracker
        if tracker is None:
            try:
                tracker = self._tracker = self._make_tracker()
            except FacedError as err:
                self.count("errors")
                self._set_state("error", f"{type(err).__name__}: {err}")
                self._stop.set()
                return
        if self._reset_due.is_set():
            self._reset_due.clear()
            tracker.reset()
            self.count("resets")
        try:
            lm = tracker.track(image, t)
        except TrackerError as err:
            self.count("bad_frames")
            self._note(f"tracker: {err}")
            lm = None
        except Exception as err:  # noqa: BLE001 - a library failure on one frame must not end the thread
            self.count("tracker_errors")
            self._note(f"tracker {self.options.tracker} failed on frame {index}: {type(err).__name__}: {err}")
            tracker.reset()
            lm = None
        if self._writer is not None:
            self._writer.write(t, lm, index)
        try:
            res = self._retargeter.update(lm, t, frame=image)
        except Exception as err:  # noqa: BLE001 - counted and logged once per message; the thread goes on
            self.count("errors")
            self._note(f"retarget: {type(err).__name__}: {err}")
            return
        self._faces.append(res.face)
        if lm is None:
            self.count("no_face")
        faces_seen = lm.extra.get("faces", 1) if lm is not None else 0
        if faces_seen and faces_seen > 1:
            self.count("several_faces_frames")
        self._seen = (bool(res.face), int(faces_seen or 0), res.note)
        self._push(self._sample(res, t, index))
        done = time.perf_counter()
        self._proc_ms.append((done - t0) * 1000.0)
        self._latency_ms.append((time.monotonic() - t) * 1000.0)

    def _sample(self, res: Any, t: float, index: int) -> Sample:
        values = np.zeros(channels.N_CHANNELS)
        mask = np.zeros(channels.N_CHANNELS, dtype=bool)
        arkit = getattr(res, "arkit", None)
        if arkit is not None:                   # the weights as an ARKit-ordered array, NaN = not driven
            driven = mask[:channels.N_ARKIT]
            np.isfinite(arkit, out=driven)
            w = values[:channels.N_ARKIT]
            np.copyto(w, arkit, where=driven)
            np.clip(w, 0.0, 1.0, out=w)
        else:
            for name, v in res.weights.items():
                i = channels.INDEX.get(name)
                if i is not None:
                    values[i] = min(max(float(v), 0.0), 1.0)
                    mask[i] = True
        values[_HEAD_IDX] = np.clip(res.head, -180.0, 180.0)
        mask[_HEAD_IDX] = True
        if res.gaze is not None:
            g = [*res.gaze["left"], *res.gaze["right"]]
            values[_GAZE_IDX] = np.clip(g, -90.0, 90.0)
            mask[_GAZE_IDX] = True
        extra = {"face": bool(res.face), "calibrated": bool(res.calibrated), "frame": int(index),
                 "capture_mono": float(t), "aus": {k: round(float(v), 4) for k, v in res.aus.items()},
                 "mouth_visible": mouth_visible(res.face, res.implausible)}
        if res.note:
            extra["note"] = res.note
        return Sample(values, mask, t, float(min(max(res.confidence, 0.0), 1.0)), extra)

    def _note(self, message: str) -> None:
        if message != self._last_note:
            self._last_note = message
            log.warning("source %s: %s", self.name, message)

    # ---- control and status ---------------------------------------------------------------------
    COMMANDS = {"calibrate": "re-capture the neutral face", "state": "the webcam source's health",
                "reset": "restart face detection"}

    def _command(self, name: str, args: dict[str, Any]) -> Any:
        if name in self.COMMANDS and set(args) - {"args", "name"}:   # none takes a field: a typo is an error
            raise ControlError(f"webcam.{name}: unknown field(s) {sorted(set(args) - {'args', 'name'})}; "
                               "allowed: none")
        if name == "calibrate":
            if self._retargeter is None:
                raise ControlError(f"source {self.name!r}: the face pipeline is not running "
                                   f"({self.health()['message']})")
            self._retargeter.calibrate()
            self._neutral_from = "calibrate"
            return {"calibrating": True, "frames": self.options.retarget.neutral.frames}
        if name == "state":
            return self.health()
        if name == "reset":        # the tracker is not thread-safe: its own thread resets it, next frame
            self._reset_due.set()
            return {"reset": True}
        raise ControlError(f"source {self.name!r} (webcam) has no command {name!r}; "
                           "known: calibrate, state, reset")

    def _health(self) -> dict[str, Any]:
        self._reported.set()
        faces = list(self._faces)
        proc_ms, latency_ms = list(self._proc_ms), list(self._latency_ms)
        out: dict[str, Any] = {
            "camera": {"state": self._camera_state[0], "message": self._camera_state[1]},
            "tracker": self.options.tracker,
            "face_ratio": (sum(faces) / len(faces)) if faces else 0.0,
            "fps": round(self._proc_fps, 2),
        }
        g = self._grabber
        if g is not None:
            s = g.stats
            out["camera"].update(fps=round(s.fps, 2), frames=s.frames, dropped=s.dropped,
                                 errors=s.errors, reconnects=s.reconnects, loops=s.loops,
                                 input=g.input_info.get("input", ""), **s.extra)
        if self._tracker is not None:
            out["tracking"] = self._tracker.stats.summary()
        if proc_ms and latency_ms:
            out["process_ms"] = median_p99(proc_ms)
            out["capture_to_sample_ms"] = median_p99(latency_ms)
        if self._retargeter is not None:
            out["calibrated"] = bool(self._retargeter.calibrated)
            out["retarget"] = self._retargeter.counters
            out["sees"] = self._sees.report(*self._seen, out["retarget"])
            out["neutral"] = neutral_view(self._retargeter, self._neutral_from)
        return out


SOURCE = WebcamSource


__all__ = ["WebcamOptions", "WebcamSource", "SOURCE", "median_p99", "mouth_visible"]
