"""The ``faced`` command line: the only place that wires objects together.

Subcommands live in ``faced/commands/<name>.py``; each module defines
``register(subparsers)`` which adds its parser and sets ``func``.  Modules are found
automatically, and import their heavy libraries only when run.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys

# One BLAS thread, set before anything imports numpy (a child process inherits it): faced's
# matrices are small and per frame, and OpenBLAS's worker threads, once a product crosses
# its size for threading, spin through every later stage (measured: update() 7 ms instead of
# 0.5 ms on two cores).  The user's own setting wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import faced.commands  # after the environment above
from faced._version import PROTOCOL_VERSION, __version__
from faced.errors import FacedError

__all__ = ["build_parser", "main", "missing_extra", "EXTRAS"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="faced",
        description="faced: a headless facial-animation daemon (webcam retargeting, a "
                    "valence-arousal face rig, lip-sync) publishing blendshape frames over "
                    "ZeroMQ and OSC/VMC.",
    )
    parser.add_argument("--version", action="version",
                        version=f"faced {__version__} (protocol {PROTOCOL_VERSION})")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for mod in sorted(pkgutil.iter_modules(faced.commands.__path__), key=lambda m: m.name):
        if mod.name.startswith("_"):
            continue
        module = importlib.import_module(f"faced.commands.{mod.name}")
        module.register(sub)
    return parser


#: Top-level module -> the pyproject extra that installs it.
EXTRAS = {"websockets": "viewer", "cv2": "webcam", "dlib": "webcam", "face_recognition_models": "webcam",
          "hid": "gamepad", "soundfile": "audio", "sounddevice": "audio", "matplotlib": "plot",
          "mediapipe": "mediapipe"}


def missing_extra(err: ModuleNotFoundError) -> str | None:
    """The one-line hint for a missing optional library, or None when it is not one."""
    top = (err.name or "").split(".")[0]
    extra = EXTRAS.get(top)
    if extra is None:
        return None
    return f"the Python package {top!r} is not installed: install the {extra} extra (pip install 'faced[{extra}]')"


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        rc = args.func(args)
    except FacedError as err:
        print(f"faced {args.command}: error: {err}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as err:
        hint = missing_extra(err)
        if hint is None:
            raise
        print(f"faced {args.command}: error: {hint}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # the reader of our output went away (`faced ctl status | head`): not an error
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    return int(rc or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
