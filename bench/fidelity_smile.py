"""The smile measure's signal per jitter (docs/fidelity.md, round 18).

``python -m bench.fidelity --smile-snr [--quick]`` (``--quick``: dlib's points only)

For each bench run (bench/fidelity.py: every clip forwards and reversed + mirrored, from 2 s
in where both trackers see a face), the shapes the retargeter measures (``Retargeter`` with
today's defaults: the frontalised points, aligned to the person's template by the Measurer's
similarity of the rigid points) are recorded and each candidate smile measure is read on them
in template units (eye centres 100 apart).  Per run and side: the measure's least-squares
slope against MediaPipe's mouthSmile of that side, its jitter sigma (1.4826 / sqrt 2 x the
median |frame difference|, NoiseFloor's estimator) and SNR = slope / sigma: with the same
dead zone of k sigma, a measure of higher SNR reads more of a weak smile and fires no more on
a still face.  carphone (no smile) reports its jitter only.  The summary adds, per unit of
gain, the spread of each measure over the frames MediaPipe reads no smile on (talking,
crying, the head moving): the non-smile motion that a lower dead zone lets through.

Then (docs/fidelity.md, round 20) the same calm frames on the smile states *as the pipeline
reads them* (:func:`pipeline_states`: less the head pose's share, plus the jaw closing's,
in D_max units, reproducing ``AUComputer.last_raw``): what the talking jaw's opening side,
the lip gap and the mouth width still explain there (:func:`calm_shares`, in-sample least
squares per run and side), and what a population share of the lip gap taken off would do.
"""

from __future__ import annotations

import math

import numpy as np

from bench._clips import Clip
from faced.core.landmarks import MIRROR
from faced.retarget.measures import RIGID

__all__ = ["CALM_MIN", "CANDIDATES", "GAP_SHARES", "PAPER", "calm_shares", "candidate", "main", "pipeline_states",
           "record", "snr_table", "summary"]

_MAD = 1.4826 / math.sqrt(2.0)
_SMILING = ("single_face", "wolfgang", "face_noface", "noface_face")
#: the paper's Table I smile state (measures.py "smileL" / "smileR"), the candidates' reference
PAPER = "paper 54|33|42"


def _mean(w: np.ndarray, idx: tuple[int, ...]) -> np.ndarray:
    return w[:, list(idx)].mean(axis=1)


def _dist(w: np.ndarray, c: tuple[int, ...], n: tuple[int, ...], e: tuple[int, ...]) -> np.ndarray:
    """The paper's form |C - N| - |E - C| with each point a mean of points."""
    cc = _mean(w, c)
    return np.abs(cc - _mean(w, n)) - np.abs(_mean(w, e) - cc)


#: name -> (kind, corner points, nose points, eye points) for the subject's left side (the
#: right side by the mirror permutation); kind "dist": |C - N| - |E - C|; "up": the corner's
#: height above the mean of the reference points (N + E); "upout": up + 0.5 x outwards, both
#: from the rigid points' centroid
CANDIDATES: dict[str, tuple[str, tuple[int, ...], tuple[int, ...], tuple[int, ...]]] = {
    PAPER: ("dist", (54,), (33,), (42,)),
    "corner 54+64": ("dist", (54, 64), (33,), (42,)),
    "nose 31-35": ("dist", (54,), (31, 32, 33, 34, 35), (42,)),
    "nose 30-35": ("dist", (54,), (30, 31, 32, 33, 34, 35), (42,)),
    "nose 33-35": ("dist", (54,), (33, 34, 35), (42,)),
    "eye 42+45": ("dist", (54,), (33,), (42, 45)),
    "eye 42-47": ("dist", (54,), (33,), (42, 43, 44, 45, 46, 47)),
    "eyes 39+42": ("dist", (54,), (33,), (39, 42)),
    "c54+64 n31-35": ("dist", (54, 64), (31, 32, 33, 34, 35), (42,)),
    "c54+64 n31-35 e42-47": ("dist", (54, 64), (31, 32, 33, 34, 35), (42, 43, 44, 45, 46, 47)),
    "n31-35 e42-47": ("dist", (54,), (31, 32, 33, 34, 35), (42, 43, 44, 45, 46, 47)),
    "c54+64 n31-35 e42+45": ("dist", (54, 64), (31, 32, 33, 34, 35), (42, 45)),
    "n31-35 e42+45": ("dist", (54,), (31, 32, 33, 34, 35), (42, 45)),
    "c54+64 n31-35 e39+42+45": ("dist", (54, 64), (31, 32, 33, 34, 35), (39, 42, 45)),
    "up from eye line": ("up", (54,), (), (36, 39, 42, 45)),
    "up from nose base": ("up", (54,), (31, 32, 33, 34, 35), ()),
    "up from eyes+nose": ("up", (54,), (31, 32, 33, 34, 35), (36, 39, 42, 45)),
    "up+0.5 out (rigid)": ("upout", (54,), (), ()),
    "c54+64 up+0.5 out": ("upout", (54, 64), (), ()),
}


def candidate(name: str, w: np.ndarray, side: str) -> np.ndarray:
    """Candidate ``name`` on aligned shapes ``w`` (n, 68) complex (x left, y down), side
    "L" (the subject's left, 54) or "R" (48, mirrored points)."""
    kind, c, n, e = CANDIDATES[name]
    if side == "R":
        c, n, e = (tuple(int(MIRROR[i]) for i in g) for g in (c, n, e))
    out = 1.0 if side == "L" else -1.0
    if kind == "dist":
        return _dist(w, c, n, e)
    cc = _mean(w, c)
    if kind == "up":
        return -(cc - _mean(w, n + e)).imag
    rel = cc - w[:, list(RIGID)].mean(axis=1)
    return -rel.imag + 0.5 * out * rel.real


def record(clip: Clip, reverse: bool, config: str = "default"):
    """(aligned shapes (n, 68) complex or NaN, the reference (n, 52), scored mask (n,),
    the paper's smile measures (n, 2) as the pipeline read them)."""
    from bench.fidelity import _options, _variant, first_scored
    from faced.retarget.measures import MEASURE_INDEX
    from faced.retarget.pipeline import Retargeter

    tracker = "mediapipe" if config.startswith("mp-") else "dlib"
    frames, ref = _variant(clip, reverse, tracker)
    rt = Retargeter(_options(config))
    n = len(frames)
    shapes = np.full((n, 68), np.nan, dtype=complex)
    paper = np.full((n, 2), np.nan)
    seen: dict[str, np.ndarray] = {}
    cols = [MEASURE_INDEX["smileL"], MEASURE_INDEX["smileR"]]
    for k, (t, lm) in enumerate(frames):
        seen.clear()
        if rt._aus is not None:
            _wrap(rt._aus._measurer, seen)
        res = rt.update(lm, t)
        comp = rt._aus
        if comp is not None:
            _wrap(comp._measurer, seen)          # a template set this frame: from the next one
            if res.face and "w" in seen:
                shapes[k] = seen["w"]
                paper[k] = comp.last_measures[cols]
    ok = np.isfinite(shapes[:, 0].real) & np.isfinite(ref[:, 0])
    ok[:first_scored(clip)] = False
    return shapes, ref, ok, paper


def _wrap(measurer, seen: dict[str, np.ndarray]) -> None:
    """Record the aligned shape of every frame the measurer reads (a measuring tool's hook,
    set once per Measurer: the retargeter makes a new one when it sets a new template)."""
    if getattr(measurer, "_snr_hook", False):
        return
    measurer._snr_hook = True
    inner = measurer.measure
    ref = measurer._ref

    def measure(z: np.ndarray) -> np.ndarray:
        zr = z[RIGID]
        zc = zr - zr.mean()
        a = complex(np.vdot(zc, ref)) / np.vdot(zc, zc).real
        seen["w"] = a * (z - zr.mean())
        return inner(z)

    measurer.measure = measure


def _jitter(x: np.ndarray, ok: np.ndarray) -> float:
    pair = ok[1:] & ok[:-1]
    d = np.abs(np.diff(x))[pair]
    return float(np.median(d) * _MAD) if d.size else float("nan")


def _slope(x: np.ndarray, y: np.ndarray) -> float:
    yc = y - y.mean()
    return float((yc * (x - x.mean())).sum() / (yc * yc).sum())


def _stats(x: np.ndarray, y: np.ndarray, ok: np.ndarray, smiling: bool) -> tuple[float, float, float]:
    sig = _jitter(x, ok)
    sl = _slope(x[ok], y[ok]) if smiling and ok.sum() >= 5 and y[ok].std() > 0.05 else float("nan")
    return sl, sig, sl / sig


def _calm_spread(x: np.ndarray, y: np.ndarray, ok: np.ndarray) -> float:
    """The measure's robust spread (1.4826 MAD) over the frames MediaPipe reads no smile on
    (< 0.1): what talking, crying and the head's motion move it by, jitter included."""
    calm = ok & (np.nan_to_num(y, nan=1.0) < 0.1)
    if calm.sum() < CALM_MIN:
        return float("nan")
    v = x[calm]
    return float(1.4826 * np.median(np.abs(v - np.median(v))))


#: the calm frames a run needs for its spread to count (carphone and wolfgang have ~100)
CALM_MIN = 30


def snr_table(clips: list[Clip], configs: tuple[str, ...] = ("default", "mp-aus"), log=print) -> dict:
    """Per config, run and candidate, per side (L, R): ((slope, sigma, snr) from 2 s in, the
    same over every measured frame, the calm frames' spread); printed as it goes with the
    ratio of its SNR to the paper's."""
    from faced import channels
    names = list(channels.ARKIT_NAMES)
    js = {"L": names.index("mouthSmileLeft"), "R": names.index("mouthSmileRight")}
    out: dict = {}
    for config in configs:
        log(f"\n{config}: per side L | R, over every measured frame: slope (template units per unit of "
            "MediaPipe's smile), jitter sigma, SNR; then SNR / the paper's, over every frame and from 2 s in")
        rows: dict = {}
        for clip in clips:
            if np.isfinite(clip.blend[:, 0]).sum() < 10:
                continue
            smiling = clip.name in _SMILING
            for reverse in (False, True):
                label = clip.name + (" rev" if reverse else "")
                shapes, ref, ok, paper = record(clip, reverse, config)
                every = np.isfinite(shapes[:, 0].real) & np.isfinite(ref[:, 0])
                check = candidate(PAPER, shapes[every], "L") - paper[every, 0]
                assert np.abs(check).max() < 1e-6, f"the paper's measure read differently: {np.abs(check).max()}"
                res = {}
                for name in CANDIDATES:
                    res[name] = [(_stats(x, y, ok, smiling), _stats(x, y, every, smiling), _calm_spread(x, y, every))
                                 for side in ("L", "R") for x, y in [(candidate(name, shapes, side), ref[:, js[side]])]]
                rows[label] = res
                log(f"  {label}  ({int(every.sum())} measured frames, {int(ok.sum())} from 2 s in)")
                base = res[PAPER]
                for name, per in res.items():
                    txt = " | ".join(f"{a[0]:6.2f} {a[1]:5.2f} {a[2]:6.2f}" for _, a, _ in per)
                    if smiling:
                        txt += "   " + "  ".join(f"{p[1][2] / b[1][2]:5.2f}x" for p, b in zip(per, base))
                        txt += "   2 s: " + "  ".join(f"{p[0][2] / b[0][2]:5.2f}x" for p, b in zip(per, base))
                    log(f"    {name:<24s} {txt}")
        out[config] = rows
    return out


def summary(table: dict, log=print) -> None:
    """Per config and candidate: SNR / the paper's per smiling run (the two sides' mean, every
    measured frame), their minimum and geometric mean, the pooled slope ratio (the scale that
    keeps the paper's gain), and per unit of that gain, / the paper's: carphone's jitter (what
    the dead zone is made of: no smile there) and the calm frames' spread (runs with CALM_MIN
    of them: carphone, wolfgang).  A candidate whose jitter falls more than its calm spread
    lowers the dead zone below the talking and crying it used to hide."""
    for config, rows in table.items():
        runs = [r for r in rows if r.split()[0] in _SMILING]
        still = [r for r in rows if r.split()[0] == "carphone"]
        log(f"\n{config}: SNR / the paper's (mean of the two sides, every measured frame)")
        log(" " * 26 + " ".join(f"{r.replace('_face', '').replace('noface', 'nof'):>11s}" for r in runs)
            + "    min  g.mean  slope  carphone jitter  calm spread")
        for name in CANDIDATES:
            rat = [float(np.mean([rows[r][name][s][1][2] / rows[r][PAPER][s][1][2] for s in (0, 1)])) for r in runs]
            sl = [rows[r][name][s][1][0] for r in runs for s in (0, 1)]
            scale = sum(sl) / sum(rows[r][PAPER][s][1][0] for r in runs for s in (0, 1))
            sig = [rows[r][name][s][1][1] / scale / rows[r][PAPER][s][1][1] for r in still for s in (0, 1)]
            calm = [rows[r][name][s][2] / scale / rows[r][PAPER][s][2] for r in rows for s in (0, 1)
                    if np.isfinite(rows[r][PAPER][s][2])]
            log(f"  {name:<24s}" + " ".join(f"{x:11.2f}" for x in rat)
                + f"  {min(rat):5.2f}  {math.exp(float(np.mean(np.log(rat)))):6.2f}  {scale:5.3f}"
                + f"  {float(np.mean(sig)):15.2f}  {float(np.mean(calm)):11.2f}")


def pipeline_states(frames: list, options) -> dict[str, np.ndarray]:
    """Replay ``frames`` ((t, Landmarks or None) pairs) through a Retargeter with ``options``
    and keep, per frame with a face and an AU computer (NaN elsewhere), in D_max units of the
    rest's MSN (AU12's): ``state`` (n, 2), the smile states as AUComputer.values reads them
    (the head pose's share off, the jaw closing's on) less their rest; ``raw`` (n, 2), the
    pipeline's own AU12L/R ``last_raw`` (equal to ``state``); ``jaw_open`` (n,), the chin-nose
    distance above the window's mean (0 below: the closing side is SMILE_JAW's); ``gap`` and
    ``width`` (n,), the lip gap and the mouth width less the pose's share; ``cue`` (n,) the
    smile's absolute cue; ``dead_zone`` (n, 2); ``pose`` and ``jaw`` (n, 2), the head pose's
    share taken off and the jaw closing's added (in the same units); ``angles`` (n, 3), the
    head's yaw, pitch and roll (degrees) that share was read at."""
    from faced.retarget import action_units as au
    from faced.retarget.measures import MEASURE_INDEX as mi
    from faced.retarget.pipeline import Retargeter

    rt = Retargeter(options)
    n = len(frames)
    out = {k: np.full((n, 2), np.nan) for k in ("state", "raw", "dead_zone", "pose", "jaw")}
    out.update({k: np.full(n, np.nan) for k in ("jaw_open", "gap", "width")})
    out["angles"] = np.full((n, 3), np.nan)
    out["cue"] = np.zeros(n, dtype=bool)
    rows = [au.AU_INDEX["AU12L"], au.AU_INDEX["AU12R"]]
    cols = [mi["smileL"], mi["smileR"]]
    seen: dict = {}
    for k, (t, lm) in enumerate(frames):
        comp, ad = rt._aus, rt._rest.adaptive
        before = None
        if comp is not None:        # the rest, dead zone and shares values() reads on this frame
            before = (comp.crosstalk, comp._base[rows].copy(), float(comp._rest[mi["MSN"]]), comp._dz_w[rows].copy())
        if ad is not None and getattr(ad, "_calm_hook", None) is not seen:
            inner = type(ad).correction.__get__(ad)
            def correction(angles, inner=inner):
                seen["a"] = angles
                return seen.setdefault("c", inner(angles))
            ad.correction = correction
            ad._calm_hook = seen
        seen.clear()
        res = rt.update(lm, t)
        if not res.face or before is None or rt._aus is not comp:
            continue
        (_, ref, s), base, msn, dz = before
        pose = seen.get("c", np.zeros_like(comp.last_measures))
        m = comp.last_measures - pose
        jd = m[mi["jaw"]] - ref
        unit = msn * comp._dm[rows[0]]
        share = s * comp.coupling * min(jd, 0.0)
        out["state"][k] = (m[cols] + share - base) / unit
        out["pose"][k] = pose[cols] / unit
        out["jaw"][k] = share / unit
        out["angles"][k] = seen.get("a", (np.nan,) * 3)
        out["raw"][k] = comp.last_raw[rows]
        out["dead_zone"][k] = dz
        out["jaw_open"][k] = max(jd, 0.0) / unit
        out["gap"][k] = m[mi["mouth"]] / unit
        out["width"][k] = m[mi["width"]] / unit
        out["cue"][k] = rt._rest.adaptive.smiling(comp.last_measures)
    return out


#: population shares of the lip gap tried (D_max per D_max; the gap-alone regressions over
#: the calm frames of carphone and wolfgang, both trackers and directions: median 0.16)
GAP_SHARES = (0.15, 0.25)


def calm_shares(clips: list[Clip], configs: tuple[str, ...] = ("default", "mp-aus"), log=print) -> dict:
    """Per config, run and side with CALM_MIN calm frames (MediaPipe's smile < 0.1): the
    spread of the pipeline's smile state (:func:`pipeline_states`) there, and the in-sample
    R^2 and coefficients of least squares on the jaw's opening, the lip gap, the width and
    the head's three angles (what the window's pose correction left);
    then, per share of :data:`GAP_SHARES`, the calm spread and the smiling runs' slope with
    that share of the lip gap (less its running mean) added to the state, over the state's.
    Returns {config: {run: [per side (spread, {features: (r2, coefs)})]}}."""
    from bench.fidelity import _options, _variant
    from faced import channels

    names = list(channels.ARKIT_NAMES)
    js = [names.index("mouthSmileLeft"), names.index("mouthSmileRight")]
    combos = (("jaw_open",), ("gap",), ("width",), ("jaw_open", "gap"), ("jaw_open", "gap", "width"), ("pose",),
              ("jaw_open", "gap", "width", "pose"))
    out: dict = {}
    for config in configs:
        log(f"\n{config}: the pipeline's smile states on the calm frames (D_max units): spread; in-sample R^2 "
            "[coefficients] of " + ", ".join("+".join(c) for c in combos))
        rows: dict = {}
        ratios: dict = {g: ([], []) for g in GAP_SHARES}
        for clip in clips:
            if np.isfinite(clip.blend[:, 0]).sum() < 10:
                continue
            for reverse in (False, True):
                label = clip.name + (" rev" if reverse else "")
                frames, ref = _variant(clip, reverse, "mediapipe" if config.startswith("mp-") else "dlib")
                st = pipeline_states(frames, _options(config))
                ok = np.isfinite(st["state"][:, 0]) & np.isfinite(ref[:, 0])
                gap = st["gap"]
                run_mean = _running_mean(gap)
                per = []
                for side in (0, 1):
                    x, y = st["state"][:, side], ref[:, js[side]]
                    calm = ok & (y < 0.1)
                    for g in GAP_SHARES:
                        xg = x + g * (gap - run_mean)
                        if calm.sum() >= CALM_MIN:
                            ratios[g][0].append(_robust(xg[calm]) / _robust(x[calm]))
                        if clip.name in _SMILING and ok.sum() >= 5 and y[ok].std() > 0.05:
                            ratios[g][1].append(_slope(xg[ok], y[ok]) / _slope(x[ok], y[ok]))
                    if calm.sum() < CALM_MIN:
                        continue
                    fits = {}
                    for c in combos:
                        a = np.column_stack([st["angles"][calm] if f == "pose" else st[f][calm][:, None] for f in c]
                                            + [np.ones((int(calm.sum()), 1))])
                        b = np.linalg.lstsq(a, x[calm], rcond=None)[0]
                        fits[c] = (1.0 - float(np.var(x[calm] - a @ b) / np.var(x[calm])), b[:-1])
                    per.append((_robust(x[calm]), fits))
                    log(f"  {label:<16s} {'LR'[side]}  spread {per[-1][0]:.3f}  " + "  ".join(
                        f"{r2:.2f} {np.round(b, 2).tolist()}" for r2, b in fits.values()))
                if per:
                    rows[label] = per
        for g, (calm_r, slope_r) in ratios.items():
            gain = float(np.mean(slope_r))
            log(f"  lip gap share {g:.2f}: smiling runs' slope x{gain:.3f} (min {min(slope_r):.2f}), calm spread "
                f"per unit of that gain x{np.mean(calm_r) / gain:.2f} (per run and side "
                f"{min(calm_r) / gain:.2f}-{max(calm_r) / gain:.2f})")
        out[config] = rows
    return out


def _running_mean(v: np.ndarray, window: int = 600, least: int = 30) -> np.ndarray:
    """Per frame the mean of the finite values of the ``window`` frames before it once
    ``least`` are in (the frame's own value before: nothing taken off)."""
    out = v.copy()
    for k in range(len(v)):
        prev = v[max(0, k - window):k]
        prev = prev[np.isfinite(prev)]
        if prev.size >= least:
            out[k] = prev.mean()
    return out


def _robust(v: np.ndarray) -> float:
    return float(1.4826 * np.median(np.abs(v - np.median(v))))


def main(clips: list[Clip], quick: bool = False) -> None:
    """``bench.fidelity --smile-snr``: the per-run lines, the summary, then the pipeline's
    states on the calm frames (``quick``: dlib only)."""
    configs = ("default",) if quick else ("default", "mp-aus")
    table = snr_table(clips, configs)
    summary(table)
    calm_shares(clips, configs)
