"""Our encoders still produce the golden bytes, and independent decoders agree with the JSON."""

import importlib.util
import json
from pathlib import Path

import msgpack
import pytest

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = ROOT / "protocol" / "golden"


def _tool():
    spec = importlib.util.spec_from_file_location("make_golden", ROOT / "tools" / "make_golden.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("name,profile,frame", [("vmc_arkit", "arkit", "base"),
                                                 ("vmc_arkit_gaze", "arkit", "gaze"),
                                                 ("vmc_vrm", "vrm", "base")])
def test_vmc_bytes_match_golden(name, profile, frame):
    tool = _tool()
    data = tool.vmc_bytes(tool.golden_frames()[frame], profile)
    assert data == (GOLDEN / f"{name}.bin").read_bytes()
    assert tool.osc_json(data) == json.loads((GOLDEN / f"{name}.json").read_text())


def test_zmq_bytes_match_golden():
    from faced.wire import frames

    tool = _tool()
    for name, frame in (("zmq_frame", "base"), ("zmq_frame_gaze", "gaze")):
        topic, body = frames.encode_frame(tool.golden_frames()[frame])
        assert body == (GOLDEN / f"{name}.bin").read_bytes()
        ref = json.loads((GOLDEN / f"{name}.json").read_text())
        assert ref["topic"] == topic.decode()
        assert msgpack.unpackb(body, raw=False) == ref["body"]


def test_golden_vmc_follows_receiver_rules():
    """EVMC4U/VMC rules: float32 only, exactly one /VMC/Ext/T, Apply after every Val."""
    for f in GOLDEN.glob("vmc_*.json"):
        msgs = json.loads(f.read_text())["messages"]
        assert sum(m["address"] == "/VMC/Ext/T" for m in msgs) == 1
        assert all("d" not in m["types"] for m in msgs)
        addrs = [m["address"] for m in msgs]
        last_val = max(i for i, a in enumerate(addrs) if a == "/VMC/Ext/Blend/Val")
        assert addrs.index("/VMC/Ext/Blend/Apply") == last_val + 1
        head = [m for m in msgs if m["address"] == "/VMC/Ext/Bone/Pos" and m["args"][0] == "Head"]
        assert len(head) == 1 and head[0]["types"] == "sfffffff"
