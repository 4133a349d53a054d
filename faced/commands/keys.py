"""``faced keys DIR [--name NAME]``: make a CURVE key pair for faced's ZeroMQ endpoints.

Writes ``DIR/NAME.key`` (the public key: give it to the other side) and
``DIR/NAME.key_secret`` (both keys, mode 0600: keep it where it is).  For the daemon, set
``control.curve_secret_key`` / ``sinks.zmq.curve_secret_key`` to its ``.key_secret`` and
copy each client's ``.key`` into the directory named by ``curve_clients``; a client
(``faced ctl``, ``faced monitor``, ``faced.client``) takes its own ``.key_secret`` and the
daemon's ``.key`` (``--curve-key``, ``--server-key``).
"""

from __future__ import annotations

import argparse
import os
import re
import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from faced.runtime.curve import ClientKeys

__all__ = ["register", "make_keys", "add_client_options", "client_keys_from"]

_NAME = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from faced.commands._args import plain_help

    p = sub.add_parser("keys", help="make a CURVE key pair for authenticated remote control and frames",
                       description=plain_help(__doc__), formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("dir", help="directory to write NAME.key and NAME.key_secret into (made if missing)")
    p.add_argument("--name", default="faced", help="file name stem (default %(default)s)")
    p.set_defaults(func=run)


def make_keys(directory: str, name: str) -> tuple[str, str]:
    """Write a new key pair; (public file, secret file).  Existing files are never replaced."""
    import zmq.auth

    from faced.errors import ConfigError

    if not _NAME.match(name) or name.startswith("."):
        raise ConfigError("--name", name, "1-64 letters, digits, '_', '-' or '.' (not starting with '.')")
    pub, sec = (os.path.join(directory, f"{name}{ext}") for ext in (".key", ".key_secret"))
    for f in (pub, sec):
        if os.path.exists(f):
            raise ConfigError("dir", directory, f"a directory without {os.path.basename(f)} "
                              "(faced keys never replaces a key; remove it or choose another --name)")
    try:
        os.makedirs(directory, mode=0o700, exist_ok=True)
        old = os.umask(0o077)
        try:
            pub, sec = zmq.auth.create_certificates(directory, name)
        finally:
            os.umask(old)
        os.chmod(sec, 0o600)
        os.chmod(pub, 0o644)
    except OSError as err:
        raise ConfigError("dir", directory, f"a writable directory ({err.strerror})") from err
    return pub, sec


def run(args: argparse.Namespace) -> int:
    pub, sec = make_keys(args.dir, args.name)
    print(f"public key: {pub}\nsecret key: {sec} (mode 0600; never copy it to another machine)", file=sys.stderr)
    return 0


def add_client_options(p: argparse.ArgumentParser) -> None:
    """--curve-key / --server-key for commands that connect to a daemon."""
    p.add_argument("--curve-key", metavar="FILE", help="this client's secret key file (faced keys) for a "
                   "daemon that requires CURVE; its .key must be in the daemon's curve_clients directory")
    p.add_argument("--server-key", metavar="FILE", help="the daemon's public key file (NAME.key) for CURVE")


def client_keys_from(args: argparse.Namespace) -> ClientKeys | None:
    """ClientKeys from --curve-key/--server-key, None when neither is given."""
    from faced.errors import ConfigError
    from faced.runtime.curve import client_keys

    if not args.curve_key and not args.server_key:
        return None
    if not (args.curve_key and args.server_key):
        missing = "--server-key" if args.curve_key else "--curve-key"
        raise ConfigError(missing, None, "a key file: CURVE needs both --curve-key and --server-key")
    return client_keys(args.curve_key, args.server_key)
