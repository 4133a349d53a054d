"""Audio for the tests: real speech made by espeak-ng and sox at set-up time (never
committed), and a PulseAudio server with a null sink (the "microphone"), started as a
child process with its own runtime directory and ended by PID.  Loaded for the whole
suite by tests/conftest.py."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from faced.testing import die_with_parent, end_process
from support.tools import require_tool

RATES = (16000, 22050, 44100, 48000)
SENTENCE = "The quick brown fox jumps over the lazy dog. Papa moved to Boston."


def run(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, check=True, capture_output=True, timeout=60, **kw)


def espeak(text: str, out: Path, amplitude: int = 100) -> Path:
    run([require_tool("espeak-ng"), "-a", str(amplitude), "-w", str(out), text])
    return out


_SPOKEN: dict[tuple[str, str, int], tuple] = {}


def synthesise_fresh(text: str, voice: str = "en-us", wpm: int = 175) -> tuple:
    """bench._espeak.synthesise(text, voice, wpm) run in a fresh interpreter: espeak-ng's
    output depends on what its process synthesised before (its bytes differ from call to
    call), so speech made in the test process would change with the tests that ran
    earlier.  The same audio whatever the order (kept per process once made)."""
    import json
    import sys

    import numpy as np

    key = (text, voice, int(wpm))
    if key not in _SPOKEN:
        with tempfile.TemporaryDirectory() as d:
            out = Path(d) / "speech.npz"
            code = ("import json, sys, numpy as np\n"
                    "from bench._espeak import synthesise\n"
                    f"x, rate, truth = synthesise({text!r}, {voice!r}, {int(wpm)})\n"
                    "np.savez(sys.argv[1], x=x, rate=rate, truth=json.dumps(truth))\n")
            root = Path(__file__).resolve().parents[2]       # bench/ is importable from the repository root
            subprocess.run([sys.executable, "-c", code, str(out)], check=True, timeout=60, cwd=root)
            z = np.load(out)
            _SPOKEN[key] = (z["x"], int(z["rate"]), [(n, a, b) for n, a, b in json.loads(str(z["truth"]))])
    x, rate, truth = _SPOKEN[key]
    return x.copy(), rate, list(truth)


def sox(*args: str | Path) -> None:
    run([require_tool("sox"), *map(str, args)])


@pytest.fixture(scope="session")
def audio_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("lipsync-audio")


@pytest.fixture(scope="session")
def speech_raw(audio_dir) -> Path:
    """espeak-ng's own output (22050 Hz mono s16)."""
    return espeak(SENTENCE, audio_dir / "sentence-raw.wav")


@pytest.fixture(scope="session")
def speech_wavs(audio_dir, speech_raw) -> dict[int, Path]:
    """The sentence with 0.5 s of silence before and 1 s after, at every test rate."""
    out = {}
    for rate in RATES:
        p = audio_dir / f"sentence-{rate}.wav"
        sox(speech_raw, "-r", str(rate), "-b", "16", p, "pad", "0.5", "1.0")
        out[rate] = p
    return out


@pytest.fixture(scope="session")
def speech48(speech_wavs) -> Path:
    return speech_wavs[48000]


@pytest.fixture(scope="session")
def two_sentences(audio_dir) -> Path:
    """Two sentences with 2 s of digital silence between them, 48 kHz."""
    a = espeak("Hello there, how are you today?", audio_dir / "s1.wav")
    b = espeak("I am fine, thank you very much.", audio_dir / "s2.wav")
    gap = audio_dir / "gap.wav"
    sox("-n", "-r", "22050", "-c", "1", "-b", "16", gap, "trim", "0", "2.0")
    out = audio_dir / "two-sentences-48000.wav"
    sox(a, gap, b, "-r", "48000", out, "pad", "0.3", "0.8")
    return out


@pytest.fixture(scope="session")
def vowel48(audio_dir) -> Path:
    """A loud sustained vowel (espeak-ng amplitude 200), 48 kHz."""
    raw = espeak("aaaaaaah", audio_dir / "vowel-raw.wav", amplitude=200)
    out = audio_dir / "vowel-48000.wav"
    sox("-v", "0.9", raw, "-r", "48000", out)
    return out


@pytest.fixture(scope="session")
def silence48(audio_dir) -> Path:
    out = audio_dir / "silence-48000.wav"
    sox("-n", "-r", "48000", "-c", "1", "-b", "16", out, "trim", "0", "2.0")
    return out


@pytest.fixture(scope="session")
def noise_floor48(audio_dir) -> Path:
    """Pink noise at about -60 dBFS RMS (a quiet room through a microphone)."""
    out = audio_dir / "noise-48000.wav"
    sox("-n", "-r", "48000", "-c", "1", "-b", "16", out, "synth", "2.0", "pinknoise", "vol", "0.002")
    return out


# ---------------------------------------------------------------------------------------
# PulseAudio with a null sink (REFERENCES.md 11)
# ---------------------------------------------------------------------------------------
class PulseServer:
    """``pulseaudio`` in the foreground as our child, with its own HOME and runtime dir.

    ``env`` points clients (paplay, pactl, ALSA's pulse plugin) at it and records from
    the null sink's monitor.  ``stop()`` ends it by PID; ``start()`` starts it again on
    the same socket (to make a "microphone" vanish and come back)."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.socket = root / "native"
        self.env = {**os.environ, "HOME": str(root), "XDG_RUNTIME_DIR": str(root),
                    "PULSE_SERVER": f"unix:{self.socket}", "PULSE_SOURCE": "vsink.monitor"}
        self.proc: subprocess.Popen | None = None

    def start(self) -> PulseServer:
        require_tool("pulseaudio")
        require_tool("pactl")
        if self.socket.exists():
            self.socket.unlink()
        self._log = open(self.root / "pulseaudio.log", "ab")
        self.proc = subprocess.Popen(
            ["pulseaudio", "-n", "--daemonize=no", "--exit-idle-time=-1", "--use-pid-file=no",
             "--disallow-exit=true", "--log-target=stderr",
             f"--load=module-native-protocol-unix socket={self.socket} auth-anonymous=1",
             "--load=module-null-sink sink_name=vsink rate=48000 channels=1"],
            stdout=self._log, stderr=self._log, env=self.env, start_new_session=True,
            preexec_fn=die_with_parent())
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError("pulseaudio exited: " + (self.root / "pulseaudio.log").read_text())
            r = subprocess.run(["pactl", "list", "short", "sources"], env=self.env, capture_output=True,
                               text=True, timeout=10)
            if r.returncode == 0 and "vsink.monitor" in r.stdout:
                return self
            time.sleep(0.1)
        self.stop()
        raise TimeoutError("pulseaudio did not come up")

    def stop(self) -> None:
        if self.proc is not None:
            end_process(self.proc, timeout=10)
            self._log.close()
        self.proc = None

    def play(self, wav: Path) -> subprocess.Popen:
        """``paplay -d vsink wav`` as a child process (the caller waits or ends it)."""
        return subprocess.Popen([require_tool("paplay"), "-d", "vsink", str(wav)], env=self.env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


@pytest.fixture()
def pulse() -> Iterator[PulseServer]:
    # A short directory: the unix socket path must stay under 108 bytes.
    root = Path(tempfile.mkdtemp(prefix="faced-pa-", dir="/tmp"))
    server = PulseServer(root)
    try:
        server.start()
        yield server
    finally:
        server.stop()
        shutil.rmtree(root, ignore_errors=True)


@pytest.fixture()
def pulse_env(pulse, monkeypatch) -> PulseServer:
    """The PulseAudio server plus this process's environment pointed at it, with
    PortAudio re-scanned so its ALSA ``pulse`` device appears."""
    for k in ("HOME", "XDG_RUNTIME_DIR", "PULSE_SERVER", "PULSE_SOURCE"):
        monkeypatch.setenv(k, pulse.env[k])
    import sounddevice as sd

    sd._terminate()
    sd._initialize()
    yield pulse
    sd._terminate()
    sd._initialize()
