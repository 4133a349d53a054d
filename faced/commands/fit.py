"""``faced fit RECORDING TARGETS --out mapping.toml``: learn a character's AU -> ARKit
mapping from a recording paired with target weights (non-negative least squares).

RECORDING is what ``faced process`` reads (a video, an image folder or a landmark file);
its AUs come from the tracker given by ``--tracker`` (dlib by default).  TARGETS is
either a JSON-lines file with one object per frame (``{"i": n, "weights": {ARKit name:
value}}``, or ``"blendshapes"`` instead of ``"weights"``; lines without ``"i"`` count in
order), or the word ``mediapipe``: MediaPipe's learned blendshapes on the same video.
"""

from __future__ import annotations

import argparse
import sys


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("fit", help="learn an AU -> blendshape mapping from a recording and target weights",
                       description="Fit a non-negative AU -> ARKit mapping (scipy NNLS) from a recording "
                                   "paired with per-frame target weights, and write it as a mapping TOML.")
    p.add_argument("recording", help="video file, image folder or landmark file (.csv / .jsonl)")
    p.add_argument("targets", help="JSON-lines file of per-frame target weights, or 'mediapipe'")
    p.add_argument("--out", required=True, help="mapping TOML to write")
    p.add_argument("--tracker", default="dlib", choices=("dlib", "mediapipe", "replay"),
                   help="tracker that yields the AUs (default dlib: the one used live)")
    p.add_argument("--model", default="", help="tracker model file")
    p.add_argument("--name", default="", help="mapping name (default: the output file's stem)")
    p.add_argument("--channels", default="",
                   help="comma-separated ARKit channels to fit (default: every target channel that "
                        "moves, except eyeLook*, which gaze drives)")
    p.add_argument("--no-bias", action="store_true", help="fit without the constant term")
    p.add_argument("--neutral", default=None,
                   help="neutral face file (default: the rest face estimated from the recording, as live)")
    p.set_defaults(func=run)


def read_targets(path: str, label: str = "TARGETS") -> dict[int, dict[str, float]]:
    """Per-frame target weights from a JSON-lines file: ``{frame index: {name: value}}``
    (``label`` names the argument in errors)."""
    from faced import jsonlines
    from faced.errors import ConfigError
    out: dict[int, dict[str, float]] = {}
    try:
        fh = open(path, encoding="utf-8")
    except OSError as err:
        raise ConfigError(label, path, f"a readable JSON-lines file or 'mediapipe' ({err.strerror})") from err
    with fh:
        n = 0
        for line_no, obj in jsonlines.records(fh):
            if isinstance(obj, jsonlines.BadLine):
                raise ConfigError(f"{path}:{line_no}", obj.text[:60], f"a JSON object ({obj.msg})")
            if not isinstance(obj, dict) or "format" in obj:
                continue                                   # a header line
            w = obj.get("weights", obj.get("blendshapes"))
            if w is not None and not isinstance(w, dict):
                raise ConfigError(f"{path}:{line_no}.weights", w, "a table {ARKit name: value}")
            i = obj.get("i", n)
            if not isinstance(i, int):
                raise ConfigError(f"{path}:{line_no}.i", i, "a frame index (integer)")
            if w:
                out[i] = {k: float(v) for k, v in w.items() if isinstance(v, (int, float))}
            n += 1
    if not out:
        raise ConfigError(label, path, "lines with \"weights\" or \"blendshapes\" tables")
    return out


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    import numpy as np

    from faced import channels
    from faced.errors import ConfigError
    from faced.retarget.action_units import AU_KEYS
    from faced.retarget.fit import fit_mapping
    from faced.offline.video import LandmarkSource
    from faced.retarget.offline import retarget
    from faced.retarget.options import FilterOptions, NeutralOptions, RetargetOptions
    from faced.retarget.pipeline import Retargeter

    from faced.commands.process import quiet_video_logs
    quiet_video_logs()
    targets: dict[int, dict[str, float]] = {}
    if args.targets != "mediapipe":       # read (and a bad file said) before the recording is tracked
        targets = read_targets(args.targets)
    else:
        from faced.offline.video import is_landmark_file
        if is_landmark_file(args.recording):
            raise ConfigError("TARGETS", args.targets, "a JSON-lines file of weights with a landmark-file "
                              "RECORDING ('mediapipe' needs the video's frames)")
        from faced.devices.trackers.mediapipe import find_model, import_mediapipe
        import_mediapipe()
        find_model(args.model if args.tracker == "mediapipe" else "")
    opts = {"model": args.model} if args.model else None
    # AUs as the live pipeline measures them, unsmoothed (targets are per-frame scores)
    rt = Retargeter(RetargetOptions(neutral=NeutralOptions(load_at_start=False, save_on_capture=False),
                                    filters=FilterOptions(enabled=False, fade_in_ms=0.0, fade_out_ms=0.0)))
    if args.neutral and not rt.load_neutral(args.neutral):
        raise ConfigError("--neutral", args.neutral, "an existing neutral face file")
    aus: dict[int, np.ndarray] = {}
    for fr in retarget(LandmarkSource(args.recording, args.tracker, opts), rt, use_frames=False):
        if fr.result.face and fr.result.calibrated:
            aus[fr.i] = np.array([fr.result.aus[k] for k in AU_KEYS])
    if args.targets == "mediapipe":
        mp_model = args.model if args.tracker == "mediapipe" else ""
        for i, _t, lm, _img in LandmarkSource(args.recording, "mediapipe", {"model": mp_model} if mp_model else None):
            if lm is not None and lm.blendshapes:
                targets[i] = dict(lm.blendshapes)
    frames = sorted(set(aus) & set(targets))
    names: list[str] = []
    if args.channels:
        for n in args.channels.split(","):
            c = channels.canonical(n.strip())
            if c is None or c not in channels.ARKIT_NAMES:
                raise ConfigError("--channels", n, "ARKit blendshape names separated by commas")
            names.append(c)
    else:
        seen: dict[str, list[float]] = {}
        for i in frames:
            for k, v in targets[i].items():
                c = channels.canonical(k)
                if c in channels.ARKIT_NAMES:
                    seen.setdefault(c, []).append(v)
        # eyeLook* come from the gaze estimate, not from AUs
        names = [n for n in channels.ARKIT_NAMES if n in seen and np.ptp(seen[n]) > 0.05
                 and not n.startswith("eyeLook")]
    if not names:
        raise ConfigError("TARGETS", args.targets, "target channels that move (range > 0.05) in the paired frames")
    canon_targets = {i: {channels.canonical(k): v for k, v in targets[i].items()} for i in frames}
    a = np.array([aus[i] for i in frames]) if frames else np.zeros((0, len(AU_KEYS)))
    y = np.array([[canon_targets[i].get(n, np.nan) for n in names] for i in frames]) if frames else \
        np.zeros((0, len(names)))
    name = args.name or Path(args.out).stem
    res = fit_mapping(a, y, names, bias=not args.no_bias, name=name,
                      description=f"fitted by faced fit from {Path(args.recording).name} and "
                                  f"{Path(args.targets).name if args.targets != 'mediapipe' else 'mediapipe'}")
    header = [f"# {name}: AU -> ARKit mapping fitted with non-negative least squares (faced fit).",
              f"# {res.frames} paired frames; R^2 per channel (training frames):"]
    header += [f"#   {n}: R2 {res.r2[n]:.3f}, RMSE {res.rmse[n]:.3f}" for n in names]
    try:
        Path(args.out).write_text("\n".join(header) + "\n" + res.mapping.to_toml(), encoding="utf-8")
    except OSError as err:
        raise ConfigError("--out", args.out, f"a writable file path ({err.strerror})") from err
    good = sum(1 for n in names if res.r2[n] > 0.5)
    print(f"faced fit: {res.frames} frames, {len(names)} channels ({good} with R2 > 0.5) -> {args.out}",
          file=sys.stderr)
    return 0


__all__ = ["register", "read_targets", "run"]
