"""``faced view``: serve the web viewer and bridge the daemon's frames to it."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("view", help="serve the 3D web viewer (http://127.0.0.1:5580/) fed by a running daemon",
                       description="Serve a page that shows faced's frames live on a 3D head (or any glb "
                                   "with ARKit morph targets), with channel bars, region drivers, the "
                                   "rig's 2D space, frame rate and latency.")
    p.add_argument("--port", type=int, default=5580, help="HTTP/WebSocket port (default %(default)s)")
    p.add_argument("--host", default="127.0.0.1", help="address to serve on (default %(default)s)")
    p.add_argument("--glb", default="", help="character glb (default: the generated reference head)")
    p.add_argument("--zmq", default="tcp://127.0.0.1:5570", help="daemon PUB endpoint (default %(default)s)")
    p.add_argument("--profile", default="arkit",
                   help="character profile for morph target names: arkit, vrm, fuse or a TOML file")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import asyncio    # here, not at the top: every faced command imports this module
    import errno

    from faced.errors import ConfigError
    from faced.runtime.binds import permission_hint
    from faced.viewer.server import ViewerOptions, ViewerServer

    if not 0 <= args.port <= 65535:
        raise ConfigError("--port", args.port, "an integer 0..65535")
    options = ViewerOptions(host=args.host, port=args.port, zmq=args.zmq, glb=args.glb,
                            profile=args.profile)

    async def main() -> None:
        async with ViewerServer(options) as server:
            print(f"faced view: {server.url} (character: {server.glb_name}; frames from {options.zmq})",
                  flush=True)
            await server.serve_forever()

    try:
        asyncio.run(main())
    except OSError as err:
        if err.errno == errno.EADDRINUSE:
            raise ConfigError("--port", args.port, f"a free port on {args.host} ({err.strerror})") from err
        hint = permission_hint(err.errno, args.port, "--port")
        if hint:
            raise ConfigError("--port", args.port, f"a port faced may bind ({hint})") from err
        raise ConfigError("--host", args.host, "an address of this machine: 127.0.0.1, ::1, 0.0.0.0 (all) or one "
                          f"of its interfaces ({err.strerror or err})") from err
    return 0


__all__ = ["register", "run"]
