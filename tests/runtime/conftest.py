"""The runtime tests' own fixture: liblo's oscdump, a VMC receiver faced did not write
(faced.testing.OscdumpReceiver, which also decodes its frames)."""

import pytest

from faced.testing import OscdumpReceiver


@pytest.fixture
def oscdump(tmp_path, require_tool):
    """oscdump(port=None) -> an OscdumpReceiver writing to tmp_path (ended by PID at the end)."""
    require_tool("oscdump")
    dumps: list[OscdumpReceiver] = []

    def start(port=None):
        d = OscdumpReceiver(port, tmp_path / f"oscdump-{len(dumps)}.txt")
        dumps.append(d)
        return d

    yield start
    for d in dumps:
        d.close()
