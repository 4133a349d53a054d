"""Where a webcam frame's time goes, stage by stage, inside the tracking process and
across the process hop (issue 11: the capture -> subscriber p95).

``python -m bench.hop [--quick] [--seconds S] [--codec]``

``--codec``: only the sample message's encode and decode, pickle against packed.

The webcam source runs isolated exactly as in the daemon (:class:`IsolatedSource`, its
own spawned process, the 640x480 carphone clip looping as a 30 fps camera, see
bench.latency), but as :class:`TimedWebcam`, a subclass that times each stage of every
frame in the child: the wake-up of the processing thread after the grabber published the
frame, the grey conversion, detection (full frame) and verification (crop) when they run,
the 68-point fit(s), the pupil finder, the rest of the retarget, the sample's build, and
``pickle.dumps`` of the message.  The times ride in the sample's ``extra["stages"]``; this
process (standing for the daemon) takes the receive time of each sample, so the hop
push -> the daemon's reader has it (pickle, pipe, wake-up, unpickle) is measured on the
same frames.  Per stage: median, p95, p99 over all frames, and over the frames with and
without a detection.  The instrumentation wraps methods of the instances in the child
only; nothing in faced is changed.
"""

from __future__ import annotations

import dataclasses
import gc
import pickle
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from bench._util import header
from faced.sources.webcam import WebcamSource

__all__ = ["TimedWebcam", "main", "run"]


def _timed(fn: Any, key: str, acc: dict[str, float]) -> Any:
    def wrapper(*a: Any, **k: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return fn(*a, **k)
        finally:
            acc[key] = acc.get(key, 0.0) + (time.perf_counter() - t0) * 1e3
            acc[key + "_n"] = acc.get(key + "_n", 0.0) + 1
    return wrapper


class _Cv2Proxy:
    """cv2 with a timed ``cvtColor`` (the tracker's grey conversion)."""

    def __init__(self, cv2: Any, acc: dict[str, float]) -> None:
        self._cv2 = cv2
        self.cvtColor = _timed(cv2.cvtColor, "grey", acc)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._cv2, name)


class TimedWebcam(WebcamSource):
    """WebcamSource with per-stage timings in ``extra["stages"]`` (module doc)."""

    _acc: dict[str, float]
    _wrapped = False

    def _process(self, image: np.ndarray | None, t: float, index: int) -> None:
        if not hasattr(self, "_gc"):
            self._gc: list = []
            self._gc_t = [0.0]

            def on_gc(phase: str, info: dict) -> None:
                if phase == "start":
                    self._gc_t[0] = time.perf_counter()
                else:
                    self._gc.append((info["generation"], (time.perf_counter() - self._gc_t[0]) * 1e3))
            gc.callbacks.append(on_gc)
        self._acc = {"wait": (time.monotonic() - t) * 1e3}
        self._t0 = time.perf_counter()
        tr: Any = self._tracker
        if tr is not None and not self._wrapped:
            self._wrapped = True
            tr._cv2 = _Cv2Proxy(tr._cv2, self._acc_ref)
            for name in ("_detect", "_verify", "_fit"):
                setattr(tr, name, _timed(getattr(tr, name), name[1:], self._acc_ref))
            rt = self._retargeter
            rt.update = _timed(rt.update, "retarget", self._acc_ref)
            from faced.retarget.gaze import PupilFinder
            PupilFinder.find = _timed(PupilFinder.find, "pupil", self._acc_ref)  # type: ignore[method-assign]
            self._track_fn = tr.track
            tr.track = _timed(tr.track, "track", self._acc_ref)
        self._acc_ref.clear()
        super()._process(image, t, index)

    @property
    def _acc_ref(self) -> dict[str, float]:
        d = self.__dict__.get("_shared")
        if d is None:
            d = self.__dict__["_shared"] = {}
        return d

    def _sample(self, res: Any, t: float, index: int) -> Any:
        t1 = time.perf_counter()
        s = super()._sample(res, t, index)
        stages = dict(self._acc_ref)
        stages["wait"] = self._acc["wait"]
        stages["sample"] = (time.perf_counter() - t1) * 1e3
        stages["process"] = (time.perf_counter() - self._t0) * 1e3
        c0 = time.perf_counter()
        pickle.dumps(("sample", s.values, s.mask, s.t, s.confidence, s.extra), pickle.HIGHEST_PROTOCOL)
        stages["pickle"] = (time.perf_counter() - c0) * 1e3
        if index % 8 == 0:        # the child sends its health every 0.25 s: time about as often
            t2 = time.perf_counter()
            self.health()
            stages["health_call"] = (time.perf_counter() - t2) * 1e3
        gcs, self._gc[:] = list(self._gc), []
        for g in (0, 1, 2):
            stages[f"gc{g}"] = sum(d for gg, d in gcs if gg == g)
            stages[f"gc{g}_n"] = float(sum(1 for gg, _ in gcs if gg == g))
        s.extra["stages"] = stages
        s.extra["t_push"] = time.monotonic()
        return s


def run(seconds: float, video: Path, tmp: Path) -> list[dict]:
    from faced.runtime.isolated import IsolatedSource
    from faced.sources.base import SourceContext
    from faced.sources.webcam import WebcamOptions

    o = WebcamOptions(video=str(video), loop=True)
    nt = dataclasses.replace(o.retarget.neutral, path=str(tmp / "n.npz"), load_at_start=False,
                             save_on_capture=False)
    o = dataclasses.replace(o, retarget=dataclasses.replace(o.retarget, neutral=nt))
    rows: list[dict] = []
    lock = threading.Lock()

    class Receiver(IsolatedSource):
        def _push(self, sample: Any) -> None:
            now = time.monotonic()
            ex = sample.extra
            if "stages" in ex:
                with lock:
                    rows.append({**ex["stages"], "hop": (now - ex["t_push"]) * 1e3,
                                 "total": (now - ex["capture_mono"]) * 1e3})
            super()._push(sample)

    src = Receiver(TimedWebcam, "webcam", o, SourceContext())
    src.start()
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and len(rows) < 30:
            time.sleep(0.2)
        with lock:
            rows.clear()
        time.sleep(seconds)
        with lock:
            out = list(rows)
    finally:
        src.stop()
    return out


def bench_codec(video: Path, n: int = 2000) -> None:
    """pickle of the sample tuple (the former message) against the packed message, on
    real webcam samples: the child's encode and the daemon's decode, per sample."""
    from faced.runtime import isolated
    from faced.sources.base import SourceContext
    from faced.sources.webcam import WebcamOptions

    if not hasattr(isolated, "SamplePacker"):
        print("codec: this faced has no packed sample message")
        return
    got: list = []
    box: dict = {}
    src = box["s"] = WebcamSource("webcam", WebcamOptions(video=str(video), realtime=False, every_frame=True),
                                  SourceContext(notify=lambda name: got.append(box["s"]._latest)))
    src.start()
    deadline = time.monotonic() + 60
    while len(got) < 60 and time.monotonic() < deadline:
        time.sleep(0.05)
    src.stop()
    samples = [s for s in got[:60] if s.extra.get("face")] or got[:60]
    packer, unpacker = isolated.SamplePacker(), isolated.SampleUnpacker()
    res: dict[str, list[float]] = {"pickle.dumps": [], "pickle.loads + Sample": [], "pack": [], "unpack": []}
    for i in range(n):
        s = samples[i % len(samples)]
        t0 = time.perf_counter()
        b = pickle.dumps(("sample", s.values, s.mask, s.t, s.confidence, s.extra), pickle.HIGHEST_PROTOCOL)
        t1 = time.perf_counter()
        _, v, m, t, c, e = pickle.loads(b)
        isolated.Sample(v, m, t, c, e)
        t2 = time.perf_counter()
        d = packer.pack(s)
        assert d is not None
        t3 = time.perf_counter()
        if packer.layout is not None:
            unpacker.set_layout(*packer.layout)
            packer.layout = None
        t4 = time.perf_counter()
        unpacker.unpack(d)
        t5 = time.perf_counter()
        for k, x in zip(res, (t1 - t0, t2 - t1, t3 - t2, t5 - t4)):
            res[k].append(x * 1e6)
    print(f"codec on {len(samples)} real webcam samples x {n}: pickled {len(b)} bytes, packed {len(d or b'')} bytes")
    for k, xs in res.items():
        a = np.asarray(xs)
        print(f"  {k:<22} median {np.median(a):6.1f}  p99 {np.percentile(a, 99):6.1f} us")


def _line(name: str, xs: list[float]) -> str:
    if not xs:
        return f"  {name:<12} -"
    a = np.asarray(xs)
    return (f"  {name:<12} n {len(a):4d}  median {np.median(a):6.3f}  p95 {np.percentile(a, 95):6.3f}  "
            f"p99 {np.percentile(a, 99):6.3f}  max {a.max():6.3f} ms")


def report(rows: list[dict]) -> None:
    keys = ["wait", "grey", "detect", "verify", "fit", "track", "pupil", "retarget", "sample", "process",
            "pickle", "health_call", "gc0", "gc1", "gc2", "hop", "total"]
    det = [r for r in rows if r.get("detect_n") or r.get("verify_n")]
    print(f"frames {len(rows)}; with a detection or verification {len(det)} "
          f"(full-frame detections {sum(1 for r in rows if r.get('detect_n'))}, "
          f"fits per frame max {max((r.get('fit_n', 0) for r in rows), default=0):.0f})")
    for g in (0, 1, 2):
        ns = [r.get(f"gc{g}_n", 0) for r in rows]
        ds = [r[f"gc{g}"] for r in rows if r.get(f"gc{g}_n")]
        print(f"gc generation {g}: {sum(ns):.0f} collections in the child; per frame that had one: "
              f"median {np.median(ds) if ds else 0:.3f} max {max(ds) if ds else 0:.3f} ms")
    for label, sel in (("all frames", rows), ("frames with a detection/verification", det),
                       ("frames without", [r for r in rows if r not in det])):
        print(label + ":")
        for k in keys:
            print(_line(k, [r[k] for r in sel if k in r]))
    tot = np.asarray([r["total"] for r in rows])
    if len(tot):
        slow = [r for r in rows if r["total"] >= np.percentile(tot, 95)]
        print(f"the slowest 5 % ({len(slow)} frames, total >= {np.percentile(tot, 95):.2f} ms), mean per stage:")
        for k in ("wait", "track", "detect", "verify", "fit", "retarget", "hop", "total"):
            v = [r.get(k, 0.0) for r in slow]
            print(f"  {k:<10} {np.mean(v):6.3f} ms")


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    seconds = 8.0 if "--quick" in argv else 20.0
    if "--seconds" in argv:
        seconds = float(argv[argv.index("--seconds") + 1])
    from bench.latency import make_video

    header("bench.hop " + " ".join(argv))
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        video = make_video(tmp)
        if "--codec" in argv:
            bench_codec(video)
            return
        rows = run(seconds, video, tmp)
    report(rows)


if __name__ == "__main__":
    main()
