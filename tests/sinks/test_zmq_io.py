"""The zmq sink's I/O thread policy: under SCHED_BATCH by default (a woken I/O thread
does not preempt the publishing tick), normal with ``io_batch = false``; frames still
arrive complete at a real subscriber either way."""

from __future__ import annotations

import os

import pytest

from faced.sinks.zmq import ZmqSink
from faced.testing import ZmqReceiver, check_sink

pytestmark = pytest.mark.skipif(not hasattr(os, "SCHED_BATCH") or not os.path.isdir("/proc/self/task"),
                                reason="SCHED_BATCH and /proc are Linux's")


def _io_policies() -> set[int]:
    """The scheduling policy of each ZeroMQ I/O thread of this process, read from the kernel."""
    out = set()
    for t in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{t}/comm") as f:
                if f.read().startswith("ZMQbg/IO"):
                    out.add(os.sched_getscheduler(int(t)))
        except OSError:
            continue
    return out


@pytest.mark.parametrize("batch", [True, False, True])
def test_the_io_thread_runs_under_the_chosen_policy_and_frames_arrive(batch):
    with ZmqReceiver() as r:
        # the sink contract at a real subscriber, with the option either way
        check_sink(ZmqSink, ZmqSink.Options(endpoints=[r.endpoint], io_batch=batch), r)
        assert _io_policies() == {os.SCHED_BATCH if batch else os.SCHED_OTHER}
