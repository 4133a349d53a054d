"""The viewer decodes protocol/golden/ exactly: the bridge forwards the golden msgpack
frames as the same maps, and the page applies them to the character (morph influences,
head and eye rotations)."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
import zmq
from websockets.sync.client import connect

from faced.channels import euler_to_quat
from viewer_testlib import ROOT, free_port, viewer_process

GOLDEN = ROOT / "protocol" / "golden"
NAMES = ["zmq_frame", "zmq_frame_gaze"]


def golden(name: str) -> tuple[bytes, dict]:
    spec = json.loads((GOLDEN / f"{name}.json").read_text())
    return (GOLDEN / f"{name}.bin").read_bytes(), spec


@pytest.fixture
def publisher():
    port = free_port()
    sock = zmq.Context.instance().socket(zmq.PUB)
    sock.setsockopt(zmq.LINGER, 0)
    sock.bind(f"tcp://127.0.0.1:{port}")
    try:
        yield port, sock
    finally:
        sock.close(0)


@pytest.mark.parametrize("name", NAMES)
def test_bridge_forwards_golden_frames_unchanged(publisher, name):
    port, sock = publisher
    raw, spec = golden(name)
    with viewer_process(f"tcp://127.0.0.1:{port}") as (url, _p):
        with connect(url.replace("http", "ws") + "ws") as ws:
            deadline = time.monotonic() + 15
            while time.monotonic() < deadline:
                sock.send_multipart([spec["topic"].encode(), raw])
                try:
                    msg = json.loads(ws.recv(timeout=0.1))
                except TimeoutError:
                    continue
                if msg["type"] == "frame":
                    break
            else:
                pytest.fail("no frame forwarded")
    msg.pop("type")
    assert msg == spec["body"]


@pytest.mark.requires("chromium")
@pytest.mark.parametrize("name", NAMES)
def test_page_applies_golden_frames(publisher, name):
    from faced.viewer.headless import browser_page

    port, sock = publisher
    raw, spec = golden(name)
    body = spec["body"]
    with viewer_process(f"tcp://127.0.0.1:{port}") as (url, _p), browser_page(800, 600) as page:
        page.goto(url)
        page.wait_for_function("window.faced && window.faced.ready && window.faced.character", timeout=90_000)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            sock.send_multipart([b"frame", raw])
            if page.evaluate("(s) => !!window.faced.lastFrame && window.faced.renderedSeq === s", body["seq"]):
                break
            time.sleep(0.05)
        else:
            pytest.fail("the page did not apply the golden frame")
        got = page.evaluate("""() => {
            const ch = faced.character, out = {weights: {}, quat: {}};
            for (const m of ch.meshes) for (const [n, i] of Object.entries(m.morphTargetDictionary))
                out.weights[n] = Math.max(out.weights[n] || 0, m.morphTargetInfluences[i]);
            const q = (o) => [o.quaternion.x, o.quaternion.y, o.quaternion.z, o.quaternion.w];
            out.quat.head = q(ch.head); out.quat.left = q(ch.eyes.left); out.quat.right = q(ch.eyes.right);
            return out; }""")
    for k, v in body["weights"].items():
        assert got["weights"][k] == pytest.approx(v, abs=1e-6), k
    np.testing.assert_allclose(got["quat"]["head"], body["head"]["quat"], atol=1e-6)
    for side in ("left", "right"):
        if "gaze" in body:
            g = body["gaze"][side]
            want = euler_to_quat(g["yaw"], g["pitch"], 0.0)
        else:
            want = (0.0, 0.0, 0.0, 1.0)       # no gaze and no eyeLook weights: eyes straight
        assert abs(np.dot(got["quat"][side], want)) == pytest.approx(1.0, abs=1e-6)
