"""The page in headless Chromium (Debian chromium via playwright, SwiftShader WebGL).

The reference head loads; setting jawOpen through a real daemon changes the rendered
pixels of the mouth region (screenshots kept under artifacts/viewer/); glbs without
morph targets or with unknown names are reported on the page; the page reconnects when
the bridge or the daemon restarts; an exported take plays.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from faced.character import parts as pt
from faced.testing import DaemonProcess
from faced.viewer.headless import browser_page
from viewer_testlib import ARTIFACTS, free_port, tiny_glb, viewer_process

pytestmark = pytest.mark.requires("chromium")   # fails when missing (tests/conftest.py)

READY = "window.faced && window.faced.ready && (window.faced.character || window.faced.error)"


@pytest.fixture(scope="module")
def page():
    with browser_page(1000, 700) as p:
        p.errors = []
        p.on("pageerror", lambda e: p.errors.append(str(e)))
        yield p


def open_page(page, url: str) -> None:
    page.goto(url)
    page.wait_for_function(READY, timeout=90_000)


def wait_weight(page, name: str, value: float, timeout: float = 20_000) -> dict:
    """Wait until the page has applied *and rendered* a frame with weights[name] ~ value."""
    page.wait_for_function(
        """([n, v]) => { const f = window.faced; const l = f.lastFrame;
             return l && Math.abs((l.weights[n] || 0) - v) < 1e-3 && f.renderedSeq === l.seq; }""",
        arg=[name, value], timeout=timeout)
    page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
    return page.evaluate("window.faced.lastFrame")


def region(page, corners: list[list[float]]) -> tuple[float, float, float, float]:
    pts = [page.evaluate("(p) => window.faced.project(p)", c) for c in corners]
    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
    return min(xs), min(ys), max(xs) - min(xs), max(ys) - min(ys)


def sample(page, rect) -> dict:
    s = page.evaluate("(r) => window.faced.sample(r[0], r[1], r[2], r[3])", list(rect))
    s["pixels"] = np.array(s["pixels"], dtype=float).reshape(-1, 4)[:, :3]
    return s


@pytest.mark.parametrize("morph", ["cpu", "gpu"])
def test_reference_head_loads_and_jaw_open_changes_the_mouth_pixels(page, morph):
    """Both ways of blending morph targets: sparse on the CPU (the page's choice on a
    software rasteriser) and three.js's own shader path (its choice on a GPU)."""
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    with DaemonProcess(disable=("idle",)) as d:
        with viewer_process(d.zmq_endpoint) as (url, _proc):
            open_page(page, url + f"?morph={morph}")
            assert page.evaluate("faced.morphMode") == morph
            state = page.evaluate("({err: faced.error, unmatched: faced.unmatched, missing: faced.missing,"
                                  " names: faced.morphNames.length})")
            assert state == {"err": None, "unmatched": [], "missing": [], "names": 52}
            text = page.inner_text("#character")
            assert "52/52 ARKit channels matched" in text and "head node: Head" in text

            assert d.ctl("constant.set", weights={"jawOpen": 0.0})["ok"]
            wait_weight(page, "jawOpen", 0.0)
            f = pt.mouth_front()
            mouth = region(page, [[-0.022, f[1] + 0.004, f[2]], [0.022, f[1] - 0.03, f[2]]])
            brow = region(page, [[-0.045, 0.03, 0.09], [0.045, 0.045, 0.09]])
            closed, brow0 = sample(page, mouth), sample(page, brow)
            page.screenshot(path=str(ARTIFACTS / f"mouth_closed_{morph}.png"))

            assert d.ctl("constant.set", weights={"jawOpen": 1.0})["ok"]
            frame = wait_weight(page, "jawOpen", 1.0)
            opened, brow1 = sample(page, mouth), sample(page, brow)
            page.screenshot(path=str(ARTIFACTS / f"mouth_open_{morph}.png"))

            assert frame["sources"]["regions"]["jaw"] == "constant"
            changed = np.abs(opened["pixels"] - closed["pixels"]).max(axis=1) > 40
            assert changed.mean() > 0.15, f"only {changed.mean():.1%} of the mouth region changed"
            lum = np.array([0.299, 0.587, 0.114])
            darker = (closed["pixels"] @ lum) - (opened["pixels"] @ lum) > 40
            assert darker.mean() > 0.03, f"only {darker.mean():.1%} got darker"   # the inside shows
            assert closed["white"] < 0.01 < opened["white"]      # and the teeth
            assert np.abs(brow1["pixels"] - brow0["pixels"]).max() < 30   # the brows did not move
            # the page's panels follow the frame
            assert page.inner_text("#regions").find("constant") >= 0
            bar = page.eval_on_selector(".bar:nth-child(18) .val", "e => e.textContent")
            assert bar == "1.00"                                  # jawOpen is the 18th channel
            page.wait_for_function("document.getElementById('sources').textContent.includes('constant')",
                                   timeout=10_000)
            daemon = page.inner_text("#daemon")
            assert "faced " in daemon and "60 Hz" in daemon
            lat, text = page.evaluate("[faced.latencyMs, document.getElementById('rates').textContent]")
            # publish -> applied on loopback: milliseconds (a seconds/ms mix-up gives 0.0x or 10^4)
            assert lat is not None and 0.1 < lat < 1000, lat
            shown = re.search(r"latency ([0-9.]+) ms applied", text)
            assert shown and float(shown.group(1)) == pytest.approx(lat, abs=0.051), (text, lat)
            assert not page.errors, page.errors


def test_unknown_names_and_no_morph_targets_are_reported(page, tmp_path):
    odd = tmp_path / "odd.glb"
    odd.write_bytes(tiny_glb(["Sparkle", "eyeBlink_L", "Facial_Blends.jawOpen", "Wobble"]))
    bare = tmp_path / "bare.glb"
    bare.write_bytes(tiny_glb(None))
    zmq = f"tcp://127.0.0.1:{free_port()}"                 # nobody publishes there
    with viewer_process(zmq, glb=odd) as (url, _p):
        open_page(page, url)
        assert page.evaluate("faced.unmatched") == ["Sparkle", "Wobble"]
        assert len(page.evaluate("faced.missing")) == 50
        warnings = page.inner_text("#warnings")
        assert "2 morph target name(s) are unknown" in warnings
        assert "Sparkle" in page.inner_text("#unmatched") and "Wobble" in page.inner_text("#unmatched")
        assert "No node named Head" in warnings
        page.wait_for_function("document.getElementById('conn').textContent.includes('not publishing')",
                               timeout=15_000)
    with viewer_process(zmq, glb=bare) as (url, _p):
        open_page(page, url)
        assert "no morph targets" in page.inner_text("#warnings")
        assert page.evaluate("faced.morphNames.length") == 0
    junk = tmp_path / "junk.glb"
    junk.write_bytes(b"not a glb")
    with viewer_process(zmq, glb=junk) as (url, _p):
        open_page(page, url)
        assert "cannot load" in page.evaluate("faced.error")
        assert "cannot load" in page.inner_text("#character")


def test_page_reconnects_when_the_bridge_and_the_daemon_restart(page):
    port = free_port()
    with DaemonProcess(disable=("idle",)) as d:
        d.ctl("constant.set", weights={"mouthSmileLeft": 0.5})
        with viewer_process(d.zmq_endpoint, port=port) as (url, _p):
            open_page(page, url)
            wait_weight(page, "mouthSmileLeft", 0.5)
        page.wait_for_function("!window.faced.connected", timeout=15_000)
        assert "reconnecting" in page.inner_text("#conn")
        with viewer_process(d.zmq_endpoint, port=port) as (url, _p):
            page.wait_for_function("window.faced.connected", timeout=30_000)
            d.ctl("constant.set", weights={"mouthSmileLeft": 0.75})
            wait_weight(page, "mouthSmileLeft", 0.75)
            endpoint = d.zmq_endpoint
            d.stop()                                          # the daemon goes away ...
            page.wait_for_function("document.getElementById('conn').textContent.includes('not publishing')",
                                   timeout=20_000)
            d2 = DaemonProcess(disable=("idle",))           # ... and a new one starts on its port
            d2.zmq_endpoint = endpoint
            d2.config_path.write_text(d2.config_text())
            with d2:
                d2.ctl("constant.set", weights={"mouthSmileLeft": 0.25})
                wait_weight(page, "mouthSmileLeft", 0.25, timeout=30_000)
                page.wait_for_function("document.getElementById('conn').textContent.startsWith('live')",
                                       timeout=10_000)


def test_exported_take_plays_in_the_page(page, tmp_path):
    from faced.character import build_head
    from faced.export import export_animation, read_take
    from viewer_testlib import make_take_lines

    take, _ = read_take(make_take_lines(240))
    data, _report = export_animation(take, build_head())
    glb = tmp_path / "take.glb"
    glb.write_bytes(data)
    with viewer_process(f"tcp://127.0.0.1:{free_port()}", glb=glb) as (url, _p):
        open_page(page, url)
        anim = page.evaluate("faced.animation")
        assert anim["name"] == "faced take" and abs(anim["duration"] - take.duration) < 1e-3
        read = """() => { const m = faced.character.meshes.find(m => 'jawOpen' in m.morphTargetDictionary);
                          return m.morphTargetInfluences[m.morphTargetDictionary.jawOpen]; }"""
        seen = set()
        for _ in range(12):
            seen.add(round(page.evaluate(read), 3))
            page.wait_for_timeout(250)
        assert len(seen) >= 3, f"jawOpen did not move while playing: {seen}"
        assert page.evaluate("faced.animationPlaying") is True


def test_vrm0_avatar_is_turned_to_face_the_camera(page, tmp_path):
    from faced.character.glb import read_glb, write_glb
    doc, blob = read_glb(tiny_glb(["jawOpen"], node_name="Head"))
    doc["extensions"] = {"VRM": {"exporterVersion": "test"}}
    doc["extensionsUsed"] = ["VRM"]
    glb = tmp_path / "avatar.vrm"
    glb.write_bytes(write_glb(doc, blob))
    with viewer_process(f"tcp://127.0.0.1:{free_port()}", glb=glb) as (url, _p):
        open_page(page, url)
        assert page.evaluate("faced.character.facesBack") is True
        assert abs(page.evaluate("faced.character.root.rotation.y") - 3.14159265) < 1e-6
        page.evaluate("faced.applyLocal({weights: {jawOpen: 0.5}, head: {yaw: 0, pitch: 10, roll: 0}})")
        page.wait_for_function("window.faced.applied > 0 && window.faced.renderedSeq === window.faced.lastSeq")
        q = page.evaluate("(() => { const h = faced.character.head.quaternion; return [h.x, h.y, h.z, h.w]; })()")
    import math
    # pitch up 10 degrees is -10 about +X in faced's frame; turned 180 about Y it is +10 about +X
    want = [math.sin(math.radians(5)), 0.0, 0.0, math.cos(math.radians(5))]
    assert abs(sum(a * b for a, b in zip(q, want))) > 1 - 1e-6


def test_rig_space_shows_the_point_and_the_influences(page):
    with DaemonProcess(disable=("idle",), extra='[sources.rig]\nrig = "emotions"\n') as d:
        with viewer_process(d.zmq_endpoint) as (url, _p):
            open_page(page, url)
            reply = d.ctl("rig.point", x=0.95, y=0.23)           # the emotions rig's "happy" site
            assert reply["ok"], reply
            page.wait_for_function("document.getElementById('rig-label').textContent.includes('(0.95, 0.23)')",
                                   timeout=20_000)
            label = page.inner_text("#rig-label")
            assert "rig emotions" in label
            frame = page.evaluate("faced.lastFrame")
            infl = next(e["influence"] for e in frame["extra"].values() if isinstance(e, dict) and "influence" in e)
            top = max(infl, key=infl.get)
            assert top == "happy"
            # the pie's legend (drawn on the canvas) is not DOM; the layout the page drew from:
            layout = page.evaluate("Object.fromEntries(Object.entries(window.faced.rigLayouts || {}))")
            assert "happy" in layout[next(iter(layout))]["sites"]


def test_another_glb_can_be_loaded_from_the_page(page, tmp_path):
    odd = tmp_path / "mine.glb"
    odd.write_bytes(tiny_glb(["eyeBlink_L", "Sparkle"], node_name="Head"))
    with viewer_process(f"tcp://127.0.0.1:{free_port()}") as (url, _p):
        open_page(page, url)
        assert page.evaluate("faced.morphNames.length") == 52
        page.set_input_files("#load", str(odd))
        page.wait_for_function("window.faced.loads === 2", timeout=30_000)
        assert page.evaluate("faced.unmatched") == ["Sparkle"]
        assert len(page.evaluate("faced.missing")) == 51
        assert "mine.glb" in page.inner_text("#character")
        assert page.eval_on_selector_all(".bar .name.absent", "els => els.length") == 51
