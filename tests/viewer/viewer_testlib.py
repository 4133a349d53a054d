"""Shared helpers of the viewer tests: the Khronos validator, processes, small glbs."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
import urllib.request
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from faced.channels import ARKIT_NAMES, euler_to_quat
from faced.character.glb import ARRAY_BUFFER, GltfBuilder
from faced.export.take import header
from faced.testing import die_with_parent, end_process

ROOT = Path(__file__).resolve().parents[2]
WEB = ROOT / "clients" / "web"
ARTIFACTS = ROOT / "artifacts" / "viewer"


def validate(path: Path) -> dict:
    """Run the Khronos glTF validator (npm gltf-validator) on a file; its report summary."""
    proc = subprocess.run(["node", str(WEB / "tools" / "validate.mjs"), str(path)],
                          capture_output=True, text=True, timeout=300)
    if not proc.stdout.strip():
        raise RuntimeError(f"validator printed nothing: {proc.stderr}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def free_port() -> int:
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def viewer_process(zmq: str, glb: str | None = None, port: int | None = None, env: dict | None = None,
                   args: tuple[str, ...] = ()):
    """``faced view`` as a real child process on a free port; ended by PID on exit."""
    port = port or free_port()
    extra = args
    args = [sys.executable, "-m", "faced", "view", "--port", str(port), "--zmq", zmq]
    if glb:
        args += ["--glb", str(glb)]
    args += list(extra)
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            env={**os.environ, **(env or {})}, start_new_session=True,
                            preexec_fn=die_with_parent())
    try:
        url = f"http://127.0.0.1:{port}/"
        deadline = time.monotonic() + 120
        while True:
            if proc.poll() is not None:
                raise RuntimeError(f"faced view exited {proc.returncode}: {proc.stdout.read().decode()}")
            try:
                urllib.request.urlopen(url + "config.json", timeout=1).read()
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)
        yield url, proc
    finally:
        end_process(proc, timeout=10)
        if proc.stdout:
            proc.stdout.close()


def tiny_glb(target_names: list[str] | None, node_name: str = "Thing") -> bytes:
    """A one-triangle glb, with morph targets of the given names (None: no targets)."""
    b = GltfBuilder()
    pos = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]], dtype=np.float32)
    prim = {"attributes": {"POSITION": b.add_accessor(pos, target=ARRAY_BUFFER, minmax=True)}}
    mesh = {"name": "Tiny", "primitives": [prim]}
    if target_names:
        prim["targets"] = [{"POSITION": b.add_sparse_vec3(np.array([[0, 0, 0.01 * (i + 1)]] * 3), True)}
                           for i in range(len(target_names))]
        mesh["extras"] = {"targetNames": target_names}
    m = b.add("meshes", mesh)
    n = b.add("nodes", {"name": node_name, "mesh": m})
    b.add("scenes", {"nodes": [n]})
    b.doc["scene"] = 0
    return b.to_glb()


def make_take_lines(n: int = 120, rate: float = 60.0, gaze: bool = False) -> list[str]:
    lines = [json.dumps(header("tcp://127.0.0.1:5570", 1000.0, "test", 1))]
    for i in range(n):
        t = 1000.0 + i / rate
        w = {name: 0.0 for name in ARKIT_NAMES}
        w["jawOpen"] = 0.5 + 0.5 * math.sin(i / 10)
        w["eyeBlinkLeft"] = i / (n - 1)
        yaw, pitch, roll = 20 * math.sin(i / 15), 5.0, -3.0
        frame = {"v": 1, "seq": i, "t": t, "weights": w,
                 "head": {"yaw": yaw, "pitch": pitch, "roll": roll, "quat": list(euler_to_quat(yaw, pitch, roll))},
                 "sources": {"regions": {}, "alpha": {}}}
        if gaze:
            frame["gaze"] = {"left": {"yaw": 10.0, "pitch": -5.0}, "right": {"yaw": 12.0, "pitch": -5.0}}
        lines.append(json.dumps({"recv": t + 0.001, "frame": frame}))
    return lines
