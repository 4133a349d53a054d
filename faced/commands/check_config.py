"""``faced check-config FILE``: report every problem with its key path and allowed values."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("check-config", help="validate a config file (exit 1 on problems)",
                       description="Validate FILE merged over the embedded default. Each problem is printed "
                                   "with its key path, the value and what is allowed; unknown keys are errors. "
                                   "Hosts are looked up on this machine: a sink target that does not resolve, "
                                   "an input or bind address that is not this machine's are problems too.")
    p.add_argument("file")
    p.add_argument("--dump", action="store_true",
                   help="print, as JSON, FILE merged over the embedded default (keys in neither take the "
                        "defaults `faced config reference` lists)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import json

    from faced import config

    errors = config.check_file(args.file)
    if errors:
        print(f"{args.file}: {len(errors)} problem(s)")
        for e in errors:
            print(f"  {e.line()}")
        return 1
    print(f"{args.file}: ok")
    if args.dump:
        print(json.dumps(config.load(args.file).raw, indent=2))
    return 0


__all__ = ["register", "run"]
