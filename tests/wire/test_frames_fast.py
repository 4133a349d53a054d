"""encode_frame builds its body from a prepared layout; it must be byte for byte what
msgpack makes of the protocol map (frame_map), for every kind of frame, and decode to it."""

from __future__ import annotations

import math

import msgpack
import numpy as np
import pytest

from faced import channels
from faced.core.frame import FusedFrame
from faced.wire import frames


def _frames(seed: int) -> list[FusedFrame]:
    rng = np.random.default_rng(seed)
    out = []
    for k in range(200):
        v = rng.uniform(0.0, 1.0, channels.N_CHANNELS)
        v[channels.HEAD_SLICE] = rng.uniform(-90, 90, 3)
        v[channels.GAZE_SLICE] = rng.uniform(-30, 30, 4)
        covered = rng.uniform(size=channels.N_CHANNELS) < 0.5
        if k % 3 == 0:
            covered[channels.GAZE_SLICE] = False       # no gaze: the map has no "gaze" key
        if k % 7 == 0:
            v = v.astype(np.float32)                   # float32 values go out as float64 too
        if k % 11 == 0:
            v[5] = -0.0
        if k % 13 == 0:
            v[9] = math.nan
        drivers = {r: (None if (k + i) % 4 == 0 else f"src{i}") for i, r in enumerate(channels.REGION_NAMES)}
        alphas = {"idle": 1.0, "webcam": float(rng.uniform()), "lipsync": np.float64(0.25)}
        extra = {} if k % 2 else {"webcam": {"frame": k, "capture_mono": 12.5 + k, "aus": {"AU1": 0.25}},
                                  "rig": {"point": np.array([0.25, -0.5])}}
        seq = [1, 127, 128, 255, 65536, 2**32 + 5][k % 6] + k
        capture = None if k % 5 == 0 else 1000.0 + k * 0.01
        out.append(FusedFrame(seq, 1.7e9 + k / 60, 1000.02 + k * 0.01, v, covered, drivers, alphas, extra,
                              capture_mono=capture))
    return out


@pytest.mark.parametrize("include_extra", [True, False])
def test_the_prepared_layout_makes_exactly_msgpacks_bytes(include_extra):
    for f in _frames(3):
        topic, body = frames.encode_frame(f, include_extra)
        assert topic == frames.TOPIC_FRAME
        assert body == frames.pack(frames.frame_map(f, include_extra))


def test_the_body_decodes_to_the_protocol_map():
    f = _frames(4)[2]
    _, m = frames.decode(frames.encode_frame(f))
    assert m["seq"] == f.seq and m["t"] == f.t
    assert m["weights"] == pytest.approx(dict(zip(channels.ARKIT_NAMES, f.values[:channels.N_ARKIT].tolist())))
    assert [m["head"][k] for k in ("yaw", "pitch", "roll")] == pytest.approx(f.values[channels.HEAD_SLICE].tolist())
    assert m["head"]["quat"] == pytest.approx(list(channels.euler_to_quat(*f.values[channels.HEAD_SLICE].tolist())))
    assert m["delay_ms"] == pytest.approx((f.mono - f.capture_mono) * 1000.0)
    assert m["extra"]["rig"]["point"] == [0.25, -0.5]


def test_frames_msgpack_would_pack_otherwise_take_the_map_path():
    # an integer time or integer values pack as msgpack integers: the layout (float64
    # slots) does not apply and the map is packed as it is
    base = _frames(5)[1]
    for f in (FusedFrame(base.seq, 1700000000, base.mono, base.values, base.covered, base.drivers, base.alphas),
              FusedFrame(base.seq, base.t, base.mono, np.zeros(channels.N_CHANNELS, dtype=np.int64), base.covered,
                         base.drivers, base.alphas)):
        body = frames.encode_frame(f)[1]
        assert body == frames.pack(frames.frame_map(f))
        assert msgpack.unpackb(body)["t"] == f.t


def test_frames_that_share_their_source_maps_still_encode_exactly():
    """Fusion hands out the same drivers and strengths maps while they do not change; the
    encoder reuses their packed bytes then, and packs a new map anew."""
    base = _frames(5)
    drivers, alphas = base[0].drivers, base[0].alphas
    for k, f in enumerate(base[:60]):
        if k % 10 == 9:     # a region changes hands: fusion makes new maps
            drivers = {**drivers, "mouth": f"src{k}"}
            alphas = {**alphas, "webcam": k / 100}
        shared = FusedFrame(f.seq, f.t, f.mono, f.values, f.covered, drivers, alphas, f.extra,
                            capture_mono=f.capture_mono)
        assert frames.encode_frame(shared)[1] == frames.pack(frames.frame_map(shared)), k
        # and a frame with other maps in between does not leave its bytes behind
        assert frames.encode_frame(f)[1] == frames.pack(frames.frame_map(f)), k
