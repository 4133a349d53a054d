"""The public API: everything in faced.__all__ resolves, importing faced loads no adapter
library, and the base classes satisfy the protocols in faced.typing."""

from __future__ import annotations

import subprocess
import sys

import faced
from faced.sinks.base import Sink
from faced.sources.base import Source
from faced.typing import SinkLike, SourceLike


def test_every_public_name_resolves():
    for name in faced.__all__:
        assert getattr(faced, name) is not None, name


ADAPTER_LIBRARIES = ("zmq", "cv2", "dlib", "hid", "sounddevice", "mediapipe", "pocketsphinx")


def _adapter_libraries_loaded_by(statements: str) -> list[str]:
    """The adapter libraries a fresh interpreter has loaded after ``statements``."""
    code = (f"import sys; {statements}; "
            f"print(','.join(m for m in {ADAPTER_LIBRARIES!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    return [m for m in out.split(",") if m]


def test_import_faced_loads_no_adapter_library():
    assert _adapter_libraries_loaded_by("import faced; faced.Fusion; faced.load_config") == []


def test_the_base_classes_satisfy_the_protocols():
    src = Source("s")
    assert isinstance(src, SourceLike)
    assert isinstance(Sink("k"), SinkLike)
    # and an object missing a method does not
    assert not isinstance(object(), SourceLike)


def test_validating_the_default_config_loads_no_adapter_library():
    # config validation imports the adapter modules of the kinds a config names, but their
    # device and transport libraries only load when a source or sink opens
    assert _adapter_libraries_loaded_by("from faced import config; config.load()") == []
