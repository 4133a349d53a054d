"""Fidelity of the head pose: faced's (yaw, pitch, roll) against MediaPipe's cached pose.

Part of ``python -m bench.fidelity`` (its own lines after the weights' table, never in the
15-channel MAE) and of ``--tune-filters`` (the head's One Euro by the regions' rule).

The two poses differ by a fixed offset: faced publishes the head relative to the neutral
face's pose (the subject's own "straight ahead", captured at calibration) and from its
own solvePnP model, MediaPipe the canonical face's absolute transform
(``transform_to_pose``, the same yaw/pitch/roll convention, faced.channels).  So the score
compares changes, not absolute angles, per axis, on frames from 2 s in where both see a
face:

* ``r``: Pearson r of the two angle series (offset-free);
* ``off``: the median of ours - MediaPipe's (the fixed offset, reported, not scored);
* ``d_rms``: the RMS of the error's frame-to-frame change, (ours - MediaPipe's)[k] -
  (...)[k-1], i.e. of our step against MediaPipe's step (an offset or a slow drift drops
  out; jitter and lag do not);
* ``lag``: frames by which our steps follow MediaPipe's at its fast turns (>= HEAD_FAST
  degrees in one frame, 3 frames either side): the peak of the steps' cross-correlation.

Reversed + mirrored runs mirror MediaPipe's pose too: yaw and roll change sign.
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["AXES", "HEAD_BETAS", "HEAD_FAST", "HEAD_FLAT", "HEAD_STILL_LIMIT", "head_lines", "head_measures",
           "against_mp", "head_score", "mp_head", "play_head", "tune_head"]

AXES = ("yaw", "pitch", "roll")
HEAD_FAST = 2.0         # MediaPipe's fast turns: >= 2 degrees in one frame (60 deg/s at 30 fps)
HEAD_FLAT = 0.2         # its still stretches: < 0.2 degrees a frame on three frames running
#: The still face's head jitter limit (frame-to-frame RMS, degrees, the worst axis and seed),
#: fixed before measuring from what a viewer sees: an avatar framed head-and-shoulders in a
#: 1080p stream has a head (crown to chin, ~23 cm) about a third of the frame, ~16 px/cm;
#: its crown is ~15 cm from the neck's pivot, so 0.25 degrees moves it 15 cm x 0.0044 rad =
#: 0.065 cm ~ 1 px.  Over a pixel a frame at rest, a still head visibly crawls.
HEAD_STILL_LIMIT = 0.25
#: the head's beta grid (1 / (degrees / s): a turn is 10-100 deg/s, a weight's move 1-10 / s)
HEAD_BETAS = (0.0, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0)


def play_head(opts, frames) -> tuple[np.ndarray, np.ndarray]:
    """Head angles (n, 3) and face mask of one pass of a fresh Retargeter over ``frames``."""
    from bench.fidelity_tune import play
    return play(opts, frames, lambda res: (res.head, res.face), 3)


def mp_head(clip, reverse: bool) -> np.ndarray:
    """MediaPipe's cached pose (n, 3) in the played order (NaN without a face)."""
    pose = np.asarray(clip.mp_pose, dtype=float).reshape(-1, 3).copy()
    if reverse:
        pose = pose[::-1] * np.array([-1.0, 1.0, -1.0])
    return pose


def _fast_flat(ref: np.ndarray, ok: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    from bench.fidelity_tune import _windows
    return _windows(ref, ok, HEAD_FAST, HEAD_FLAT)


def head_score(ours: np.ndarray, ref: np.ndarray, ok: np.ndarray,
               smile: np.ndarray | None = None) -> dict[str, dict[str, float]]:
    """Per axis r, off, d_rms, lag (frames) and the number of fast steps (module doc), and
    ``sd``, the spread of MediaPipe's angle (a head that hardly turns has no r to speak of).
    With ``smile`` (MediaPipe's mouthSmile mean per frame) and a run that smiles (its sd over
    the scored frames > 0.05): per axis ``smile``, the slope of ours - MediaPipe's on it
    (degrees per full smile: the smile read as a head turn), and ``smile_ours`` /
    ``smile_mp``, the slopes of either angle alone."""
    from bench.fidelity_tune import _delay
    res: dict[str, dict[str, float]] = {}
    okd = ok[1:] & ok[:-1]
    for j, axis in enumerate(AXES):
        a, b = ours[:, j], np.nan_to_num(ref[:, j])
        if ok.sum() < 5:
            continue
        r = float(np.corrcoef(a[ok], b[ok])[0, 1]) if a[ok].std() > 1e-6 and b[ok].std() > 1e-6 else float("nan")
        d = np.diff(a - b)[okd]
        fast, _ = _fast_flat(b, ok)
        sa = np.concatenate([np.where(okd, np.diff(b), 0.0), np.zeros(9)])
        sb = np.concatenate([np.where(okd, np.diff(a), 0.0), np.zeros(9)])
        lag = _delay(sa, sb, np.concatenate([fast, np.zeros(9, dtype=bool)])) if fast.any() else float("nan")
        res[axis] = {"r": r, "sd": float(b[ok].std()), "off": float(np.median((a - b)[ok])),
                     "d_rms": float(np.sqrt(np.mean(d ** 2))), "lag": lag, "fast": float(fast.sum())}
        if smile is not None and np.nan_to_num(smile)[ok].std() > 0.05:
            s = np.nan_to_num(smile)[ok]
            res[axis].update(smile=float(np.polyfit(s, (a - b)[ok], 1)[0]),
                             smile_ours=float(np.polyfit(s, a[ok], 1)[0]), smile_mp=float(np.polyfit(s, b[ok], 1)[0]))
    return res


def head_lines(label: str, config: str, s: dict[str, dict[str, float]]) -> str:
    parts = [f"{ax} r {v['r']:5.2f} (sd {v['sd']:4.1f}) off {v['off']:5.1f} d_rms {v['d_rms']:5.2f} "
             f"lag {v['lag']:5.2f} ({int(v['fast'])})" for ax, v in s.items()]
    p = s.get("pitch", {})
    smile = (f" | pitch per smile: error {p['smile']:5.2f} (ours {p['smile_ours']:5.2f}, MediaPipe's "
             f"{p['smile_mp']:5.2f})") if "smile" in p else ""
    return f"{label:<22s} {config:<10s} " + " | ".join(parts) + smile


def head_measures(runs: list, raws: list, stills: list, opts) -> dict[str, float]:
    """The head's still-face jitter, rest jitter and fast-turn error under ``opts``
    (degrees; the regions' measures of :func:`bench.fidelity_tune.filter_measures`)."""
    still = max(float(np.sqrt(np.mean(np.diff(play_head(opts, s)[0][30:], axis=0) ** 2, axis=0)).max())
                for s in stills)
    from bench.fidelity_tune import _delay, channel_terms
    terms: dict[str, list] = {k: [] for k in ("jit", "jit_raw", "err", "sa", "sb", "masks")}
    for (frames, ref, ok), raw in zip(runs, raws):
        out, face = play_head(opts, frames)
        ok = ok & face
        okd = ok[1:] & ok[:-1]
        for j in range(3):
            fast, flat = _fast_flat(np.nan_to_num(ref[:, j]), ok)
            channel_terms(out[:, j], raw[:, j], fast, flat, okd, terms)
    cat = {k: np.concatenate(terms[k]) for k in ("err", "sa", "sb", "masks")}
    return {"still": still, "jitter": float(np.mean(terms["jit"])), "jitter_raw": float(np.mean(terms["jit_raw"])),
            "fast_err": float(np.sqrt(cat["err"].mean())), "delay": _delay(cat["sa"], cat["sb"], cat["masks"])}


def against_mp(runs: list, opts) -> dict[str, float]:
    """The head against MediaPipe's pose over ``runs`` ((frames, MediaPipe's pose, scored
    mask) each) under ``opts``: the RMS of the error's frame-to-frame change at its fast
    turns (``d_fast``) and elsewhere (``d_rest``), and the RMS angle error at the fast
    turns less each run's and axis' median offset (``err_fast``), degrees."""
    fa, sa, ea = [], [], []
    for frames, ref, ok in runs:
        head, face = play_head(opts, frames)
        ok = ok & face
        okd = ok[1:] & ok[:-1]
        for j in range(3):
            b = np.nan_to_num(ref[:, j])
            fast, _ = _fast_flat(b, ok)
            d = np.diff(head[:, j] - b)
            e = head[:, j] - b
            e = e - np.median(e[ok])
            on = np.zeros(len(ok), dtype=bool)
            on[1:] = fast
            fa.append(d[fast])
            sa.append(d[okd & ~fast])
            ea.append(e[on])
    rms = [float(np.sqrt(np.mean(np.concatenate(x) ** 2))) for x in (fa, sa, ea)]
    return {"d_fast": rms[0], "d_rest": rms[1], "err_fast": rms[2]}


def _mp_runs(clips: list, tracker: str) -> list:
    from bench.fidelity import _variant, scored_runs
    runs = []
    for clip, reverse, t0 in scored_runs(clips):
        frames, _ = _variant(clip, reverse, tracker)
        runs.append((frames, *_mp_scored(clip, reverse, t0)))
    return runs


def _mp_scored(clip, reverse: bool, t0: int) -> tuple[np.ndarray, np.ndarray]:
    """MediaPipe's head pose of a run and the frames it is scored on (a pose, from ``t0``)."""
    ref = mp_head(clip, reverse)
    ok = np.isfinite(ref[:, 0])
    ok[:t0] = False
    return ref, ok


def tune_head(runs_dlib: list, clips: list, stills: list, base, cutoffs: tuple, jitter_cut: float) -> tuple | None:
    """The head's One Euro by the regions' rule: among the settings whose still-face jitter
    is <= HEAD_STILL_LIMIT and whose rest jitter (MediaPipe's still stretches) is at most
    ``jitter_cut`` of the unfiltered head's, the least fast-turn error (ties within 0.01
    degrees: the lower rest jitter).  ``runs_dlib``: (frames, t0) per run, in the order of
    the clips with a face, forwards then reversed.  Prints the grid; returns the pick."""
    raw_opts = dataclasses.replace(base, filters=dataclasses.replace(base.filters, enabled=False))
    from bench.fidelity import scored_runs
    runs = [(frames, *_mp_scored(clip, reverse, t0))
            for (clip, reverse, _), (frames, t0) in zip(scored_runs(clips), runs_dlib)]
    raws = [play_head(raw_opts, frames)[0] for frames, _, _ in runs]
    cur = base.filters.head
    grid = [(cur.min_cutoff, cur.beta)] + [(mc, b) for mc in cutoffs for b in HEAD_BETAS
                                           if (mc, b) != (cur.min_cutoff, cur.beta)]
    rows = []
    for mc, b in grid:
        f = dataclasses.replace(base.filters, head=dataclasses.replace(cur, min_cutoff=mc, beta=b))
        rows.append((mc, b, head_measures(runs, raws, stills, dataclasses.replace(base, filters=f))))
    ok_rows = [row for row in rows if row[2]["still"] <= HEAD_STILL_LIMIT
               and row[2]["jitter"] <= jitter_cut * row[2]["jitter_raw"]]
    pick = None
    if ok_rows:
        best = min(row[2]["fast_err"] for row in ok_rows)
        pick = min((row for row in ok_rows if row[2]["fast_err"] <= best + 0.01), key=lambda row: row[2]["jitter"])
    print(f"\n  head (degrees; still <= {HEAD_STILL_LIMIT:g} frame-to-frame RMS, fast >= {HEAD_FAST:g} deg/frame, "
          f"flat < {HEAD_FLAT:g}): min_cutoff/beta  still  jitter (x unfiltered)  fast_err  delay")
    for mc, b, m in rows:
        mark = ("  <- chosen" if pick is not None and (mc, b) == (pick[0], pick[1]) else "") + (
            "  (default)" if (mc, b) == (cur.min_cutoff, cur.beta) else "")
        good = m["still"] <= HEAD_STILL_LIMIT and m["jitter"] <= jitter_cut * m["jitter_raw"]
        print(f"  {'+' if good else ' '} {mc:4g}/{b:<4g} {m['still']:6.3f}  {m['jitter']:.4f} "
              f"({m['jitter'] / m['jitter_raw']:.2f})  {m['fast_err']:.3f}  {m['delay']:5.2f}{mark}")
    # the gate: the head against MediaPipe's pose, default and pick, with either tracker's points
    opts_of = {"default": base}
    if pick is not None:
        f = dataclasses.replace(base.filters, head=dataclasses.replace(cur, min_cutoff=pick[0], beta=pick[1]))
        opts_of[f"pick {pick[0]:g}/{pick[1]:g}"] = dataclasses.replace(base, filters=f)
    opts_of["unfiltered"] = raw_opts
    print("\n  head against MediaPipe's pose (degrees): d_fast / d_rest = RMS of the error's frame-to-frame "
          "change at its fast turns / elsewhere; err_fast = RMS error at the fast turns less the offset")
    for tracker, tr_runs in (("dlib", runs), ("mediapipe", _mp_runs(clips, "mediapipe"))):
        for name, o in opts_of.items():
            g = against_mp(tr_runs, o)
            print(f"    {tracker:<10s} {name:<14s} d_fast {g['d_fast']:.3f}  d_rest {g['d_rest']:.3f}  "
                  f"err_fast {g['err_fast']:.3f}")
    return None if pick is None else (pick[0], pick[1])
