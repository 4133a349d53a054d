"""Regenerate protocol/golden/: golden byte vectors and their decoded JSON.

The bytes come from faced's encoders on fixed frames; the JSON is decoded from those
bytes with libraries faced did not write (python-osc for OSC, msgpack for maps), so a
client's decoder that agrees with the JSON agrees with an independent reading.
Run: .venv/bin/python tools/make_golden.py   (tests/wire/test_golden.py checks that the
encoders still produce exactly these bytes).
"""

from __future__ import annotations

import json
import struct
import sys
from pathlib import Path

import msgpack
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from faced import channels, profiles  # noqa: E402
from faced.core.frame import FusedFrame  # noqa: E402
from faced.wire import frames  # noqa: E402
from faced.wire.vmc import VmcMapper  # noqa: E402

OUT = ROOT / "protocol" / "golden"


def golden_frames() -> dict[str, FusedFrame]:
    """The fixed frames the vectors are made from."""
    v = np.zeros(channels.N_CHANNELS)
    covered = np.zeros(channels.N_CHANNELS, dtype=bool)
    for name, val in {"jawOpen": 0.5, "mouthSmileLeft": 0.25, "mouthSmileRight": 0.75,
                      "eyeBlinkLeft": 1.0, "browInnerUp": 0.125, "headYaw": 10.0,
                      "headPitch": -5.0, "headRoll": 2.5}.items():
        v[channels.INDEX[name]] = val
        covered[channels.INDEX[name]] = True
    drivers = dict.fromkeys(channels.REGION_NAMES)
    drivers.update({"jaw": "constant", "mouth": "constant", "eyes": "idle", "head": "idle", "brows": "constant"})
    base = FusedFrame(42, 1765584000.25, 100.0, v, covered, drivers, {"idle": 1.0, "constant": 1.0},
                      {"rig": {"point": [0.25, -0.5], "rig": "emotions"}})
    g = v.copy()
    gc = covered.copy()
    for name, val in {"eyeYawLeft": 5.0, "eyePitchLeft": -2.0, "eyeYawRight": 4.0, "eyePitchRight": -2.0}.items():
        g[channels.INDEX[name]] = val
        gc[channels.INDEX[name]] = True
    gaze = FusedFrame(43, 1765584000.5, 100.25, g, gc, drivers, {"idle": 1.0, "constant": 1.0})
    return {"base": base, "gaze": gaze}


def osc_json(data: bytes) -> dict:
    from pythonosc.osc_bundle import OscBundle
    from pythonosc.osc_message import OscMessage

    def msg(m: OscMessage) -> dict:
        d = m.dgram
        i = d.index(b"\x00")
        i = (i + 4) & ~3
        tags = d[i + 1:d.index(b"\x00", i)].decode()
        return {"address": m.address, "types": tags, "args": list(m.params)}

    if OscBundle.dgram_is_bundle(data):
        b = OscBundle(data)
        timetag = struct.unpack(">Q", data[8:16])[0]
        return {"bundle": True, "timetag": timetag, "messages": [msg(m) for m in b]}
    return {"bundle": False, "messages": [msg(OscMessage(data))]}


def vmc_bytes(frame: FusedFrame, profile: str) -> bytes:
    """The vmc sink's bundle for ``frame`` with its defaults (template rest pose, eyes on)."""
    prof = profiles.load(profile)
    mapper = VmcMapper(prof.outputs, prof.apply, t0=99.0)  # /VMC/Ext/T = mono - t0: 1.0 s and 1.25 s
    return mapper.encode(frame)


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    fr = golden_frames()
    vectors = {
        "vmc_arkit": vmc_bytes(fr["base"], "arkit"),
        "vmc_arkit_gaze": vmc_bytes(fr["gaze"], "arkit"),
        "vmc_vrm": vmc_bytes(fr["base"], "vrm"),
    }
    for name, data in vectors.items():
        (OUT / f"{name}.bin").write_bytes(data)
        (OUT / f"{name}.json").write_text(json.dumps(osc_json(data), indent=1) + "\n")
    for name, frame in (("zmq_frame", fr["base"]), ("zmq_frame_gaze", fr["gaze"])):
        topic, body = frames.encode_frame(frame)
        (OUT / f"{name}.bin").write_bytes(body)
        (OUT / f"{name}.json").write_text(json.dumps(
            {"topic": topic.decode(), "body": msgpack.unpackb(body, raw=False)}, indent=1) + "\n")
    print(f"wrote {len(vectors) + 2} vectors to {OUT}")


if __name__ == "__main__":
    main()
