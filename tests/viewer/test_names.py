"""The page's morph-target name matching agrees with faced's own (faced.channels.canonical)
and character profiles map through to the character's shapes."""

from __future__ import annotations

import json
import subprocess

import pytest

from faced import channels
from viewer_testlib import WEB, free_port, tiny_glb, viewer_process

NAMES = [*channels.ARKIT_NAMES, "eyeBlink_L", "eyeBlink_R", "EYEBLINKLEFT", "mouthSmile.L", "browDown_Right",
         "jawopen", "Facial_Blends.jawOpen", "mixamorig:eyeBlink_L", "blendShape1.mouthSmileLeft",
         "Sparkle", "eyeBlink", "headYaw", "mouthSmile_X", "", "tongue_out", "cheekPuff_L"]


def python_match(name: str) -> str | None:
    for cand in (name, name.replace(":", ".").split(".")[-1]):
        c = channels.canonical(cand)
        if c is not None and channels.INDEX[c] < channels.N_ARKIT:
            return c
    return None


def test_page_matching_agrees_with_faced_channels():
    script = ("import { canonicalArkit } from './js/channels.js';"
              f"console.log(JSON.stringify({json.dumps(NAMES)}.map(n => canonicalArkit(n))));")
    proc = subprocess.run(["node", "--input-type=module", "-e", script], cwd=WEB, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout)
    assert got == [python_match(n) for n in NAMES]
    assert got[:52] == list(channels.ARKIT_NAMES)


@pytest.mark.requires("chromium")
def test_vrm_profile_drives_vrm_shapes(tmp_path):
    from faced.viewer.headless import browser_page

    glb = tmp_path / "vrm.glb"
    glb.write_bytes(tiny_glb(["A", "Blink_L", "Joy", "Sparkle"]))
    with viewer_process(f"tcp://127.0.0.1:{free_port()}", glb=glb, args=("--profile", "vrm")) as (url, _p), \
            browser_page(800, 600) as page:
        page.goto(url)
        page.wait_for_function("window.faced && window.faced.ready && window.faced.character", timeout=90_000)
        assert page.evaluate("faced.unmatched") == ["Sparkle"]
        page.evaluate("faced.applyLocal({weights: {jawOpen: 0.8, eyeBlinkLeft: 1, mouthSmileLeft: 0.6,"
                      " mouthSmileRight: 0.2}, head: {yaw: 0, pitch: 0, roll: 0}})")
        page.wait_for_function("window.faced.applied > 0")
        infl = page.evaluate("""() => { const m = faced.character.meshes[0], d = m.morphTargetDictionary;
                                return Object.fromEntries(Object.keys(d).map(
                                    k => [k, m.morphTargetInfluences[d[k]]])); }""")
    assert infl["A"] == pytest.approx(0.8)
    assert infl["Blink_L"] == pytest.approx(1.0)
    assert infl["Joy"] == pytest.approx(0.5 * 0.6 + 0.5 * 0.2)      # faced.profiles.VRM: Joy = smiles / 2
    assert infl["Sparkle"] == 0


def test_page_channel_tables_mirror_faced_channels():
    """clients/web/js/channels.js mirrors faced/channels.py (the page cannot import Python):
    the same 52 names in the same order, the same regions, the same region of every channel."""
    script = ("import { ARKIT_NAMES, REGION_NAMES, regionOf } from './js/channels.js';"
              f"console.log(JSON.stringify({{names: ARKIT_NAMES, regions: REGION_NAMES,"
              f" of: {json.dumps(list(channels.CHANNEL_NAMES))}.map(regionOf)}}));")
    proc = subprocess.run(["node", "--input-type=module", "-e", script], cwd=WEB, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout)
    assert got["names"] == list(channels.ARKIT_NAMES)
    assert got["regions"] == list(channels.REGION_NAMES)
    assert got["of"] == [channels.REGION_NAMES[r] for r in channels.REGION_OF]
