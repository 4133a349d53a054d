"""``faced record --out take.jsonl [--seconds N]``: record a running daemon's frames."""

from __future__ import annotations

import argparse
import signal
import sys

from faced.commands._args import positive
from faced.commands.keys import add_client_options, client_keys_from

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("record", help="record published frames to a take file (JSON lines)",
                       description="Record the frames a running daemon publishes, with their "
                                   "timestamps, to a JSON-lines take for `faced export`.")
    p.add_argument("--out", required=True, help="take file to write (.jsonl)")
    p.add_argument("--seconds", type=float, default=None,
                   help="stop after this many seconds from the first frame (default: until Ctrl-C)")
    p.add_argument("--frames", type=int, default=None, help="stop after this many frames")
    p.add_argument("--zmq", default="tcp://127.0.0.1:5570", help="daemon PUB endpoint (default %(default)s)")
    p.add_argument("--wait", type=positive, default=None,
                   help="give up if no frame arrives within this many seconds (default: wait)")
    add_client_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import zmq

    from faced.errors import ConfigError, DeviceError, FacedError
    from faced.export.recorder import record

    if args.seconds is not None and not args.seconds > 0:
        raise ConfigError("--seconds", args.seconds, "a number of seconds > 0")
    if args.frames is not None and args.frames < 1:
        raise ConfigError("--frames", args.frames, "an integer >= 1")
    stop = {"now": False}

    def on_signal(signum: int, _frame: object) -> None:
        stop["now"] = True

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    if hasattr(signal, "SIGXFSZ"):
        # past a file size limit (ulimit -f) a write fails with EFBIG instead of killing us
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)

    def waiting(elapsed: float) -> None:
        print(f"faced record: waiting for frames from {args.zmq} ({elapsed:.0f} s; is faced running?)",
              file=sys.stderr, flush=True)

    try:
        out = open(args.out, "w", encoding="utf-8")
    except OSError as err:
        raise ConfigError("--out", args.out, f"a writable file path ({err.strerror})") from err
    keys = client_keys_from(args)
    with out:
        try:
            res = record(out, args.zmq, seconds=args.seconds, max_frames=args.frames,
                         wait_first=args.wait, should_stop=lambda: stop["now"], on_wait=waiting, curve=keys)
        except OSError as err:  # the header itself could not be written
            raise DeviceError(f"cannot write the take {args.out!r}: {err.strerror or err}") from err
        except zmq.ZMQError as err:  # --zmq is not an endpoint
            raise DeviceError(f"--zmq: cannot connect to {args.zmq!r}: {err}; "
                              "allowed: tcp://HOST:PORT or ipc://PATH") from err
    if res.error is not None:
        raise DeviceError(f"recording stopped: {res.error}; the take so far ({res.frames} frames, "
                          f"{res.seconds:.2f} s, {res.kept_bytes} bytes of whole lines) is kept in {args.out}")
    if res.frames == 0:
        raise FacedError(f"no frame received from {args.zmq}"
                         + (f" within {args.wait:g} s" if args.wait else "")
                         + "; is `faced run` publishing there?")
    print(f"faced record: {res.frames} frames, {res.seconds:.2f} s, {res.gaps} missed, "
          f"{res.bad} undecodable -> {args.out}", file=sys.stderr)
    return 0
