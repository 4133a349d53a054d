"""The analysis is pure: importing it (and the source module) loads no audio library,
socket or ZeroMQ; the optional libraries load only inside faced.devices.audio."""

from __future__ import annotations

import subprocess
import sys

CHECK = """
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in {BLOCKED}:
            raise ImportError('blocked for the purity test: ' + name)
        return None
sys.meta_path.insert(0, Block())
import faced.core.lipsync as ls
import faced.core.visemes, faced.core.lipsync_track, faced.core.avfusion
import faced.sources.lipsync
import faced.sources._lipsync_live
import faced.offline
import numpy as np
an = ls.LipsyncAnalyser(16000)
an.feed(np.zeros(16000))
loaded = sorted(m for m in sys.modules if m.split('.')[0] in {BLOCKED})
print('ok', loaded)
"""


def test_core_and_source_import_without_audio_libraries():
    blocked = {"sounddevice", "soundfile", "cffi", "zmq", "socket", "pocketsphinx", "scipy"}
    code = CHECK.replace("{BLOCKED}", repr(blocked))
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "ok []"


def test_devices_listing_reports_a_missing_portaudio_instead_of_crashing():
    code = ("import sys\n"
            "class B:\n"
            "    def find_spec(self, n, p=None, t=None):\n"
            "        if n == 'sounddevice': raise ImportError('no PortAudio here')\n"
            "sys.meta_path.insert(0, B())\n"
            "from faced.commands.devices import collect\n"
            "print(collect(['audio']))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "sounddevice" in r.stdout and "no PortAudio here" in r.stdout and "'devices': []" in r.stdout
