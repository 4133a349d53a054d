"""Children that tests start end with the test process, even when it is killed outright.

``end_process`` covers a test that finishes or fails; SIGKILL of pytest itself (a CI
timeout, an engineer's Ctrl-\\, the OOM killer) runs no cleanup, and used to leave
``faced run`` daemons behind with parent pid 1.  ``die_with_parent`` arms Linux's
parent-death signal in the child.  Each case runs a real parent process, kills it with
SIGKILL and watches the real child.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

import pytest

from faced.testing import die_with_parent, end_process
from support.daemon import proc_alive
from support.wait import until

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="a Linux parent-death signal")


def _parent(body: str) -> tuple[subprocess.Popen, int]:
    """A Python parent running ``body``, which prints its child's pid and then waits."""
    code = "import os, subprocess, sys, time\nfrom faced.testing import DaemonProcess, die_with_parent\n"
    code += textwrap.dedent(body) + "\nprint(pid, flush=True)\ntime.sleep(120)\n"
    parent = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True,
                              start_new_session=True, preexec_fn=die_with_parent())
    assert parent.stdout is not None
    line = parent.stdout.readline()
    assert line.strip().isdigit(), f"the parent printed {line!r}"
    return parent, int(line)


def _kill_parent_and_watch(parent: subprocess.Popen, child: int, timeout: float = 10.0) -> bool:
    """SIGKILL the parent; True if the child is gone within ``timeout`` seconds."""
    assert proc_alive(child)
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait(10)
    return until(lambda: not proc_alive(child), timeout=timeout, interval=0.05)


def _end(pid: int) -> None:
    try:
        os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


@pytest.mark.parametrize("guarded", [True, False])
def test_a_plain_child_dies_with_its_killed_parent_only_when_guarded(guarded):
    preexec = "die_with_parent()" if guarded else "None"
    parent, child = _parent(f"pid = subprocess.Popen(['sleep', '60'], start_new_session=True, "
                            f"preexec_fn={preexec}).pid")
    try:
        gone = _kill_parent_and_watch(parent, child, 10.0 if guarded else 2.0)
        assert gone is guarded, f"guarded={guarded}: the child {'outlived' if guarded else 'died with'} its parent"
    finally:
        end_process(parent, signal.SIGKILL)
        _end(child)


def test_a_test_daemon_ends_when_the_test_process_is_killed():
    parent, child = _parent("d = DaemonProcess(disable=('idle',)).start()\npid = d.proc.pid")
    try:
        assert _kill_parent_and_watch(parent, child), "faced run outlived the killed test process"
    finally:
        end_process(parent, signal.SIGKILL)
        _end(child)


def test_no_guard_off_the_main_thread():
    # The signal fires when the forking *thread* ends, so a worker thread must not arm it.
    import threading

    out: list[object] = []
    t = threading.Thread(target=lambda: out.append(die_with_parent()))
    t.start()
    t.join()
    assert out == [None]
    assert callable(die_with_parent())
