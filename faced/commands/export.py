"""``faced export take.jsonl --character head.glb --out take.glb [--csv take.csv]``."""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import sys
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="turn a recorded take into a glTF animation (and CSV)",
                       description="Write a take recorded by `faced record` as a glTF animation "
                                   "(morph target weights and head/eye rotation) on a character glb.")
    p.add_argument("take", help="take file (.jsonl) from `faced record`")
    p.add_argument("--character", default="",
                   help="character glb to animate (default: the generated reference head)")
    p.add_argument("--out", required=True, help="output .glb")
    p.add_argument("--csv", default=None, help="also write a CSV table of the take")
    p.add_argument("--profile", default="arkit",
                   help="character profile for morph target names: arkit, vrm, fuse or a TOML file")
    p.add_argument("--config", "-c", metavar="FILE", default=None,
                   help="the daemon's TOML config: a take without gaze angles turns its eyes by the webcam "
                        "source's gaze look_max degrees per eyeLook* weight (default: the embedded default's)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from faced import profiles
    from faced.errors import ConfigError
    from faced.export import export_animation, read_take, write_csv

    profile = profiles.load(args.profile, "--profile")
    if args.character:
        try:
            character = Path(args.character).read_bytes()
        except OSError as err:
            raise ConfigError("--character", args.character, f"a readable .glb file ({err.strerror})") from err
    else:
        from faced.viewer.assets import reference_head
        character = reference_head().read_bytes()
    try:
        with open(args.take, encoding="utf-8", errors="replace") as f:
            take, stop = read_take(f)
    except OSError as err:
        raise ConfigError("take", args.take, f"a readable take file ({err.strerror})") from err
    if stop is not None:
        print(f"faced export: warning: {args.take}: {stop}; the take stops there: exporting the "
              f"{take.n} frames before it (lines up to {take.last_line}, {take.duration:.2f} s)",
              file=sys.stderr)
    data, report = export_animation(take, character, profile, look_max=_look_max(args.config))
    table = None
    if args.csv:
        buf = io.StringIO(newline="")
        write_csv(take, buf)
        table = buf.getvalue().encode("utf-8")
    _write("--out", args.out, data, "the animation")
    if table is not None:
        _write("--csv", args.csv, table, "the table")
    for w in report.warnings:
        print(f"faced export: warning: {w}", file=sys.stderr)
    for mesh, names in report.unmatched.items():
        print(f"faced export: mesh {mesh!r}: {len(names)} morph target(s) not in profile "
              f"{args.profile}: {', '.join(names[:12])}{' ...' if len(names) > 12 else ''}", file=sys.stderr)
    if take.dropped_times:
        print(f"faced export: skipped {take.dropped_times} frame(s) whose time did not increase",
              file=sys.stderr)
    print(f"faced export: {take.n} frames, {take.duration:.2f} s -> {args.out} ({len(data)} bytes; "
          f"morph nodes: {', '.join(report.morph_nodes) or 'none'}; head: {report.head_node or 'none'}; "
          f"eyes: {', '.join(report.eye_nodes) or 'none'})"
          + (f"; table -> {args.csv} ({len(table)} bytes)" if table is not None else ""))
    return 0


def _look_max(path: str | None) -> float:
    """The first webcam source's gaze look_max in the config at ``path`` (None: the embedded default)."""
    from faced import config
    from faced.retarget.options import LOOK_MAX

    for spec in config.load(path).sources.values():
        if spec.kind == "webcam":
            return float(spec.options.retarget.gaze.look_max)
    return LOOK_MAX


def _write(option: str, path: str, data: bytes, what: str) -> None:
    """Write the whole file or nothing: through a temporary file beside it, renamed over it
    (a write that fails part-way, a full disk or a file size limit, leaves no half file and
    keeps the file that was there)."""
    from faced.errors import ConfigError

    target = Path(path)
    special = target.exists() and not target.is_file()   # /dev/stdout, a pipe: written as it is
    tmp = target if special else target.with_name(f".{target.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
        if not special:
            os.replace(tmp, target)
    except OSError as err:
        if not special:
            with contextlib.suppress(OSError):
                tmp.unlink()
        raise ConfigError(option, path, f"a writable file with room for {what}'s {len(data)} bytes "
                          f"({err.strerror or err}; {path} not written)") from err


__all__ = ["register", "run"]
