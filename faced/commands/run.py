"""``faced run``: run the daemon in the foreground."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="run the daemon (embedded default config unless --config)",
                       description="Run the faced daemon in the foreground until SIGTERM/SIGINT. "
                                   "SIGHUP reloads the config file.")
    p.add_argument("--config", "-c", metavar="FILE", help="TOML config merged over the embedded default")
    p.add_argument("--rate", type=float, metavar="HZ", help="frames per second (daemon.rate_hz)")
    p.add_argument("--mic", action="store_true",
                   help="listen to the microphone for lip-sync (sources.lipsync.input = 'mic')")
    p.add_argument("--video", metavar="FILE", help="feed a video file to the webcam source instead of a camera")
    p.add_argument("--loop", action="store_true", help="loop the video (--video or sources.webcam.video)")
    p.add_argument("--log-level", choices=["debug", "info", "warning", "error"])
    p.set_defaults(func=run)


def overrides_from(args: argparse.Namespace) -> dict:
    o: dict = {}
    if args.rate is not None:
        o.setdefault("daemon", {})["rate_hz"] = args.rate
    if args.log_level:
        o.setdefault("daemon", {})["log_level"] = args.log_level
    if args.mic:
        o.setdefault("sources", {}).setdefault("lipsync", {})["input"] = "mic"
    if args.video or args.loop:   # --loop alone loops the video of the config file
        w = o.setdefault("sources", {}).setdefault("webcam", {})
        if args.video:
            w["video"] = args.video
        w["loop"] = bool(args.loop)
    return o


def run(args: argparse.Namespace) -> int:
    import sys

    from faced import config
    from faced.errors import ConfigErrors
    from faced.runtime.daemon import Daemon
    from faced.runtime.service import setup_logging

    overrides = overrides_from(args)
    try:
        cfg = config.load(args.config, overrides=overrides)
    except ConfigErrors as err:
        # as check-config prints them: the file once, then each problem's path, value and what is allowed
        print(f"faced run: {args.config or 'the configuration'}: {len(err.errors)} problem(s)", file=sys.stderr)
        for e in err.errors:
            print(f"  {e.line()}", file=sys.stderr)
        return 2
    setup_logging(cfg.daemon.log_level, cfg.daemon.log_format)
    return Daemon(cfg, overrides).run()


__all__ = ["register", "overrides_from", "run"]
