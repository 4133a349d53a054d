"""A subscriber that never reads is left behind; the publisher and other subscribers don't notice."""

import time

import msgpack
import zmq

from faced.testing import DaemonProcess


def test_stalled_subscriber_never_blocks_publishing():
    """At 240 Hz with the sink's default high-water mark (100 messages per subscriber).
    The mark is also the healthy subscriber's slack for the scheduling of the daemon's
    ZeroMQ I/O thread: at ``hwm = 5`` that was 21 ms, and on a loaded machine the PUB
    socket dropped frames for the healthy subscriber as well."""
    with DaemonProcess(rate_hz=240.0) as d:
        stalled = zmq.Context.instance().socket(zmq.SUB)
        stalled.setsockopt(zmq.RCVHWM, 1)
        stalled.setsockopt(zmq.SUBSCRIBE, b"frame")
        stalled.connect(d.zmq_endpoint)
        try:
            with d.subscriber(("frame",)) as sub:
                assert sub.next_frame(timeout=5.0) is not None
                time.sleep(2.0)  # about 480 frames that the stalled socket does not read
                sub.drain()
                seqs = [sub.next_frame(timeout=1.0)["seq"] for _ in range(200)]
                assert seqs == list(range(seqs[0], seqs[0] + 200))
            st = d.ctl("status")["status"]
            assert st["sinks"]["zmq"]["counters"]["errors"] == 0
            # the stalled subscriber is where it stopped: the oldest frame queued for it is
            # more than a high-water mark older than those the healthy one reads (the 2 s
            # of frames fit in the kernel's socket buffers, so what it can read at once
            # says nothing about its queues)
            assert stalled.poll(5000)
            oldest = msgpack.unpackb(stalled.recv_multipart()[1])["seq"]
            assert oldest < seqs[0] - 100, (oldest, seqs[0])
        finally:
            stalled.close(0)
