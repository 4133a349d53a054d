"""The gaze's lines of ``python -m bench.fidelity --gaze`` (docs/fidelity.md round 22):
faced's eyeLook* against MediaPipe's learned eyeLook* on the real clips.

Per run (forwards, and reversed + mirrored: MediaPipe's Left/Right swap, In/Out and
Up/Down stay), from 2 s in where both see a face and faced publishes a gaze: per eyeLook*
channel Pearson r, MAE and FP (ours > 0.3 while MediaPipe < 0.1); per eye the signed look
(yaw: toward the subject's left positive, pitch: up positive, as weights Out-In / In-Out and
Up-Down) against MediaPipe's: r, the mean offset (ours less MediaPipe's) and the lag (the
shift in frames, -5..5, that best correlates them; > 0: ours later); the rest jitter (RMS
frame-to-frame change of our eyeLook* where MediaPipe's eyeLook* all move < FLAT a frame on
three frames running) beside MediaPipe's own on the same frames.

dlib (``default``) reads pupils from the frame (:class:`faced.retarget.gaze.PupilFinder`):
the clips are decoded once more here and the finder's answer per frame cached beside the
tracks (its own file, keyed by gaze.py's source and the dlib tracker's fingerprint), for
the frame as it is and mirrored (the mirrored runs' own pupils, found in the mirrored frame
with the mirrored points, as a live mirrored video would give them).  They reach the
pipeline as ``Landmarks.iris``, which takes the same path as the finder's answer
(``GazeEstimator.offsets``).  ``mp-aus`` uses MediaPipe's irises (cached with its tracks).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np

from bench._clips import CLIPS, Clip, _cache_dir, clip_path, dlib_fingerprint
from bench.fidelity import _options, _variant, first_scored

__all__ = ["FLAT", "LOOKS", "gaze_run", "gaze_scores", "main", "pupils", "signed_looks"]

LOOKS = ("eyeLookInLeft", "eyeLookOutLeft", "eyeLookUpLeft", "eyeLookDownLeft",
         "eyeLookInRight", "eyeLookOutRight", "eyeLookUpRight", "eyeLookDownRight")
#: MediaPipe's still gaze: every eyeLook* moves < 0.03 a frame, three frames running (its own
#: median step is 0.02-0.055 a frame on the clips)
FLAT = 0.03
LAG = 5


def _gaze_fingerprint() -> str:
    from faced.retarget import gaze
    return hashlib.sha1(Path(gaze.__file__).read_bytes()).hexdigest()[:12]


def pupils(clip: Clip, log=print) -> tuple[np.ndarray, np.ndarray]:
    """(n, 2, 2) pupils PupilFinder finds on each frame with dlib's points (NaN without a
    face), and (n, 2, 2) on the frame mirrored with the mirrored points (mirrored pixels)."""
    pkg, rel = next((p, r) for n, p, r in CLIPS if n == clip.name)
    path = clip_path(pkg, rel)
    cache = _cache_dir() / (f"{clip.name}-{path.stat().st_size}-pupils-{dlib_fingerprint()}-"
                            f"{_gaze_fingerprint()}.npz")
    if not cache.is_file():
        log(f"  finding pupils in {path.name} (cached afterwards in {cache.parent}) ...")
        fwd, mir = _find_pupils(path, clip)
        tmp = cache.with_suffix(f".{os.getpid()}.tmp.npz")
        np.savez_compressed(tmp, fwd=fwd, mir=mir)
        os.replace(tmp, cache)
    d = np.load(cache)
    if len(d["fwd"]) != clip.n:
        raise SystemExit(f"bench: {cache} has {len(d['fwd'])} frames, the clip {clip.n}: delete it")
    return d["fwd"], d["mir"]


def _find_pupils(path: Path, clip: Clip) -> tuple[np.ndarray, np.ndarray]:
    from faced.devices.camera import open_input
    from faced.retarget.checks import mirror_landmarks
    from faced.retarget.gaze import PupilFinder

    finder = PupilFinder()
    fwd = np.full((clip.n, 2, 2), np.nan)
    mir = np.full((clip.n, 2, 2), np.nan)
    src = open_input(str(path))
    src.open()
    try:
        k = 0
        while (frame := src.read()) is not None and k < clip.n:
            pts = clip.dlib[k]
            if np.isfinite(pts).all():
                img = frame.image
                fwd[k] = finder.find(img, pts)
                mir[k] = finder.find(img[:, ::-1], mirror_landmarks(pts, img.shape[1]))
            k += 1
    finally:
        src.close()
    if k != clip.n:
        raise SystemExit(f"bench: {path.name} decoded {k} frames, its tracks have {clip.n}")
    return fwd, mir


def gaze_run(clip: Clip, reverse: bool, config: str, pupil: tuple[np.ndarray, np.ndarray] | None = None):
    """(ours (n, 8) eyeLook*, gaze published (n,), face (n,), MediaPipe's (n, 8), angles (n, 4))."""
    import dataclasses

    from faced import channels
    from faced.retarget.pipeline import Retargeter

    tracker = "mediapipe" if config.startswith("mp-") else "dlib"
    frames, ref = _variant(clip, reverse, tracker)
    if tracker == "dlib":
        assert pupil is not None
        rows = pupil[1][::-1] if reverse else pupil[0]
        frames = [(t, None if lm is None else dataclasses.replace(lm, iris=rows[k].copy()))
                  for k, (t, lm) in enumerate(frames)]
    rt = Retargeter(_options(config))
    names = list(channels.ARKIT_NAMES)
    n = len(frames)
    ours, angles = np.zeros((n, 8)), np.full((n, 4), np.nan)
    shown, face = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    for k, (t, lm) in enumerate(frames):
        res = rt.update(lm, t)
        face[k] = res.face
        if res.gaze is not None:
            shown[k] = True
            angles[k] = (*res.gaze["left"], *res.gaze["right"])
            ours[k] = [res.weights[c] for c in LOOKS]
    return ours, shown, face, ref[:, [names.index(c) for c in LOOKS]], angles


def signed_looks(w: np.ndarray) -> np.ndarray:
    """(n, 4) [yaw_L, pitch_L, yaw_R, pitch_R] as weights: yaw toward the subject's left."""
    return np.stack([w[:, 1] - w[:, 0], w[:, 2] - w[:, 3], w[:, 4] - w[:, 5], w[:, 6] - w[:, 7]], axis=1)


def _r(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.corrcoef(a, b)[0, 1]) if a.size > 4 and a.std() > 1e-6 and b.std() > 1e-6 else float("nan")


def _lag(a: np.ndarray, b: np.ndarray, ok: np.ndarray) -> int:
    """The shift s (frames) maximising r(a[k + s], b[k]) over the ok frames; > 0: a later."""
    best, lag = -2.0, 0
    n = len(a)
    for s in range(-LAG, LAG + 1):
        k = np.arange(max(0, -s), min(n, n - s))
        m = ok[k] & ok[k + s]
        r = _r(a[k + s][m], b[k][m])
        if np.isfinite(r) and r > best:
            best, lag = r, s
    return lag


def _still(ref: np.ndarray) -> np.ndarray:
    """Frames k where MediaPipe's eyeLook* all move < FLAT from k-1 to k, k to k+1 and k+1 to k+2."""
    step = np.full(len(ref), np.inf)
    step[1:] = np.abs(np.diff(ref, axis=0)).max(axis=1)
    still = np.zeros(len(ref), dtype=bool)
    still[:-2] = (step[:-2] < FLAT) & (step[1:-1] < FLAT) & (step[2:] < FLAT)
    return still


def gaze_scores(ours, shown, face, ref, t0: int) -> dict:
    ok = face & shown & np.isfinite(ref[:, 0])
    ok[:t0] = False
    a, b = ours[ok], ref[ok]
    out: dict = {"frames": int(ok.sum()), "channels": {}}
    for j, ch in enumerate(LOOKS):
        out["channels"][ch] = {"r": _r(a[:, j], b[:, j]), "mae": float(np.abs(a[:, j] - b[:, j]).mean()),
                               "fp": float(((a[:, j] > 0.3) & (b[:, j] < 0.1)).mean()),
                               "mean": float(a[:, j].mean()), "ref_mean": float(b[:, j].mean())}
    so, sr = signed_looks(ours), signed_looks(ref)
    out["signed"] = [{"r": _r(so[ok, e], sr[ok, e]), "offset": float((so[ok, e] - sr[ok, e]).mean()),
                      "lag": _lag(so[:, e], sr[:, e], ok)} for e in range(4)]
    still = _still(ref) & ok
    pair = still[:-1] & ok[1:] & np.roll(still, -1)[:-1]
    d_ours = np.abs(np.diff(ours, axis=0))[pair]
    d_ref = np.abs(np.diff(ref, axis=0))[pair]
    out["jitter"] = float(np.sqrt((d_ours ** 2).mean())) if d_ours.size else float("nan")
    out["ref_jitter"] = float(np.sqrt((d_ref ** 2).mean())) if d_ref.size else float("nan")
    out["still"] = int(pair.sum())
    out["mae"] = float(np.mean([v["mae"] for v in out["channels"].values()]))
    out["fp_max"] = max(v["fp"] for v in out["channels"].values())
    out["fp_worst"] = max(out["channels"], key=lambda c: out["channels"][c]["fp"])
    return out


def main(clips: list[Clip], verbose: bool = False, log=print) -> dict:
    """Print the gaze lines; return {(clip, reverse, config): scores}."""
    found = {c.name: pupils(c, log) for c in clips if np.isfinite(c.blend[:, 0]).sum() >= 10}
    log(f"{'run':<22s} {'config':<8s} {'frames':>6s} {'MAE':>6s} {'FPmax':>6s} {'worst FP':<17s} "
        f"{'r yawL':>6s} {'r yawR':>6s} {'r pL':>6s} {'r pR':>6s} {'off yL':>6s} {'off yR':>6s} "
        f"{'off pL':>6s} {'off pR':>6s} {'lag':>11s} {'jitter':>6s} {'MPjit':>6s} {'still':>5s}")
    results = {}
    for clip in clips:
        if clip.name not in found:
            continue
        for reverse in (False, True):
            label = clip.name + (" rev+mirror" if reverse else "")
            for config in ("default", "mp-aus"):
                ours, shown, face, ref, _ = gaze_run(clip, reverse, config, found[clip.name])
                s = gaze_scores(ours, shown, face, ref, first_scored(clip))
                results[(clip.name, reverse, config)] = s
                sg = s["signed"]
                lags = ",".join(f"{v['lag']:d}" for v in sg)
                log(f"{label:<22s} {config:<8s} {s['frames']:6d} {s['mae']:6.3f} {s['fp_max']:6.1%} "
                    f"{s['fp_worst']:<17s} " + " ".join(f"{sg[e]['r']:6.2f}" for e in (0, 2, 1, 3)) + " "
                    + " ".join(f"{sg[e]['offset']:+6.2f}" for e in (0, 2, 1, 3))
                    + f" {lags:>11s} {s['jitter']:6.3f} {s['ref_jitter']:6.3f} {s['still']:5d}")
                if verbose:
                    for ch, v in s["channels"].items():
                        log(f"      {ch:<18s} r {v['r']:6.2f}  MAE {v['mae']:.3f}  FP {v['fp']:6.1%}  "
                            f"mean {v['mean']:.2f} (MediaPipe {v['ref_mean']:.2f})")
    return results
