"""``faced monitor``: a live terminal view of the published frames.

A bar per channel (non-zero ones first, or all with --all), who drives each region, the
frame rate, drops (sequence gaps) and the daemon's tick timing from 'status'.  Plain ANSI
(no curses), so it works over ssh on a headless machine; --once prints one screen and exits.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from faced.commands._args import positive
from faced.commands.keys import add_client_options, client_keys_from

__all__ = ["register", "render", "bar", "run"]


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("monitor", help="live terminal view of the frames a daemon publishes",
                       description="Show the frames a running daemon publishes, live in the terminal: a bar "
                                   "per moving channel (all with --all), the head angles, who drives each "
                                   "region, the frame rate, drops and the daemon's tick timing. Plain ANSI, so "
                                   "it works over ssh; --once prints one screen and exits.")
    p.add_argument("--endpoint", default="tcp://127.0.0.1:5570", help="ZeroMQ endpoint (default %(default)s)")
    p.add_argument("--all", action="store_true", help="show all 52 channels, not only the moving ones")
    p.add_argument("--once", action="store_true", help="print one screen and exit")
    p.add_argument("--fps", type=positive, default=10.0, help="screen refreshes per second")
    p.add_argument("--timeout", type=positive, default=5.0, help="with --once: seconds to wait for a frame")
    add_client_options(p)
    p.set_defaults(func=run)


def bar(v: float, width: int = 30) -> str:
    v = min(1.0, max(0.0, v))
    full = int(v * width)
    return "#" * full + "." * (width - full)


def render(frame: dict[str, Any], status: dict[str, Any] | None, rate: float, drops: int, show_all: bool) -> str:
    lines = [f"faced monitor  seq {frame['seq']}  {rate:6.1f} fps  drops {drops}"]
    h = frame.get("head", {})
    lines.append(f"head  yaw {h.get('yaw', 0):+6.1f}  pitch {h.get('pitch', 0):+6.1f}  roll {h.get('roll', 0):+6.1f}")
    if "gaze" in frame:
        g = frame["gaze"]
        lines.append(f"gaze  L {g['left']['yaw']:+5.1f},{g['left']['pitch']:+5.1f}  "
                     f"R {g['right']['yaw']:+5.1f},{g['right']['pitch']:+5.1f}")
    regions = frame.get("sources", {}).get("regions", {})
    lines.append("drivers  " + "  ".join(f"{r}:{s or '-'}" for r, s in regions.items()))
    alpha = frame.get("sources", {}).get("alpha", {})
    lines.append("layers   " + "  ".join(f"{n}:{a:.2f}" for n, a in alpha.items()))
    if status:
        tick = status.get("tick", {})
        late = tick.get("lateness_ms", {})
        if late.get("n"):
            lines.append(f"tick lateness median {late['median']:.3f} ms  p99 {late['p99']:.3f} ms  "
                         f"missed {tick.get('missed', 0)}")
    lines.append("")
    items = list(frame["weights"].items())
    if not show_all:
        items = [(k, v) for k, v in items if v > 0.005] or items[:0]
    for name, v in items:
        lines.append(f"{name:20s} {bar(v)} {v:5.2f}")
    if not items:
        lines.append("(all blendshapes at 0; --all shows every channel)")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from faced.client import Subscriber

    with Subscriber(args.endpoint, curve=client_keys_from(args)) as sub:
        status = None
        last_seq = None
        drops = 0
        times: list[float] = []
        next_draw = 0.0
        deadline = time.monotonic() + args.timeout
        while True:
            got = sub.recv(timeout=0.5)
            now = time.monotonic()
            if got is None:
                if args.once and now > deadline:
                    print(f"faced monitor: no frames from {args.endpoint} within {args.timeout:g} s "
                          "(is faced running?)", file=sys.stderr)
                    return 1
                continue
            topic, msg = got
            if topic == "status":
                status = msg
                continue
            if last_seq is not None and msg["seq"] > last_seq + 1:
                drops += msg["seq"] - last_seq - 1
            last_seq = msg["seq"]
            times.append(now)
            times = [t for t in times if now - t < 2.0]
            rate = (len(times) - 1) / (times[-1] - times[0]) if len(times) > 1 and times[-1] > times[0] else 0.0
            if args.once:
                if len(times) >= 5:
                    print(render(msg, status, rate, drops, args.all))
                    return 0
                continue
            if now >= next_draw:
                next_draw = now + 1.0 / args.fps
                sys.stdout.write("\x1b[H\x1b[2J" + render(msg, status, rate, drops, args.all) + "\n")
                sys.stdout.flush()
