"""``faced character --out head.glb``: write the generated reference head."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("character", help="write the reference head (glb with the 52 ARKit morph targets)",
                       description="Generate faced's reference head: a stylised glTF head with "
                                   "all 52 ARKit morph targets, rotatable eyes and a Head node.")
    p.add_argument("--out", default="head.glb", help="output .glb path (default: head.glb)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from faced.character import write_head
    from faced.errors import ConfigError

    try:
        size = write_head(args.out)
    except OSError as err:
        raise ConfigError("--out", args.out, f"a writable file path ({err.strerror})") from err
    print(f"wrote {args.out} ({size} bytes, 52 morph targets)")
    return 0


__all__ = ["register", "run"]
