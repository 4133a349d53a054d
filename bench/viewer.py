"""Viewer and export benchmarks: ``python -m bench.viewer [--quick]``.

1. The web viewer in headless Chromium (Debian chromium, SwiftShader WebGL) fed by a real
   daemon at 60 Hz through ``faced view``: render frame rate, frames received per second,
   and end-to-end latency from the daemon's publish time (frame ``t``) to the morph being
   applied in the page (WebSocket message handled) and to the first render showing it.
   Latencies are measured in the page (same machine clock as the daemon).
2. Export of a 10-minute take at 60 Hz (36 000 frames): reading the JSON lines, building
   the glTF animation on the reference head, writing the CSV; time and file sizes.
"""

from __future__ import annotations

import io
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench._util import fmt, machine, summary

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "viewer"))  # viewer_testlib


def bench_page(seconds: float, scale: str | None, glb: str | None = None, label: str = "") -> dict:
    from faced.testing import DaemonProcess
    from faced.viewer.headless import browser_page
    from viewer_testlib import viewer_process

    with DaemonProcess() as d:           # default sources: idle motion keeps every frame different
        with viewer_process(d.zmq_endpoint, glb=glb) as (url, _proc):
            with browser_page(1000, 700) as page:
                page.goto(url + (f"?scale={scale}" if scale else ""))
                page.wait_for_function("window.faced && window.faced.ready && window.faced.character "
                                       "&& window.faced.applied > 5", timeout=120_000)
                page.wait_for_timeout(2000)
                page.evaluate("faced.latencies.length = 0; faced.appliedLatencies.length = 0;"
                              "faced._t0 = performance.now(); faced._r0 = faced.rendered; faced._f0 = faced.frames;")
                page.wait_for_timeout(seconds * 1000)
                r = page.evaluate("""() => { const f = faced, dt = (performance.now() - f._t0) / 1000;
                    return {fps: (f.rendered - f._r0) / dt, frames_per_s: (f.frames - f._f0) / dt,
                            applied: f.appliedLatencies.slice(), shown: f.latencies.slice(),
                            renderer: f.softwareRenderer, canvas: [document.getElementById('view').width,
                                                                   document.getElementById('view').height]}; }""")
    r["label"] = label
    return r


def bench_bridge(seconds: float) -> list[float]:
    """Publish -> WebSocket message received by a Python client (the bridge alone)."""
    from websockets.sync.client import connect

    from faced.testing import DaemonProcess
    from viewer_testlib import viewer_process

    out = []
    with DaemonProcess() as d, viewer_process(d.zmq_endpoint) as (url, _proc):
        with connect(url.replace("http", "ws") + "ws") as ws:
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                try:
                    msg = json.loads(ws.recv(timeout=1))
                except TimeoutError:
                    continue
                if msg.get("type") == "frame":
                    out.append(time.time() - msg["t"])
    return out[30:]


def synth_take_lines(n: int, rate: float = 60.0):
    from faced.channels import ARKIT_NAMES, euler_to_quat
    from faced.export.take import header

    yield json.dumps(header("tcp://127.0.0.1:5570", 1.7e9, "bench", 1)) + "\n"
    rng = np.random.default_rng(1)
    phase = rng.uniform(0, 2 * math.pi, len(ARKIT_NAMES))
    for i in range(n):
        t = 1.7e9 + i / rate
        w = 0.5 + 0.5 * np.sin(i / 40.0 + phase)
        yaw, pitch, roll = 15 * math.sin(i / 90), 5 * math.sin(i / 70), 3 * math.sin(i / 110)
        frame = {"v": 1, "seq": i, "t": t, "weights": dict(zip(ARKIT_NAMES, w.round(5).tolist())),
                 "head": {"yaw": yaw, "pitch": pitch, "roll": roll, "quat": list(euler_to_quat(yaw, pitch, roll))},
                 "sources": {"regions": {"mouth": "webcam"}, "alpha": {"webcam": 1.0}}}
        yield json.dumps({"recv": t + 0.0005, "frame": frame}, separators=(",", ":")) + "\n"


def bench_export(minutes: float) -> dict:
    from faced.character import build_head
    from faced.export import export_animation, read_take, write_csv

    n = int(minutes * 60 * 60)
    with tempfile.TemporaryDirectory() as tmp:
        take_path = Path(tmp) / "take.jsonl"
        with open(take_path, "w") as f:
            f.writelines(synth_take_lines(n))
        head = build_head()
        t0 = time.perf_counter()
        with open(take_path) as f:
            take, stop = read_take(f)
        t1 = time.perf_counter()
        data, report = export_animation(take, head)
        t2 = time.perf_counter()
        buf = io.StringIO()
        write_csv(take, buf)
        t3 = time.perf_counter()
        out = Path(tmp) / "take.glb"
        out.write_bytes(data)
        from viewer_testlib import validate
        v0 = time.perf_counter()
        rep = validate(out)
        v1 = time.perf_counter()
        return {"frames": take.n, "take_mb": take_path.stat().st_size / 2 ** 20,
                "read_s": t1 - t0, "export_s": t2 - t1, "csv_s": t3 - t2,
                "glb_mb": len(data) / 2 ** 20, "head_mb": len(head) / 2 ** 20, "csv_mb": len(buf.getvalue()) / 2 ** 20,
                "validator_errors": rep["errors"], "validate_s": v1 - v0, "stop": str(stop) if stop else None}


def main(args: list[str]) -> None:
    quick = "--quick" in args
    print(machine())
    print(f"command: {sys.executable} -m bench.viewer {' '.join(args)}".rstrip())
    seconds = 5 if quick else 15
    runs = [bench_page(seconds, None, label="reference head, software GL default (half-res canvas)"),
            bench_page(seconds, "1", label="reference head, full-res canvas (?scale=1)")]
    for r in runs:
        print(f"viewer: {r['label']}: renderer {r['renderer']!r}, canvas {r['canvas'][0]}x{r['canvas'][1]}")
        print(f"  render {r['fps']:.1f} fps, frames received {r['frames_per_s']:.1f}/s")
        if r["applied"]:
            print("  " + fmt(summary(r["applied"], 1e3, "publish -> morph applied in page"), "ms"))
        if r["shown"]:
            print("  " + fmt(summary(r["shown"], 1e3, "publish -> first render showing it"), "ms"))
    print("  " + fmt(summary(bench_bridge(seconds), 1e3, "bridge alone: publish -> WebSocket client"), "ms"))
    e = bench_export(1 if quick else 10)
    print(f"export: {e['frames']} frames ({e['frames'] / 3600:.1f} min at 60 Hz), take {e['take_mb']:.1f} MiB")
    print(f"  read take {e['read_s']:.2f} s, build glTF animation {e['export_s']:.2f} s, CSV {e['csv_s']:.2f} s")
    print(f"  take.glb {e['glb_mb']:.1f} MiB (head {e['head_mb']:.1f} MiB + animation), CSV {e['csv_mb']:.1f} MiB; "
          f"validator errors {e['validator_errors']} ({e['validate_s']:.1f} s)")


if __name__ == "__main__":
    main(sys.argv[1:])
