"""The viewer's asyncio server: HTTP files and a WebSocket bridge on one port.

Consumes the daemon's ZeroMQ PUB stream (``frame`` and ``status`` topics, decoded by
:func:`faced.wire.frames.decode`) and HTTP/WebSocket connections from browsers.  Emits
the page's files, ``/config.json``, ``/character.glb``, and on ``/ws`` one JSON text
message per frame (see :mod:`faced.viewer.messages`).

Each page has a one-slot mailbox: a page that falls behind gets the newest frame and the
older ones are dropped (counted), so one slow browser never delays another or the
subscriber.  The ZeroMQ SUB socket reconnects by itself when the daemon restarts; the
bridge tells pages when the daemon has been silent for ``silent_after_s``.
"""

from __future__ import annotations

import asyncio
import logging
import time
from dataclasses import dataclass, field
from http import HTTPStatus
from pathlib import Path
from typing import Any

import zmq
import zmq.asyncio
from websockets.asyncio.server import ServerConnection, serve
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed
from websockets.http11 import Request, Response

from faced.errors import ConfigError, FacedError, ProtocolError
from faced.runtime.binds import ipv6
from faced.schema import opt
from faced.viewer import assets, messages
from faced.wire import frames as wire

log = logging.getLogger("faced.viewer")


@dataclass(frozen=True)
class ViewerOptions:
    host: str = opt("127.0.0.1", "address the page is served on")
    port: int = opt(5580, "HTTP and WebSocket port (0 picks a free one)", min=0, max=65535)
    zmq: str = opt("tcp://127.0.0.1:5570", "the daemon's ZeroMQ PUB endpoint")
    glb: str = opt("", "character glb to show (empty: the generated reference head)")
    profile: str = opt("arkit", "character profile used to match morph target names")
    silent_after_s: float = opt(2.5, "seconds without messages before the daemon counts as silent", min=0.1)


class _Page:
    """One connected browser: a one-slot mailbox drained by its own sender task."""

    def __init__(self, ws: ServerConnection) -> None:
        self.ws = ws
        self.latest: str | None = None
        self.control: list[str] = []
        self.wake = asyncio.Event()
        self.dropped = 0

    def offer(self, text: str, control: bool = False) -> None:
        if control:
            self.control.append(text)
        else:
            if self.latest is not None:
                self.dropped += 1
            self.latest = text
        self.wake.set()

    async def run(self) -> None:
        while True:
            await self.wake.wait()
            self.wake.clear()
            batch, self.control = self.control, []
            if self.latest is not None:
                batch.append(self.latest)
                self.latest = None
            try:
                for text in batch:
                    await self.ws.send(text)
            except ConnectionClosed:
                return


@dataclass
class ViewerServer:
    """``async with ViewerServer(options) as v: await v.serve_forever()``; ``v.port``."""

    options: ViewerOptions = field(default_factory=ViewerOptions)
    counters: dict[str, int] = field(default_factory=lambda: {
        "frames": 0, "status": 0, "bad_messages": 0, "pages": 0, "dropped": 0, "http": 0})

    def __post_init__(self) -> None:
        self.root = assets.web_root()
        if self.options.glb:
            glb = Path(self.options.glb).expanduser()
            if not glb.is_file():
                raise FacedError(f"--glb {self.options.glb}: no such file; allowed: a .glb file "
                                 "(binary glTF 2.0) or nothing for the reference head")
            self.glb_path = glb
            self.glb_name = glb.name
            with open(glb, "rb") as f:
                if f.read(4) != b"glTF":
                    log.warning("--glb %s does not start like a binary glTF file (b'glTF'); "
                                "the page will say it cannot load it", glb)
        else:
            self.glb_path = assets.reference_head()
            self.glb_name = "faced reference head"
        self.profile = assets.page_profile(self.options.profile)
        self.pages: set[_Page] = set()
        self.last_message = 0.0
        self.daemon_live = False
        self.rigs_sent: dict[str, str] = {}
        self._rig_cache: dict[str, Any] = {}
        self._tasks: list[asyncio.Task] = []
        self._server: Any = None
        self.port = self.options.port
        self._last_error_log = 0.0

    # ---- HTTP --------------------------------------------------------------------------
    def config(self) -> dict[str, Any]:
        return {"glb": "character.glb", "glb_name": self.glb_name, "ws": "ws",
                "zmq": self.options.zmq, "profile": self.profile}

    def _response(self, status: HTTPStatus, body: bytes, ctype: str) -> Response:
        headers = Headers([("Content-Type", ctype), ("Content-Length", str(len(body))),
                           ("Cache-Control", "no-cache"), ("Connection", "close")])
        return Response(status.value, status.phrase, headers, body)

    def process_request(self, connection: ServerConnection, request: Request) -> Response | None:
        path = request.path.split("?", 1)[0]
        if path == "/ws" and "websocket" in request.headers.get("Upgrade", "").lower():
            return None
        self.counters["http"] += 1
        if path == "/config.json":
            return self._response(HTTPStatus.OK, messages.dumps(self.config()).encode(), "application/json")
        if path == "/stats.json":
            body = {"counters": self.counters, "daemon": self.daemon_live, "pages": len(self.pages)}
            return self._response(HTTPStatus.OK, messages.dumps(body).encode(), "application/json")
        if path == "/character.glb":
            return self._response(HTTPStatus.OK, self.glb_path.read_bytes(), "model/gltf-binary")
        if path == "/ws":
            return self._response(HTTPStatus.UPGRADE_REQUIRED, b"WebSocket only\n", "text/plain")
        file = assets.resolve(self.root, path)
        if file is None:
            return self._response(HTTPStatus.NOT_FOUND, f"not found: {path}\n".encode(), "text/plain")
        return self._response(HTTPStatus.OK, file.read_bytes(), assets.content_type(file))

    # ---- WebSocket ---------------------------------------------------------------------
    async def _handle(self, ws: ServerConnection) -> None:
        page = _Page(ws)
        self.pages.add(page)
        self.counters["pages"] += 1
        page.offer(self._bridge_text(), control=True)
        for source, rig_name in self.rigs_sent.items():
            text = self._rig_text(source, rig_name)
            if text:
                page.offer(text, control=True)
        sender = asyncio.create_task(page.run())
        try:
            async for _ in ws:      # the page sends nothing we need; drain until it closes
                pass
        except ConnectionClosed:
            pass
        finally:
            sender.cancel()
            self.pages.discard(page)
            self.counters["dropped"] += page.dropped

    def _bridge_text(self) -> str:
        return messages.bridge_message(self.options.zmq, self.daemon_live, dict(self.counters))

    def _broadcast(self, text: str, control: bool = False) -> None:
        for page in list(self.pages):
            page.offer(text, control)

    # ---- rigs ----------------------------------------------------------------------------
    def _rig_text(self, source: str, rig_name: str) -> str | None:
        if rig_name not in self._rig_cache:
            try:
                from faced.core.rig import load_rig
                self._rig_cache[rig_name] = load_rig(rig_name)
            except (FacedError, ImportError, OSError) as err:
                log.info("rig %r not loadable for the page (%s); showing influences only", rig_name, err)
                self._rig_cache[rig_name] = None
        rig = self._rig_cache[rig_name]
        return messages.rig_message(source, rig) if rig is not None else None

    # ---- ZeroMQ -------------------------------------------------------------------------
    def handle_parts(self, parts: list[bytes]) -> None:
        """Decode one ZeroMQ message and forward it (bad ones are counted and logged)."""
        try:
            topic, body = wire.decode(parts)
            if topic == "frame":
                text = messages.frame_message(body)
            elif topic == "status":
                text = messages.status_message(body)
            else:
                return
        except ProtocolError as err:
            self.counters["bad_messages"] += 1
            now = time.monotonic()
            if now - self._last_error_log > 5.0:
                self._last_error_log = now
                log.warning("dropped a message from %s: %s (%d so far)", self.options.zmq, err,
                            self.counters["bad_messages"])
            return
        self.last_message = time.monotonic()
        if not self.daemon_live:
            self.daemon_live = True
            self._broadcast(self._bridge_text(), control=True)
        if topic == "frame":
            self.counters["frames"] += 1
            for source, rig_name in messages.rig_names_in(body):
                if self.rigs_sent.get(source) != rig_name:
                    self.rigs_sent[source] = rig_name
                    rig_text = self._rig_text(source, rig_name)
                    if rig_text:
                        self._broadcast(rig_text, control=True)
            self._broadcast(text)
        else:
            self.counters["status"] += 1
            self._broadcast(text, control=True)

    def _subscriber(self) -> zmq.asyncio.Socket:
        """The SUB socket, connected (at start, so a bad endpoint stops ``faced view`` with why)."""
        sock = zmq.asyncio.Context.instance().socket(zmq.SUB)
        sock.setsockopt(zmq.RCVHWM, 100)
        sock.setsockopt(zmq.LINGER, 0)
        sock.setsockopt(zmq.IPV6, ipv6(self.options.zmq))
        sock.setsockopt(zmq.SUBSCRIBE, wire.TOPIC_FRAME)
        sock.setsockopt(zmq.SUBSCRIBE, wire.TOPIC_STATUS)
        try:
            sock.connect(self.options.zmq)
        except zmq.ZMQError as err:
            sock.close(0)
            raise ConfigError("--zmq", self.options.zmq, f"a ZeroMQ endpoint, tcp://HOST:PORT or ipc://PATH ({err})"
                              ) from err
        return sock

    async def _subscribe(self, sock: zmq.asyncio.Socket) -> None:
        try:
            while True:
                parts = await sock.recv_multipart()
                self.handle_parts(parts)
        finally:
            sock.close(0)

    async def _watch(self) -> None:
        while True:
            await asyncio.sleep(0.25)
            silent = time.monotonic() - self.last_message > self.options.silent_after_s
            if self.daemon_live and silent:
                self.daemon_live = False
                self._broadcast(self._bridge_text(), control=True)

    # ---- lifecycle ----------------------------------------------------------------------
    async def __aenter__(self) -> ViewerServer:
        sock = self._subscriber()
        try:
            server = self._server = await serve(self._handle, self.options.host, self.options.port,
                                       process_request=self.process_request, max_size=2 ** 16,
                                       ping_interval=20, compression=None)
        except BaseException:
            sock.close(0)
            raise
        self.port = server.sockets[0].getsockname()[1]
        self._tasks = [asyncio.create_task(self._subscribe(sock)), asyncio.create_task(self._watch())]
        return self

    async def __aexit__(self, *exc: object) -> None:
        for t in self._tasks:
            t.cancel()
        for t in self._tasks:
            try:
                await t
            except (asyncio.CancelledError, Exception):  # noqa: BLE001 - shutting down
                pass
        if self._server is not None:
            self._server.close()
            await self._server.wait_closed()

    @property
    def url(self) -> str:
        return f"http://{self.options.host}:{self.port}/"

    async def serve_forever(self) -> None:
        await asyncio.Future()


__all__ = ["ViewerOptions", "ViewerServer"]
