"""``faced ctl status`` says where the webcam's rest face comes from (a real ``faced run``
on carphone): adaptive at first, a capture's progress after ``calibrate``, then the
captured neutral, saved to the file it names; the next daemon says it loaded that file.
Before, the status said ``calibrated: true`` in every case (a neutral saved on someone
else's face was used without a word)."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from faced.testing import DaemonProcess

pytestmark = pytest.mark.slow


def neutral_status(d: DaemonProcess, until, timeout: float = 60.0) -> dict:
    """The webcam's ``neutral`` status once ``until(it)`` holds (the deadline bounds a broken run)."""
    deadline = time.monotonic() + timeout
    seen: dict = {}
    while time.monotonic() < deadline:
        seen = d.ctl("status")["status"]["sources"]["webcam"].get("neutral", {})
        if seen and until(seen):
            return seen
        time.sleep(0.2)
    raise AssertionError(f"webcam neutral status never matched: {seen}")


def test_status_says_where_the_rest_face_comes_from(tmp_path: Path, carphone: Path) -> None:
    path = tmp_path / "neutral.json"
    extra = "\n".join(["[sources.webcam]", f"video = {json.dumps(str(carphone))}", "loop = true",
                       "[sources.webcam.retarget.neutral]", f"path = {json.dumps(str(path))}"]) + "\n"
    with DaemonProcess(extra=extra, disable=("idle",)) as d:
        first = neutral_status(d, lambda n: "adaptive" in n["text"])
        assert first["mode"] == "adaptive" and first["file"] == str(path) and first["load_error"] == ""
        assert not path.exists()
        assert d.ctl("calibrate")["calibrated"]["webcam"]["calibrating"]
        done = neutral_status(d, lambda n: n["text"] == "captured by calibrate")
        assert done["file"] == str(path)
    assert path.is_file()                                  # saved after the capture
    with DaemonProcess(extra=extra, disable=("idle",)) as d:
        again = neutral_status(d, lambda n: "saved" in n["text"])
        assert again["text"] == "the saved neutral (loaded at start)" and again["file"] == str(path)
    path.write_text("not a neutral\n")
    with DaemonProcess(extra=extra, disable=("idle",)) as d:
        bad = neutral_status(d, lambda n: bool(n["load_error"]))
        assert "adaptive" in bad["text"] and str(path) in bad["load_error"]
