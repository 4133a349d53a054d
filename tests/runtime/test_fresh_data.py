"""Against a running daemon (a real ``faced run`` process): the datagram and the control
request that used to stop it are refused and it keeps publishing; fresh data is
published at once (the frame says when it was captured) and never above the cap."""

from __future__ import annotations

import time

from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
from pythonosc.osc_message_builder import OscMessageBuilder

from faced.testing import DaemonProcess


def _message(address: str, *args: object):
    b = OscMessageBuilder(address=address)
    for a in args:
        b.add_arg(a)
    return b.build()


def _osc(address: str, *args: object) -> bytes:
    return _message(address, *args).dgram


def _vmc_bundle(value: float) -> bytes:
    """What a VMC performer sends: Blend/Val then Apply in one bundle (python-osc builds it)."""
    bb = OscBundleBuilder(IMMEDIATELY)
    bb.add_content(_message("/VMC/Ext/Blend/Val", "jawOpen", value))
    bb.add_content(_message("/VMC/Ext/Blend/Apply"))
    return bb.build().dgram


def test_nan_over_osc_and_control_is_refused_and_the_daemon_keeps_publishing():
    with DaemonProcess() as d, d.subscriber(("frame",)) as sub:
        d.send_osc(_osc("/faced/rig/point", float("nan"), 0.5))
        reply = d.ctl("rig.point", x=float("nan"), y=0.5)
        assert not reply["ok"] and "x: got nan" in reply["error"]
        seqs = []
        deadline = time.monotonic() + 3.0  # the old daemon died within ~2 s
        while time.monotonic() < deadline:
            f = sub.next_frame(timeout=1.0)
            assert f is not None, d.log()
            seqs.append(f["seq"])
        st = d.ctl("status")
        assert st["ok"], st
        assert st["status"]["counters"]["osc_input"].get("control_errors", 0) >= 1
        assert d.proc.poll() is None
        assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))  # no gap


def test_vmc_data_is_published_at_once_with_its_capture_time():
    with DaemonProcess(rate_hz=5.0, disable=("idle",)) as d, d.subscriber(("frame",)) as sub:
        sub.next_frame(timeout=2.0)
        got = None
        for i in range(40):
            d.send_osc(_vmc_bundle(0.25 + i * 0.01))
            f = sub.next_frame(timeout=0.5)
            while f is not None and "capture_mono" not in f:
                f = sub.next_frame(timeout=0.5)
            if f is not None:
                got = f
                break
        assert got is not None, "no frame carried a capture time"
        # the frame was published because of the packet, not by the 5 Hz tick: it carries
        # the packet's capture time, and its delay is what it measured
        assert got["delay_ms"] >= 0.0
        assert got["weights"]["jawOpen"] > 0.0
        st = d.ctl("status")["status"]
        assert st["tick"]["published"]["on_data"] >= 1
        assert st["sources"]["external"]["delay_ms"]["n"] >= 1


def test_a_flooding_source_cannot_raise_the_output_above_the_cap():
    extra = "[daemon]\nmax_rate_hz = 50\n"
    with DaemonProcess(rate_hz=10.0, extra=extra, disable=("idle",)) as d, d.subscriber(("frame",)) as sub:
        sub.next_frame(timeout=2.0)
        t0 = time.monotonic()
        n_sent = 0
        frames = []
        while time.monotonic() - t0 < 2.0:
            d.send_osc(_vmc_bundle(0.3 + (n_sent % 10) * 0.01))
            n_sent += 1
            while (f := sub.next_frame(timeout=0)) is not None:
                frames.append(f)
            time.sleep(0.0005)
        st = d.ctl("status")["status"]
        assert d.proc.poll() is None
    ts = [f["t"] for f in frames]
    assert n_sent > 4 * 50 * 2  # the flood was real: far more packets than the cap lets out
    # frames are never closer together than the cap allows (1/50 s), beyond clock jitter
    gaps = [b - a for a, b in zip(ts, ts[1:])]
    on_data = st["tick"]["published"]["on_data"]
    assert on_data >= 20
    assert sorted(gaps)[len(gaps) // 20] >= 0.5 / 50  # the 5th percentile gap
    assert len(frames) <= 2.5 * (50 + 10)


def _frames_for(sub, seconds: float, send=None) -> list[dict]:
    """Every frame received for ``seconds``; ``send(k)`` is called at 30 Hz meanwhile.
    Like a camera, a late sender skips the slots it missed: sending them at once would
    be a burst of data frames (each published at once, up to the cap), not a 30 Hz source."""
    frames: list[dict] = []
    t0 = time.monotonic()
    k = 0
    slot = 0
    while (now := time.monotonic()) - t0 < seconds:
        if send is not None and now >= t0 + slot / 30.0:
            send(k)
            k += 1
            slot = int((now - t0) * 30.0) + 1
        f = sub.next_frame(timeout=0.002)
        if f is not None:
            frames.append(f)
    return frames


def _slots(d) -> tuple[float, int, int]:
    """(uptime, frames published, fixed ticks missed) from the daemon's status."""
    st = d.ctl("status")["status"]
    return st["uptime_s"], st["seq"], st["tick"]["missed"]


def _rate(a: tuple[float, int, int], b: tuple[float, int, int]) -> float:
    """Schedule slots per second between two ``_slots``: every slot is a published frame
    or a fixed tick the loop was more than a period late for (a loaded machine), which it
    skips and counts as missed."""
    return ((b[1] + b[2]) - (a[1] + a[2])) / (b[0] - a[0])


def test_a_30_hz_source_at_60_hz_gives_60_frames_a_second_and_idle_alone_gives_the_rate():
    """The fixed tick is a floor: a tick that a data frame has just covered (within one
    period) is skipped, so a 30 Hz source at 60 Hz gives about 60 frames/s (before, the
    fixed ticks went out on top of the data frames: about 80-98 frames/s)."""
    with DaemonProcess(rate_hz=60.0) as d, d.subscriber(("frame",)) as sub:
        sub.next_frame(timeout=2.0)
        s0 = _slots(d)
        idle = _frames_for(sub, 2.0)
        s1 = _slots(d)
        sent: list[int] = []
        data = _frames_for(sub, 3.0, lambda k: (sent.append(k), d.send_osc(_vmc_bundle(0.2 + (k % 10) * 0.02))))
        s2 = _slots(d)
        st = d.ctl("status")["status"]
        assert d.proc.poll() is None
    assert all("capture_mono" not in f for f in idle)
    assert 57.0 <= _rate(s0, s1) <= 63.0, (s0, s1)
    with_data = [f for f in data if "capture_mono" in f]
    assert len(sent) >= 30                              # the sender ran (a late one skips slots)
    assert len(with_data) >= 0.7 * len(sent)           # the packets went out as data frames
    assert 52.0 <= _rate(s1, s2) <= 68.0, (s1, s2)
    assert st["tick"]["published"]["merged"] >= 0.5 * len(sent)
    for frames in (idle, data):
        seqs, ts = [f["seq"] for f in frames], [f["t"] for f in frames]
        assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))   # every frame, in order
        assert all(b >= a for a, b in zip(ts, ts[1:]))
    # the floor still holds: no gap much over two periods.  A gap over 2.5 periods means
    # the floor's tick came more than a period late, which the loop counts as missed: a
    # stalled machine may make one such gap per missed tick, the floor none of its own
    gaps = [b["t"] - a["t"] for a, b in zip(data, data[1:])]
    # and no fixed frame a moment before a data frame: the tick due when the next data frame
    # is expected waits a quarter period for it (measured: 0 such pairs in 3 s; without the
    # wait 16-21, at 65.6-66.9 frames/s)
    close = sum(g < 0.3 / 60.0 for g in gaps)
    assert close <= 0.03 * len(gaps), (close, len(gaps))
    long_gaps = sum(g >= 2.5 / 60.0 for g in gaps)
    assert long_gaps <= 0.01 * len(gaps) + (s2[2] - s1[2]), (long_gaps, len(gaps), s2[2] - s1[2])
