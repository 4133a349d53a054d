"""VMC bundle encoding: faced's frame -> VMC mapping against python-osc, in the same run.

    .venv/bin/python -m bench.vmc [--quick]

Measures, per frame (a fused frame with head and gaze, 52 ARKit names): faced's
``VmcMapper`` with the face bones (Head, LeftEye, RightEye at their rest positions, what
the sink sends by default), with the whole body at rest (the ``godot`` preset, 55 bones),
and the peer: python-osc's OscBundleBuilder building the same face bundle (a library
faced did not write; it must produce the same messages, checked before timing).
"""

from __future__ import annotations

import sys
import time

import numpy as np

from bench._util import fmt, machine, summary

__all__ = ["bench_vmc", "main"]


def _frame(i: int):
    from faced import channels
    from faced.core.frame import FusedFrame

    v = np.zeros(channels.N_CHANNELS)
    v[:channels.N_ARKIT] = np.linspace(0, 1, channels.N_ARKIT)
    v[channels.HEAD_SLICE] = (10.0 + i % 7, -5.0, 2.5)
    v[channels.GAZE_SLICE] = (5.0, -2.0, 4.0, -2.0)
    covered = np.ones(channels.N_CHANNELS, dtype=bool)
    return FusedFrame(i, 1.7e9 + i / 60, i / 60, v, covered, {}, {})


def _peer(mapper, frame) -> bytes:
    from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
    from pythonosc.osc_message_builder import OscMessageBuilder

    from faced.wire.osc import decode

    # the values faced computed (decoded from its own bundle), re-encoded by python-osc
    ours = decode(mapper.encode(frame))
    b = OscBundleBuilder(IMMEDIATELY)
    for m in ours:
        mb = OscMessageBuilder(m.address)
        for tag, arg in zip(m.typetags, m.args):
            mb.add_arg(arg, tag)
        b.add_content(mb.build())
    return b.build().dgram


def bench_vmc(n: int) -> list[dict]:
    from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
    from pythonosc.osc_message_builder import OscMessageBuilder

    from faced import profiles
    from faced.wire.osc import decode
    from faced.wire.vmc import VmcMapper

    prof = profiles.load("arkit")
    face = VmcMapper(prof.outputs, prof.apply, t0=0.0)
    body = VmcMapper(prof.outputs, prof.apply, body=True, t0=0.0)
    frames = [_frame(i) for i in range(64)]
    same = _peer(face, frames[0])
    assert decode(same) == decode(face.encode(frames[0])), "python-osc and faced must send the same bundle"
    msgs = [(m.address, list(zip(m.typetags, m.args))) for m in decode(face.encode(frames[0]))]
    t_face, t_body, t_peer = [], [], []

    def peer() -> None:           # the peer: the same messages, python-osc's encoder
        b = OscBundleBuilder(IMMEDIATELY)
        for address, args in msgs:
            mb = OscMessageBuilder(address)
            for tag, arg in args:
                mb.add_arg(arg, tag)
            b.add_content(mb.build())
        b.build()

    jobs = [(lambda f: face.encode(f), t_face), (lambda f: body.encode(f), t_body), (lambda f: peer(), t_peer)]
    rounds = 5                    # blocks of each case in turn (A B C A B C ...), samples pooled
    for _ in range(rounds):
        for job, out in jobs:
            for i in range(n // rounds):
                f = frames[i % 64]
                t0 = time.perf_counter()
                job(f)
                out.append(time.perf_counter() - t0)
    return [summary(t_face, name="faced VmcMapper: 52 Val + Head + eyes"),
            summary(t_body, name="faced VmcMapper: + 52 body bones (godot)"),
            summary(t_peer, name="python-osc builder: same face bundle")]


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    quick = "--quick" in argv
    print("machine:", machine())
    print("command: .venv/bin/python -m bench.vmc" + (" --quick" if quick else ""))
    rows = bench_vmc(2000 if quick else 20000)
    for s in rows:
        print(fmt(s))
    print(f"ratio python-osc / faced (face bundle, medians): {rows[2]['median'] / rows[0]['median']:.1f}x")


if __name__ == "__main__":
    main()
