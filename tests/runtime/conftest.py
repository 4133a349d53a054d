import os
import shutil
import signal
import subprocess
import time

import pytest


class OscDump:
    """liblo's oscdump on a UDP port: a VMC receiver faced did not write."""

    def __init__(self, port: int, path):
        self.port = port
        self.path = path
        self._f = open(path, "wb")
        self.proc = subprocess.Popen(["oscdump", "-L", str(port)], stdout=self._f, stderr=subprocess.STDOUT,
                                     start_new_session=True)

    def lines(self) -> list[str]:
        self._f.flush()
        return self.path.read_text(errors="replace").splitlines()

    def wait_lines(self, pred, timeout=5.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            lines = self.lines()
            if pred(lines):
                return lines
            time.sleep(0.05)
        return self.lines()

    def stop(self):
        if self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                os.kill(self.proc.pid, signal.SIGKILL)
                self.proc.wait(5)
        self._f.close()


@pytest.fixture
def oscdump(tmp_path):
    if shutil.which("oscdump") is None:
        pytest.fail("oscdump (Debian liblo-tools) is required; make test installs it")
    from faced.testing import free_udp_port

    dumps = []

    def start(port=None):
        d = OscDump(port or free_udp_port(), tmp_path / f"oscdump-{len(dumps)}.txt")
        dumps.append(d)
        time.sleep(0.2)  # let it bind
        return d

    yield start
    for d in dumps:
        d.stop()
