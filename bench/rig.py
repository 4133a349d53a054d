"""Face rig benchmarks: natural-neighbour queries, grid rebuilds, grid-vs-exact error,
HID report decoding and HID report -> published frame latency.

    .venv/bin/python -m bench.rig [--quick]

1. Query time with the 11 sites of the emotions rig: grid (64 x 64; the C query and the
   Python query it stands in front of, faced/core/_grid_kernel.py) and exact, random
   points over the whole domain (median, p99 in microseconds), with the calibration op
   (one numpy add of 59 floats, timed the same way) of the same run.
2. Grid rebuild time at 32, 64, 128 (what rig.expression.add/move/remove costs).
3. Grid-versus-exact weight error at 32, 64, 128, 256 over 20000 random points: max and
   mean absolute error per weight.
4. One HID report through the seam (decode + stick + point), per profile.
5. A real engine and tick loop at 60 Hz publishing on ZeroMQ, a subscriber on loopback:
   time from ``feed_report`` (what the hidapi read thread calls) to the first received
   frame that shows the new point.  The budget is one tick (16.7 ms) plus transport.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from bench._util import calibration, fmt, machine, summary


def _rig_sites() -> np.ndarray:
    from faced.core.rig import load_rig

    return np.array([e.position for e in load_rig("emotions", method="exact").expressions])


def bench_queries(n: int) -> list[dict]:
    from faced.core.natural_neighbour import NaturalNeighbours

    sites = _rig_sites()
    pts = np.random.default_rng(1).uniform(-1, 1, size=(n, 2))
    out = []
    for method in ("grid", "grid-python", "exact"):
        if method == "grid-python":                  # the Python query the C one stands in front of
            os.environ["FACED_RIG_KERNEL"] = "python"
        nn = NaturalNeighbours(sites, method="exact" if method == "exact" else "grid", resolution=64)
        os.environ.pop("FACED_RIG_KERNEL", None)
        for x, y in pts[:200]:
            nn.weights(x, y)
        ts = []
        for x, y in pts:
            t0 = time.perf_counter()
            nn.weights(x, y)
            ts.append(time.perf_counter() - t0)
        kind = {"grid": " (64x64, C)", "grid-python": " (64x64, Python)"}.get(method, "")
        out.append(summary(ts, 1e6, f"{method.split('-')[0]} query, {len(sites)} sites{kind}"))
        if method == "grid":
            out.append(calibration(n))
    return out


def bench_rebuild(reps: int) -> list[dict]:
    from faced.core.natural_neighbour import NaturalNeighbours

    sites = _rig_sites()
    out = []
    for res in (32, 64, 128):
        nn = NaturalNeighbours(sites, method="grid", resolution=res)
        ts = []
        for k in range(reps):
            t0 = time.perf_counter()
            nn.move_site(1, 0.0, 0.99 if k % 2 else 1.0)   # a change: the table is rebuilt
            ts.append(time.perf_counter() - t0)
        out.append(summary(ts, 1e3, f"grid rebuild {res}x{res}"))
    return out


def bench_error(n: int) -> list[tuple[int, float, float, float]]:
    from faced.core.natural_neighbour import NaturalNeighbours

    sites = _rig_sites()
    pts = np.random.default_rng(2).uniform(-1, 1, size=(n, 2))
    ref = NaturalNeighbours(sites).weights_many(pts)
    rows = []
    for res in (32, 64, 128, 256):
        g = NaturalNeighbours(sites, method="grid", resolution=res)
        err = np.abs(g.weights_many(pts) - ref)
        on_sites = max(float(np.abs(g.weights(*s) - np.eye(len(sites))[i]).max()) for i, s in enumerate(sites))
        rows.append((res, float(err.max()), float(err.mean()), on_sites))
    return rows


def bench_decode(n: int) -> list[dict]:
    from faced.devices.hid.profiles import make_decoder
    from faced.schema import build
    from faced.sources.rig import RigOptions, RigSource

    src = RigSource("rig", build(RigOptions, {"gamepad": "none"}))
    src.start()
    ds4 = bytearray(64)
    ds4[0], ds4[1:10] = 0x01, bytes([200, 60, 128, 128, 8, 0, 0, 0, 0])
    xbox = bytes([0x01]) + b"".join(v.to_bytes(2, "little") for v in (50000, 20000, 32768, 32768, 0, 0)) + bytes(4)
    out = []
    for profile, report in (("dualshock4", bytes(ds4)), ("xbox-bt", xbox)):
        dec = make_decoder(profile)
        ts = []
        for _ in range(n):
            t0 = time.perf_counter()
            src.feed_report(report, dec)
            ts.append(time.perf_counter() - t0)
        out.append(summary(ts, 1e6, f"feed_report {profile} (decode+point)"))
    src.stop()
    return out


def bench_latency(n: int, rate_hz: float = 60.0) -> dict:
    from faced import config
    from faced.client import Subscriber
    from faced.devices.hid.profiles import make_decoder
    from faced.runtime.engine import Engine
    from faced.runtime.loop import TickLoop
    from faced.testing import free_port, free_udp_port

    ep = f"tcp://127.0.0.1:{free_port()}"
    off = {"enabled": False}
    cfg = config.load(user={
        "daemon": {"rate_hz": rate_hz},
        "sinks": {"zmq": {"endpoints": [ep]}, "vmc": {"targets": [f"127.0.0.1:{free_udp_port()}"]}},
        "sources": {"rig": {"gamepad": "none", "dead_zone": 0.1, "outer": 1.0, "curve": 1.0},
                    "idle": off, "webcam": off, "lipsync": off, "external": off, "constant": off}})
    eng = Engine(cfg)
    eng.start()
    loop = TickLoop(eng.tick, rate_hz, stats=eng.loop_stats, fresh=eng.fresh, publish=cfg.daemon.publish,
                    max_rate_hz=cfg.daemon.max_rate_hz)
    eng.on_fresh = loop.notify  # as the daemon wires it
    loop.start()
    src = eng.sources["rig"]
    dec = make_decoder("dualshock4")
    rng = np.random.default_rng(3)
    lat, ticks = [], []
    try:
        with Subscriber(ep, ("frame",)) as sub:
            sub.next_frame(timeout=5)
            for k in range(n):
                lx = 255 if k % 2 == 0 else 0
                want = 1.0 if lx == 255 else -1.0
                r = bytearray(64)
                r[0], r[1:10] = 0x01, bytes([lx, 128, 128, 128, 8, 0, 0, 0, 0])
                time.sleep(rng.uniform(0.0, 1.0 / rate_hz))   # land anywhere within a tick
                sub.drain()
                t0 = time.perf_counter()
                seq0 = eng.seq                      # the last tick that ran before the report
                src.feed_report(bytes(r), dec)
                while True:
                    f = sub.next_frame(timeout=1.0)
                    if f is None:
                        raise RuntimeError("no frame within 1 s")
                    pt = f.get("extra", {}).get("rig", {}).get("point", [0, 0])
                    if abs(pt[0] - want) < 0.01:
                        lat.append(time.perf_counter() - t0)
                        ticks.append(f["seq"] - seq0)
                        break
    finally:
        loop.stop()
        eng.stop()
    s = summary(lat, 1e3, f"HID report -> received frame at {rate_hz:g} Hz")
    s["within_one_tick"] = float(np.mean(np.asarray(lat) <= 1.0 / rate_hz + 0.002))
    s["tick_ms"] = 1000.0 / rate_hz
    s["ticks"] = {int(k): int(v) for k, v in zip(*np.unique(ticks, return_counts=True))}
    return s


def main(argv: list[str]) -> None:
    quick = "--quick" in argv
    print("machine:", machine())
    print("command: .venv/bin/python -m bench.rig" + (" --quick" if quick else ""))
    queries = bench_queries(3000 if quick else 20000)
    for s in queries:
        print(fmt(s, "us"))
    med, cal, py = queries[0]["median"], queries[1]["median"], queries[2]["median"]
    print(f"target (issue 11): grid query <= 3 us median: {med:.2f} us at calibration {cal:.2f} us = "
          f"{med / cal:.1f} calibration ops: {'met' if med <= 3.0 else 'NOT met'} "
          f"(the Python query, same run: {py:.2f} us, {py / med:.1f}x)")
    for s in bench_rebuild(5 if quick else 15):
        print(fmt(s, "ms"))
    print("grid vs exact (weights):   resolution   max error   mean error   max error on a site")
    for res, mx, mean, on in bench_error(5000 if quick else 20000):
        print(f"{'':27s}{res:10d}   {mx:9.4f}   {mean:10.6f}   {on:10.2e}")
    for s in bench_decode(2000 if quick else 20000):
        print(fmt(s, "us"))
    s = bench_latency(60 if quick else 300)
    print(fmt(s, "ms") + f"  max {s['max']:.2f} ms; within one tick ({s['tick_ms']:.1f} ms) + 2 ms: "
          f"{100 * s['within_one_tick']:.1f} %")
    print(f"{'':44s} ticks from the report to its frame (1 = the next tick): {s['ticks']}")


if __name__ == "__main__":
    main(sys.argv[1:])
