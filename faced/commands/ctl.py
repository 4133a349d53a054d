"""``faced ctl``: the command-line client of the control endpoint (prints JSON).

Forms::

    faced ctl status | sources | help | reload [PATH] | calibrate
    faced ctl enable NAME | disable NAME
    faced ctl set NAME [--priority N] [--weight W] [--mode M] [--mask a,b] [--fade-ms MS] [--stale-ms MS]
    faced ctl constant jawOpen=0.5 mouthSmileLeft=0.3 [--replace] | faced ctl constant --clear
    faced ctl rig point X Y | faced ctl rig switch NAME
    faced ctl send CMD [key=JSON ...]          any command, e.g. send rig.point x=0.5 y=0.2
                                               (a value that is not JSON goes as text; text that
                                               is JSON goes quoted: name='"10"')
    faced ctl raw '{"cmd": "status"}'          a request as JSON text
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from faced.commands._args import plain_help, positive
from faced.commands.keys import add_client_options, client_keys_from

__all__ = ["register", "build_request", "run"]


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("ctl", help="send a control request to a running daemon (prints JSON)",
                       description=plain_help(__doc__), formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--endpoint", default="tcp://127.0.0.1:5571", help="control endpoint (default %(default)s)")
    p.add_argument("--timeout", type=positive, default=3.0, help="seconds to wait for the reply")
    add_client_options(p)
    p.add_argument("action", help="status, sources, help, reload, calibrate, enable, disable, set, constant, "
                                  "rig, send, raw")
    p.add_argument("rest", nargs=argparse.REMAINDER, help="arguments of the action")
    p.set_defaults(func=run)


def _value(text: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def _kv(items: list[str]) -> dict[str, Any]:
    out = {}
    for it in items:
        if "=" not in it:
            raise SystemExit(f"faced ctl: expected key=value, got {it!r}")
        k, v = it.split("=", 1)
        out[k] = _value(v)
    return out


def _point(args: list[str]) -> dict[str, float]:
    try:
        x, y = (float(a) for a in args)
    except ValueError:
        raise SystemExit(f"faced ctl rig point: got {' '.join(args)!r}; allowed: two numbers X Y "
                         "(valence, arousal), e.g. rig point 0.8 0.3") from None
    return {"x": x, "y": y}


def build_request(action: str, rest: list[str]) -> dict[str, Any]:
    if action in ("status", "sources", "help", "calibrate"):
        if rest:   # 'faced ctl calibrate now' sent calibrate, the word dropped without a word
            raise SystemExit(f"faced ctl {action}: takes no arguments; got {' '.join(rest)!r}")
        return {"cmd": action}
    if action == "reload":
        if len(rest) > 1:
            raise SystemExit(f"faced ctl reload: takes at most one PATH; got {' '.join(rest)!r}")
        return {"cmd": "reload", **({"path": rest[0]} if rest else {})}
    if action in ("enable", "disable"):
        if len(rest) != 1:
            raise SystemExit(f"faced ctl {action}: give one source name")
        return {"cmd": f"source.{action}", "name": rest[0]}
    if action == "set":
        sp = argparse.ArgumentParser(prog="faced ctl set")
        sp.add_argument("name")
        sp.add_argument("--priority", type=int)
        sp.add_argument("--weight", type=float)
        sp.add_argument("--mode", choices=["override", "additive", "audiovisual"])
        sp.add_argument("--mask", help="comma-separated regions/channels, e.g. mouth,jaw or all,!head")
        sp.add_argument("--fade-ms", type=float)
        sp.add_argument("--stale-ms", type=float)
        a = sp.parse_args(rest)
        req = {"cmd": "source.set", "name": a.name}
        for k in ("priority", "weight", "mode", "fade_ms", "stale_ms"):
            if getattr(a, k) is not None:
                req[k] = getattr(a, k)
        if a.mask is not None:
            req["mask"] = [m for m in a.mask.split(",") if m]
        return req
    if action == "constant":
        if rest == ["--clear"]:
            return {"cmd": "constant.clear"}
        replace = "--replace" in rest
        weights = _kv([r for r in rest if r != "--replace"])
        return {"cmd": "constant.set", "weights": weights, "replace": replace}
    if action == "rig":
        if rest[:1] == ["point"]:
            return {"cmd": "rig.point", **_point(rest[1:])}
        if rest[:1] == ["switch"]:
            if len(rest) != 2:   # 'rig switch a b' said 'expected key=value, got 'a''
                raise SystemExit(f"faced ctl rig switch: give one NAME (a rig name, a rig file, next or prev); "
                                 f"got {' '.join(rest[1:])!r}")
            return {"cmd": "rig.switch", "name": rest[1]}
        if rest:
            return {"cmd": f"rig.{rest[0]}", **_kv(rest[1:])}
        return {"cmd": "rig.state"}
    if action == "send":
        if not rest:
            raise SystemExit("faced ctl send: give a command name")
        return {"cmd": rest[0], **_kv(rest[1:])}
    if action == "raw":
        if len(rest) != 1:
            raise SystemExit("faced ctl raw: give one JSON request")
        try:
            raw: dict[str, Any] = json.loads(rest[0])
        except json.JSONDecodeError as err:
            raise SystemExit(f"faced ctl raw: {rest[0][:80]!r} is not JSON ({err}); "
                             "allowed: a JSON map such as '{\"cmd\": \"status\"}'") from None
        return raw
    raise SystemExit(f"faced ctl: unknown action {action!r}; see faced ctl --help")


def run(args: argparse.Namespace) -> int:
    from faced.client import Control

    req = build_request(args.action, args.rest)
    with Control(args.endpoint, timeout=args.timeout, curve=client_keys_from(args)) as c:
        raw = c.send_raw(json.dumps(req).encode())
    reply = json.loads(raw)
    json.dump(reply, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0 if reply.get("ok") else 1
