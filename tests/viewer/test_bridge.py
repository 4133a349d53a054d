"""`faced view` as a real process: HTTP files, and frames from a ZeroMQ PUB we own forwarded
over its WebSocket; bad messages are counted, a restarted publisher is picked up again."""

from __future__ import annotations

import json
import time
import urllib.error
import urllib.request

import msgpack
import pytest
import zmq
from websockets.sync.client import connect

from faced.character import build_head
from viewer_testlib import free_port, viewer_process


def frame(seq: int, jaw: float = 0.25) -> list[bytes]:
    body = {"v": 1, "seq": seq, "t": time.time(), "weights": {"jawOpen": jaw, "eyeBlinkLeft": 0.5},
            "head": {"yaw": 5.0, "pitch": 0.0, "roll": 0.0, "quat": [0, 0.0436, 0, 0.999]},
            "sources": {"regions": {"jaw": "constant"}, "alpha": {"constant": 1.0}},
            "extra": {"rig": {"rig": "emotions", "point": [0.2, 0.3], "influence": {"happy": 0.7, "neutral": 0.3}}}}
    return [b"frame", msgpack.packb(body)]


class Pub:
    def __init__(self, port: int) -> None:
        self.port = port
        self.sock = None

    def bind(self) -> Pub:
        self.sock = zmq.Context.instance().socket(zmq.PUB)
        self.sock.setsockopt(zmq.LINGER, 0)
        self.sock.bind(f"tcp://127.0.0.1:{self.port}")
        return self

    def close(self) -> None:
        if self.sock is not None:
            self.sock.close(0)
            self.sock = None


@pytest.fixture
def pub():
    p = Pub(free_port()).bind()
    try:
        yield p
    finally:
        p.close()


def get(url: str) -> tuple[int, bytes, str]:
    try:
        with urllib.request.urlopen(url, timeout=10) as r:
            return r.status, r.read(), r.headers.get("Content-Type", "")
    except urllib.error.HTTPError as err:
        return err.code, err.read(), ""


def recv_type(ws, kind: str, timeout: float = 10.0, pub=None, seq0: int = 0, pred=lambda m: True):
    """The next message of ``kind``; keeps publishing frames meanwhile when ``pub`` is given."""
    deadline = time.monotonic() + timeout
    seq = seq0
    while time.monotonic() < deadline:
        if pub is not None and pub.sock is not None:
            pub.sock.send_multipart(frame(seq))
            seq += 1
        try:
            msg = json.loads(ws.recv(timeout=0.05))
        except TimeoutError:
            continue
        if msg.get("type") == kind and pred(msg):
            return msg
    raise AssertionError(f"no {kind!r} message within {timeout} s")


def test_http_files(pub, tmp_path):
    cache = tmp_path / "cache"
    with viewer_process(f"tcp://127.0.0.1:{pub.port}", env={"XDG_CACHE_HOME": str(cache)}) as (url, _proc):
        made = list((cache / "faced").glob("head-*.glb"))       # generated on the fly, cached
        assert len(made) == 1 and made[0].read_bytes() == build_head()
        status, body, ctype = get(url)
        assert status == 200 and b"faced viewer" in body and ctype.startswith("text/html")
        status, body, ctype = get(url + "vendor/three/build/three.module.js")
        assert status == 200 and ctype.startswith("text/javascript") and b"WebGLRenderer" in body
        status, body, _ = get(url + "vendor/three/examples/jsm/loaders/GLTFLoader.js")
        assert status == 200 and b"GLTFLoader" in body
        status, body, ctype = get(url + "character.glb")
        assert status == 200 and body == build_head() and ctype == "model/gltf-binary"
        config = json.loads(get(url + "config.json")[1])
        assert config["profile"]["name"] == "arkit" and config["zmq"].endswith(str(pub.port))
        for bad in ("vendor/three/package.json", "js/../../../../etc/passwd", "tools/validate.mjs",
                    "vendor/three/build/../../../package.json", "nothing.html"):
            assert get(url + bad)[0] == 404, bad


def test_frames_are_forwarded_and_bad_messages_counted(pub):
    with viewer_process(f"tcp://127.0.0.1:{pub.port}") as (url, proc):
        with connect(url.replace("http", "ws") + "ws") as ws:
            hello = json.loads(ws.recv(timeout=10))
            assert hello["type"] == "bridge" and hello["daemon"] is False
            rig = recv_type(ws, "rig", pub=pub)          # the rig's layout, loaded by name
            assert rig["name"] == "emotions" and "happy" in rig["sites"] and len(rig["bounds"]) == 4
            msg = recv_type(ws, "frame", pub=pub)
            assert msg["weights"]["jawOpen"] == 0.25 and msg["head"]["yaw"] == 5.0
            assert msg["sources"]["regions"]["jaw"] == "constant"
            assert msg["extra"]["rig"]["influence"]["happy"] == 0.7
            # garbage on the stream: counted, the bridge keeps going
            for payload in ([b"frame", b"\xc1\xc1"], [b"frame", msgpack.packb([1, 2])],
                            [b"frame", msgpack.packb({"v": 1, "weights": "x"})],
                            [b"frame", msgpack.packb({"v": 99, "weights": {}})], [b"frame"]):
                pub.sock.send_multipart(payload)
            msg = recv_type(ws, "frame", pub=pub, seq0=1000, pred=lambda m: m["seq"] >= 1000)
            assert proc.poll() is None
            stats = json.loads(get(url + "stats.json")[1])
            assert stats["counters"]["bad_messages"] == 5
            assert stats["counters"]["frames"] >= 2


def test_publisher_restart_is_survived(pub):
    with viewer_process(f"tcp://127.0.0.1:{pub.port}") as (url, _proc):
        with connect(url.replace("http", "ws") + "ws") as ws:
            recv_type(ws, "frame", pub=pub)
            pub.close()                                   # the daemon goes away
            gone = recv_type(ws, "bridge", timeout=10, pred=lambda m: m["daemon"] is False)
            assert gone["daemon"] is False
            pub.bind()                                    # and comes back on the same port
            back = recv_type(ws, "bridge", timeout=15, pub=pub, pred=lambda m: m["daemon"] is True)
            assert back["daemon"] is True
            msg = recv_type(ws, "frame", pub=pub, seq0=5000, pred=lambda m: m["seq"] >= 5000)
            assert msg["weights"]["jawOpen"] == 0.25


def test_bad_arguments_fail_clearly(tmp_path):
    import subprocess
    import sys
    missing = tmp_path / "nope.glb"
    proc = subprocess.run([sys.executable, "-m", "faced", "view", "--glb", str(missing), "--port", "0"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "nope.glb" in proc.stderr and "no such file" in proc.stderr
    proc = subprocess.run([sys.executable, "-m", "faced", "view", "--profile", "klingon", "--port", "0"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "klingon" in proc.stderr


def test_busy_port_is_reported(tmp_path):
    import socket
    import subprocess
    import sys
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        proc = subprocess.run([sys.executable, "-m", "faced", "view", "--port", str(port)],
                              capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and f"--port: got {port}" in proc.stderr and "free port" in proc.stderr
