"""ZeroMQ CURVE for faced's endpoints: who may connect to control and to the frames.

Consumes key files made by ``faced keys`` (pyzmq's certificate format: ``NAME.key`` holds
the public key, ``NAME.key_secret`` both keys) and an allow-list directory of the public
key files of the clients that may connect; emits configured sockets.

* Server side (the daemon): :func:`serve` makes a socket a CURVE server with the daemon's
  secret key and a ZAP domain of its own, checked by one shared
  ``zmq.auth.thread.ThreadAuthenticator`` against that domain's allow-list
  (``configure_curve``).  :func:`refresh` re-reads allow-lists whose directory changed, so
  a key copied in (or removed) takes effect for new connections without a restart.
* Client side: :func:`client_keys` loads the client's key pair and the daemon's public
  key; :func:`connect` applies them to a socket before it connects.

A client with an unknown key, or without CURVE, completes no handshake: it gets nothing.
:func:`is_local_endpoint` says whether an endpoint can only be reached from this machine
(``check-config`` refuses other binds without CURVE).
"""

from __future__ import annotations

import ipaddress
import logging
import os
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from faced.errors import DeviceError

__all__ = ["ClientKeys", "client_keys", "connect", "is_local_endpoint", "load_secret", "release",
           "serve", "refresh", "check_server_files"]

log = logging.getLogger("faced.curve")


def is_local_endpoint(endpoint: str) -> bool:
    """True when only this machine can reach ``endpoint``: ipc://, inproc://, or tcp:// on
    a loopback address or ``localhost``.  ``*``, ``0.0.0.0``, interface names, host names
    and other addresses count as remote."""
    scheme, _, rest = endpoint.partition("://")
    if scheme in ("ipc", "inproc"):
        return True
    if scheme not in ("tcp", "ws") or not rest:
        return False
    host = rest.rsplit(":", 1)[0] if ":" in rest else rest
    host = host.split("/", 1)[0]
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _read_keys(path: str, what: str) -> tuple[bytes, bytes | None]:
    import zmq.auth

    try:
        return zmq.auth.load_certificate(path)
    except (OSError, ValueError) as err:
        raise DeviceError(f"{what}: cannot read a key file at {path!r} ({err}); make one with `faced keys`") from err


def load_secret(path: str, what: str) -> tuple[bytes, bytes]:
    """(public, secret) from a ``.key_secret`` file; DeviceError naming ``what`` otherwise."""
    public, secret = _read_keys(path, what)
    if not secret:
        raise DeviceError(f"{what}: {path!r} holds no secret key; give the NAME.key_secret file "
                          "that `faced keys` made, not the public NAME.key")
    return public, secret


def check_server_files(secret_key: str, clients: str, setting: str) -> str | None:
    """What is wrong with a server's key file and allow-list directory, or None."""
    try:
        load_secret(secret_key, f"{setting}.curve_secret_key")
    except DeviceError as err:
        return str(err)
    d = Path(clients)
    if not d.is_dir():
        return f"{setting}.curve_clients: {clients!r} is not a directory (of clients' public NAME.key files)"
    return None


@dataclass(frozen=True)
class ClientKeys:
    """A client's key pair and the public key of the daemon it connects to."""

    public: bytes
    secret: bytes
    server_public: bytes


def client_keys(key_file: str, server_key_file: str) -> ClientKeys:
    """Load a client's ``.key_secret`` file and the daemon's public ``.key`` file."""
    public, secret = load_secret(key_file, "client key")
    server_public, _ = _read_keys(server_key_file, "server key")
    return ClientKeys(public, secret, server_public)


def connect(sock: Any, keys: ClientKeys | None) -> None:
    """Make ``sock`` a CURVE client (call before ``connect``); nothing when keys is None."""
    if keys is None:
        return
    sock.curve_publickey = keys.public
    sock.curve_secretkey = keys.secret
    sock.curve_serverkey = keys.server_public


class _Authenticator:
    """One ThreadAuthenticator for the process's zmq context, shared by every server
    socket; each socket has its own ZAP domain and allow-list directory."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._auth: Any = None
        self._domains: dict[str, tuple[str, float | None]] = {}

    def add(self, ctx: Any, domain: str, allow_dir: str) -> None:
        with self._lock:
            if self._auth is None:
                from zmq.auth.thread import ThreadAuthenticator

                auth = ThreadAuthenticator(ctx, log=logging.getLogger("faced.curve.zap"))
                auth.start()
                self._auth = auth
            self._configure(domain, allow_dir)

    def _configure(self, domain: str, allow_dir: str) -> None:
        try:
            mtime: float | None = os.stat(allow_dir).st_mtime_ns
        except OSError:
            mtime = None
        self._auth.configure_curve(domain=domain, location=allow_dir)
        n = len(self._auth.certs.get(domain, {}))
        if self._domains.get(domain, ("", None))[1] != mtime:
            log.info("CURVE %s: %d allowed client key(s) in %s", domain, n, allow_dir)
        self._domains[domain] = (allow_dir, mtime)

    def remove(self, domain: str) -> None:
        with self._lock:
            self._domains.pop(domain, None)
            if self._auth is not None:
                self._auth.certs.pop(domain, None)
                if not self._domains:
                    self._auth.stop()
                    self._auth = None

    def refresh(self) -> None:
        with self._lock:
            for domain, (allow_dir, mtime) in list(self._domains.items()):
                try:
                    now = os.stat(allow_dir).st_mtime_ns
                except OSError:
                    now = None
                if now != mtime:
                    self._configure(domain, allow_dir)


_AUTH = _Authenticator()


def serve(sock: Any, secret_key: str, allow_dir: str, domain: str, setting: str) -> None:
    """Make ``sock`` a CURVE server (call before ``bind``) that takes only the clients
    whose public keys are in ``allow_dir``.  DeviceError naming ``setting`` if the key
    file or the directory is unusable."""
    problem = check_server_files(secret_key, allow_dir, setting)
    if problem:
        raise DeviceError(problem)
    public, secret = load_secret(secret_key, f"{setting}.curve_secret_key")
    _AUTH.add(sock.context, domain, allow_dir)
    sock.zap_domain = domain.encode()
    sock.curve_secretkey = secret
    sock.curve_publickey = public
    sock.curve_server = True


def release(domain: str) -> None:
    """The socket of ``domain`` is closed; the authenticator stops with the last one."""
    _AUTH.remove(domain)


def refresh() -> None:
    """Re-read the allow-list directories that changed since they were read."""
    _AUTH.refresh()
