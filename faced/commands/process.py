"""``faced process INPUT --out OUT.jsonl``: retarget a recording offline.

INPUT is a video file, an image folder or a landmark file (OpenFace 2.x ``.csv`` or a
faced ``.jsonl`` recording).  One JSON object per input frame is written::

    {"i": 0, "t": 0.0, "face": true, "aus": {"AU27": ..}, "weights": {..}, "head": {..}}

``--audio FILE`` runs the offline lip-sync (``faced.offline.audio``) alone (no INPUT:
its own frames at ``--rate``) or beside a video (each video frame gets the audio frame
at its time under ``"audio"``).  ``--plot FILE.png`` draws the curves.  A progress bar
goes to stderr.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any, TextIO


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("process", help="retarget a video, image folder or landmark file offline",
                       description="Run the webcam retargeting pipeline over a recording and write "
                                   "one JSON object per input frame (AUs, ARKit weights, head pose).")
    p.add_argument("input", nargs="?", default=None,
                   help="video file, image folder, or landmark file (.csv OpenFace 2.x, .jsonl faced)")
    p.add_argument("--out", required=True, help="output JSON-lines file ('-' for stdout)")
    p.add_argument("--plot", default=None, help="also draw AU, weight and head curves into this PNG")
    p.add_argument("--reference", default=None, metavar="FILE.jsonl|mediapipe",
                   help="with --plot: draw a reference series beside ours (JSON lines {\"i\", \"weights\"}, "
                        "or 'mediapipe': its learned blendshapes on the same video)")
    p.add_argument("--audio", default=None, help="audio file for offline lip-sync (alone or with a video)")
    p.add_argument("--rate", type=float, default=60.0, help="audio analysis frames per second (default 60)")
    p.add_argument("--lipsync", default="both", choices=("energy", "phonemes", "both"),
                   help="lip-sync method for --audio (default both; docs/lipsync.md)")
    p.add_argument("--transcript", default=None, metavar="FILE",
                   help="text spoken in --audio: its phonemes are aligned to the audio instead of recognised")
    p.add_argument("--tracker", default="dlib", choices=("dlib", "mediapipe", "replay"),
                   help="face tracker for videos and folders (default dlib; landmark files are replayed)")
    p.add_argument("--model", default="", help="tracker model file (dlib .dat or MediaPipe .task)")
    p.add_argument("--fit", default="auto", choices=("auto", "compiled", "dlib"),
                   help="dlib tracker: faced's compiled 68-point fit (same landmarks, faster) or dlib's own "
                        "(default auto: compiled when a C compiler or numba is there)")
    p.add_argument("--mirror-fit", default="check", choices=("off", "check", "average"),
                   help="dlib tracker: also fit the mirrored crop; check (default: a mouth the two fits "
                        "disagree about is held, the landmarks stay the single fit's), average (the two "
                        "fits' mean as the landmarks), off (one fit; docs/capture.md); mediapipe: check "
                        "or off")
    p.add_argument("--decode", default="auto", choices=("auto", "luma", "bgr"),
                   help="video decoding for the dlib tracker: its grey only (an MJPG file's luma, decoded "
                        "alone: faster), or bgr (OpenCV's colour, then grey as before); default auto: luma "
                        "when the tracker works on grey")
    p.add_argument("--mapping", default=None, help="AU -> ARKit mapping name or .toml path (default: default)")
    p.add_argument("--retarget", default=None, metavar="FILE.toml",
                   help="retarget options: a TOML file with the keys of [sources.webcam.retarget] "
                        "(method, filters, pose, gaze, d_max, compensate_rotation ...) at its top level or "
                        "in a [retarget] table, or a faced config file (its [sources.webcam.retarget])")
    p.add_argument("--neutral", default=None,
                   help="neutral face file to use (default: the rest face is estimated from INPUT as the "
                        "daemon does, retarget.neutral.mode; never the user's saved neutral)")
    p.add_argument("--no-smooth", action="store_true",
                   help="raw per-frame values: no One Euro smoothing and no presence fades")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


class Progress:
    """A one-line progress bar on a stream: redrawn at most 10 times a second on a
    terminal, a few lines in total otherwise."""

    def __init__(self, total: int, stream: TextIO = sys.stderr, label: str = "frames",
                 enabled: bool = True) -> None:
        self.total, self.stream, self.label, self.enabled = total, stream, label, enabled
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.n = 0
        self._t0 = time.perf_counter()
        self._last = 0.0
        self._next_pct = 25

    def update(self, n: int = 1) -> None:
        self.n += n
        if not self.enabled:
            return
        now = time.perf_counter()
        if self.tty:
            if now - self._last >= 0.1:
                self._last = now
                self._draw(now, "\r")
        elif self.total and self.n * 100 >= self._next_pct * self.total:
            self._next_pct += 25
            self._draw(now, "")
            self.stream.write("\n")

    def _draw(self, now: float, prefix: str) -> None:
        rate = self.n / max(now - self._t0, 1e-9)
        if self.total:
            frac = min(1.0, self.n / self.total)
            bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
            text = f"[{bar}] {self.n}/{self.total} {self.label} {100 * frac:3.0f}% {rate:6.1f}/s"
        else:
            text = f"{self.n} {self.label} {rate:6.1f}/s"
        self.stream.write(prefix + text)
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.tty:
            self._draw(time.perf_counter(), "\r")
            self.stream.write("\n")
            self.stream.flush()


def _options(args: argparse.Namespace):
    """RetargetOptions from --retarget FILE (if any) and the flags; offline runs never
    load or save the user's neutral."""
    import dataclasses
    import tomllib

    from faced import schema
    from faced.errors import ConfigError
    from faced.retarget.options import FilterOptions, RetargetOptions

    opts = RetargetOptions()
    if args.retarget:
        try:
            with open(args.retarget, "rb") as fh:
                data = tomllib.load(fh)
        except OSError as err:
            raise ConfigError("--retarget", args.retarget, f"a readable TOML file ({err.strerror})") from err
        except tomllib.TOMLDecodeError as err:
            raise ConfigError("--retarget", args.retarget, f"valid TOML ({err})") from err
        key = "retarget"
        if isinstance(data.get("sources"), dict):            # a faced config file: its webcam's table
            key, data = "sources.webcam.retarget", data["sources"].get("webcam", {}).get("retarget", {})
        elif set(data) == {"retarget"} and isinstance(data["retarget"], dict):   # a [retarget] table
            data = data["retarget"]
        opts = schema.build(RetargetOptions, data, key)
    neutral = dataclasses.replace(opts.neutral, load_at_start=False, save_on_capture=False)
    changes: dict = {"neutral": neutral}
    if args.no_smooth:
        changes["filters"] = FilterOptions(enabled=False, fade_in_ms=0.0, fade_out_ms=0.0)
    if args.mapping is not None:
        changes["mapping"] = args.mapping
        changes["mapping_table"] = {}
    return dataclasses.replace(opts, **changes)


def _open_out(path: str):
    from faced.errors import ConfigError
    if path == "-":
        return sys.stdout, False
    try:
        return open(path, "w", encoding="utf-8"), True
    except OSError as err:
        raise ConfigError("--out", path, f"a writable file path ({err.strerror})") from err


#: OpenCV's and its FFmpeg's own log lines (a "moov atom not found", a per-frame decode error)
#: would stand beside our one-line errors and warnings, which say the same; a user's own setting wins.
QUIET_VIDEO_LOGS = {"OPENCV_LOG_LEVEL": "ERROR", "OPENCV_FFMPEG_LOGLEVEL": "-8"}


def quiet_video_logs() -> None:
    """Set :data:`QUIET_VIDEO_LOGS` in the environment where unset (before OpenCV loads)."""
    import os
    for k, v in QUIET_VIDEO_LOGS.items():
        os.environ.setdefault(k, v)


def run(args: argparse.Namespace) -> int:
    from faced.errors import ConfigError

    quiet_video_logs()

    if args.input is None and args.audio is None:
        raise ConfigError("INPUT", None, "a video, image folder or landmark file, and/or --audio FILE")
    if not 1.0 <= args.rate <= 1000.0:
        raise ConfigError("--rate", args.rate, "frames per second in 1 .. 1000")
    if args.reference and not args.plot:
        raise ConfigError("--reference", args.reference, "given with --plot FILE.png (the reference is drawn "
                                                        "beside ours in the plot)")
    if args.plot:   # said before the work, not after it
        import os

        folder = os.path.dirname(os.path.abspath(args.plot))
        if not (os.path.isdir(folder) and os.access(folder, os.W_OK)):
            raise ConfigError("--plot", args.plot, f"a writable image path (no writable folder {folder!r})")
    audio = _audio_frames(args) if args.audio else None
    if args.input is None:
        records = audio or []
        _write(args, records)
        print(f"faced process: {len(records)} audio frames at {args.rate:g}/s -> {args.out}", file=sys.stderr)
        if args.plot:
            _plot_audio(records, args.plot)
        return 0
    return _run_video(args, audio)


def _audio_frames(args: argparse.Namespace) -> list[dict]:
    from faced.errors import ConfigError
    from faced.offline.audio import process_audio
    text = None
    if args.transcript:
        try:
            with open(args.transcript, encoding="utf-8") as fh:
                text = fh.read()
        except (OSError, UnicodeDecodeError) as err:
            raise ConfigError("--transcript", args.transcript, f"a readable UTF-8 text file ({err})") from err
    if text and args.lipsync == "energy":
        raise ConfigError("--transcript", args.transcript, "--lipsync phonemes or both (energy uses no text)")
    stats: dict = {}
    frames = list(process_audio(args.audio, rate=args.rate, method=args.lipsync, transcript=text, stats=stats))
    for note in stats.get("notes", []):
        print(f"faced process: {note}", file=sys.stderr)
    return frames


def _run_video(args: argparse.Namespace, audio: list[dict] | None) -> int:
    loader = None
    if args.tracker == "dlib":
        from faced.offline.video import is_landmark_file

        if not is_landmark_file(args.input):
            from faced.devices.trackers.dlib import preload
            loader = preload(args.model, args.fit)  # the model loads while the pipeline is built
    try:
        return _process_video(args, audio)
    finally:
        # never leave while dlib's loader is inside native code (the process would abort)
        if loader is not None:
            loader.join()


def _process_video(args: argparse.Namespace, audio: list[dict] | None) -> int:
    from faced.errors import ConfigError
    from faced.offline.video import LandmarkSource
    from faced.retarget.offline import record, retarget
    from faced.retarget.pipeline import Retargeter

    t_start = time.perf_counter()
    tracker_options: dict | None = None
    if args.tracker == "dlib":
        tracker_options = {"model": args.model, "fit": args.fit,
                           "mirror_fit": getattr(args, "mirror_fit", "check")}
    elif args.tracker == "mediapipe":
        mirror = getattr(args, "mirror_fit", "check")
        if mirror not in ("off", "check"):
            raise ConfigError("--mirror-fit", mirror, "off or check with --tracker mediapipe")
        tracker_options = {"mirror_fit": mirror, **({"model": args.model} if args.model else {})}
    elif args.model:
        tracker_options = {"model": args.model}
    source = LandmarkSource(args.input, args.tracker, tracker_options, getattr(args, "decode", "auto"))
    try:
        reference = _reference_file(args)     # a bad reference is said before the work
        rt = Retargeter(_options(args))
        if args.neutral and not rt.load_neutral(args.neutral):
            raise ConfigError("--neutral", args.neutral, "an existing neutral face file")
    except Exception:
        source.close()
        raise
    out, close = _open_out(args.out)
    progress = Progress(len(source), enabled=not args.no_progress)
    records: list[dict] = []
    learned: dict[int, dict[str, float]] = {}      # --reference mediapipe with --tracker mediapipe
    encode = json.JSONEncoder(separators=(",", ":")).encode   # json.dumps' bytes, one encoder
    try:
        for fr in retarget(source, rt):
            rec = record(fr)
            if audio is not None:
                j = int(round(fr.t * args.rate))
                if 0 <= j < len(audio):
                    a = audio[j]
                    rec["audio"] = {"t": a["t"], "lipsync": a["lipsync"], "voice": a["voice"],
                                    "weights": a["weights"]}
            out.write(encode(rec) + "\n")
            if args.plot:
                records.append(rec)
                if reference == {} and fr.landmarks is not None and fr.landmarks.blendshapes:
                    learned[fr.i] = dict(fr.landmarks.blendshapes)
            progress.update()
    finally:
        progress.close()
        if close:
            out.close()
    elapsed = time.perf_counter() - t_start
    c = rt.counters
    n = c.get("frames", 0)
    msg = (f"faced process: {n} frames, {c.get('faces', 0)} with a face, "
           f"{1000 * elapsed / max(n, 1):.2f} ms/frame (all included) -> {args.out}")
    bad = {k: v for k, v in c.items() if k not in ("frames", "faces") and v}
    if bad:
        msg += "; " + ", ".join(f"{k}={v}" for k, v in sorted(bad.items()))
    if c.get("several_faces"):    # (frames; the tracker's own stat counts dlib's detections)
        msg += " (several faces: one was followed, the largest when it was found)"
    print(msg, file=sys.stderr)
    if c.get("no_learned_blendshapes"):
        print(f"faced process: warning: retarget.method {rt.options.method!r} needs a tracker with learned "
              f"blendshapes (--tracker mediapipe, or a landmark file recorded with it); "
              f"{c['no_learned_blendshapes']} frames used the action units", file=sys.stderr)
    for e in source.errors[:5]:
        print(f"faced process: warning: {e}", file=sys.stderr)
    if args.plot:
        from faced.retarget.plot import plot_records
        if reference == {}:
            reference = learned if args.tracker == "mediapipe" else _mediapipe_reference(args)
        plot_records(records, args.plot, title=str(args.input), reference=reference)
        if reference is not None:
            _say_comparison(records, reference)
    return 0


def _say_comparison(records: list[dict], reference: dict[int, dict[str, float]]) -> None:
    """One stderr line: the plotted channels' r and MAE against the reference."""
    from faced.retarget.plot import compare
    rows = compare(records, reference)
    if not rows:
        print("faced process: warning: the reference has no channel on the frames where we see a face "
              "(nothing to compare)", file=sys.stderr)
        return
    text = "; ".join(f"{k} r {'-' if r != r else f'{r:.2f}'} MAE {mae:.3f}" for k, _n, r, mae in rows)
    print(f"faced process: against the reference ({max(n for _k, n, _r, _m in rows)} frames, "
          f"r '-' where one side is constant): {text}", file=sys.stderr)


def _reference_file(args: argparse.Namespace) -> dict[int, dict[str, float]] | None:
    """The reference series of ``--reference``, checked before any frame is processed: a
    file's weights (read now), ``{}`` for 'mediapipe' (its library and model checked now,
    its blendshapes gathered later), or None without a reference."""
    from faced.errors import ConfigError
    if not args.reference:
        return None
    if args.reference != "mediapipe":
        from faced.channels import canonical
        from faced.commands.fit import read_targets
        ref = read_targets(args.reference, label="--reference")
        # names as other tools spell them (JawOpen, eyeBlink_L) are the same channels
        return {i: {canonical(k) or k: v for k, v in w.items()} for i, w in ref.items()}
    from faced.offline.video import is_landmark_file
    if is_landmark_file(args.input):
        raise ConfigError("--reference", args.reference, "a JSON-lines file of weights with a landmark "
                          "file INPUT ('mediapipe' needs the video's frames)")
    from faced.devices.trackers.mediapipe import find_model, import_mediapipe
    import_mediapipe()
    find_model(_mediapipe_model(args))
    return {}


def _mediapipe_model(args: argparse.Namespace) -> str:
    """The MediaPipe model for --reference mediapipe: --model when MediaPipe is the tracker."""
    return args.model if args.tracker == "mediapipe" else ""


def _mediapipe_reference(args: argparse.Namespace) -> dict[int, dict[str, float]]:
    """MediaPipe's learned blendshapes on INPUT's frames (a second pass, another tracker)."""
    from faced.offline.video import LandmarkSource
    model = _mediapipe_model(args)
    out: dict[int, dict[str, float]] = {}
    for i, _t, lm, _img in LandmarkSource(args.input, "mediapipe", {"model": model} if model else None):
        if lm is not None and lm.blendshapes:
            out[i] = dict(lm.blendshapes)
    return out


def _write(args: argparse.Namespace, records: list[dict[str, Any]]) -> None:
    out, close = _open_out(args.out)
    try:
        for r in records:
            out.write(json.dumps(r, separators=(",", ":")) + "\n")
    finally:
        if close:
            out.close()


def _plot_audio(records: list[dict], path: str) -> None:
    from faced.retarget.plot import plot_records
    plot_records([{"t": r["t"], "face": r.get("voice", False), "aus": r.get("lipsync", {}),
                   "weights": r.get("weights", {})} for r in records], path, title="lip-sync")


__all__ = ["register", "Progress", "QUIET_VIDEO_LOGS", "quiet_video_logs", "run"]
