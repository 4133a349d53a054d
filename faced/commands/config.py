"""``faced config``: print the reference config or the embedded default."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("config", help="print the documented reference config or the embedded default",
                       description="Print a config to stdout: 'reference' is every key with its doc, default and "
                                   "range (configs/faced.toml is this), 'defaults' the embedded default a config "
                                   "file is merged over.")
    p.add_argument("what", choices=["reference", "defaults"],
                   help="reference: every key with docs; defaults: the embedded default")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.what == "reference":
        from faced.configdoc import reference

        print(reference(), end="")
    else:
        from importlib import resources

        print(resources.files("faced").joinpath("defaults.toml").read_text(), end="")
    return 0


__all__ = ["register", "run"]
