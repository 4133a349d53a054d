"""Engine clients: Live Link sink cost on the tick loop, and the VMC decoders' cost per
frame in the Unity package's C# core (mono) and the Godot 3 GDScript port.

Run: ``.venv/bin/python -m bench.engines [--quick]``.  Needs mcs/mono and godot3-server
(requirements/apt/engines.txt) for the client rows; they are skipped with a note when a
tool is missing.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench._util import fmt, machine, summary
from faced import channels
from faced.core.frame import FusedFrame
from faced.schema import build
from faced.sinks.livelink import LiveLinkOptions, LiveLinkSink
from faced.wire.livelink import LiveLinkEncoder, frame_time

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "protocol" / "golden" / "vmc_arkit.bin"


def _frame(i: int) -> FusedFrame:
    rng = np.random.default_rng(i)
    values = np.zeros(channels.N_CHANNELS)
    values[:channels.N_ARKIT] = rng.random(channels.N_ARKIT)
    values[channels.HEAD_SLICE] = rng.uniform(-20, 20, 3)
    return FusedFrame(i, time.time(), time.monotonic(), values, np.ones(channels.N_CHANNELS, bool), {}, {})


def bench_livelink(n: int) -> list[dict]:
    enc = LiveLinkEncoder()
    frames = [_frame(i) for i in range(64)]
    encode = []
    for i in range(n):
        f = frames[i % 64]
        t0 = time.perf_counter()
        enc.encode(f.values, frame_time(45296.25 + i / 60), f.gaze_known)
        encode.append(time.perf_counter() - t0)
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.setblocking(False)
    sink = LiveLinkSink("bench", build(LiveLinkOptions, {"targets": [f"127.0.0.1:{rx.getsockname()[1]}"]}))
    sink.open()
    send = []
    try:
        for i in range(n):
            f = frames[i % 64]
            t0 = time.perf_counter()
            sink.send(f)
            send.append(time.perf_counter() - t0)
            if i % 32 == 0:
                try:
                    while True:
                        rx.recv(2048)
                except BlockingIOError:
                    pass
    finally:
        sink.close()
        rx.close()
    return [summary(encode, name="livelink encode (61 curves, 280 B)"),
            summary(send, name="livelink sink.send (encode + sendto)")]


def bench_csharp(n: int) -> dict | str:
    mcs, mono = shutil.which("mcs"), shutil.which("mono")
    if not (mcs and mono):
        return "C#: mcs/mono not installed (apt mono-mcs)"
    with tempfile.TemporaryDirectory() as tmp:
        exe = Path(tmp) / "cli.exe"
        core = sorted((ROOT / "clients/unity/com.faced.receiver/Runtime/Core").glob("*.cs"))
        subprocess.run([mcs, "-optimize+", "-langversion:7.2", f"-out:{exe}",
                        str(ROOT / "clients/unity/tests/FacedCoreCli.cs"), *map(str, core)],
                       check=True, capture_output=True)
        out = subprocess.run([mono, str(exe), "bench", str(GOLDEN), str(n)], check=True,
                             capture_output=True, text=True).stdout
    return json.loads(out.splitlines()[-1])


def bench_godot3(n: int) -> dict | str:
    godot = shutil.which("godot3-server")
    if not godot:
        return "Godot 3: godot3-server not installed"
    res = subprocess.run([godot, "--script", "tests/decode.gd", "--", "--bench", str(n), str(GOLDEN)],
                         cwd=ROOT / "clients/godot3", capture_output=True, text=True, check=True,
                         env={**os.environ, "LANG": "en_US.UTF-8"})
    return json.loads(next(line for line in res.stdout.splitlines() if line.startswith("{")))


def main(args: list[str]) -> None:
    quick = "--quick" in args
    n = 2000 if quick else 20000
    print(machine())
    print(f"command: {sys.executable} -m bench.engines {' '.join(args)}".rstrip())
    for s in bench_livelink(n):
        print(fmt(s))
    for label, result in (("C# OscParser+VmcFrameAssembler (mono)", bench_csharp(n)),
                          ("GDScript 3 osc_reader+vmc_state", bench_godot3(max(100, n // 40)))):
        if isinstance(result, str):
            print(result)
        else:
            name = f"{label} ({result['bytes']} B bundle)"
            print(f"{name:<44s} median {result['median_us']:9.2f} us  "
                  f"p99 {result['p99_us']:9.2f} us  (n={result['n']})")


if __name__ == "__main__":
    main(sys.argv[1:])
