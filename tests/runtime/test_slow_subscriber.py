"""A subscriber that never reads loses frames; the publisher and other subscribers don't notice."""

import time

import zmq

from faced.testing import DaemonProcess


def test_stalled_subscriber_never_blocks_publishing():
    with DaemonProcess(rate_hz=240.0, extra="[sinks.zmq]\nhwm = 5\n") as d:
        stalled = zmq.Context.instance().socket(zmq.SUB)
        stalled.setsockopt(zmq.RCVHWM, 1)
        stalled.setsockopt(zmq.SUBSCRIBE, b"")
        stalled.connect(d.zmq_endpoint)
        try:
            with d.subscriber(("frame",)) as sub:
                time.sleep(2.0)  # the stalled socket's queues fill long before this
                sub.drain()
                seqs = [sub.next_frame(timeout=1.0)["seq"] for _ in range(200)]
                assert seqs == list(range(seqs[0], seqs[0] + 200))
            st = d.ctl("status")["status"]
            assert st["sinks"]["zmq"]["counters"]["errors"] == 0
            # the stalled subscriber got only what fit in its queues
            n = 0
            while stalled.poll(0):
                stalled.recv_multipart()
                n += 1
            assert n < 100
        finally:
            stalled.close(0)
