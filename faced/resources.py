"""Where faced finds its files: named resources, the viewer's web files, the state folder.

One rule for every named resource kind (``characters`` profiles, ``mappings``, ``rigs``):
a name is looked up as ``<name>.toml`` in, in order, the caller's extra folders,
``$XDG_CONFIG_HOME/faced/<kind>`` (``~/.config``), ``/etc/faced/<kind>`` and the
package's own ``faced/data/<kind>`` (package data: in a checkout and in an installed
wheel alike).  A value that ends in ``.toml`` or contains a ``/`` is a path.

The web viewer's files (page, scripts, three.js) come from ``$FACED_WEB_ROOT``, else the
package (``faced/data/web``, filled when the wheel is built), else a checkout's
``clients/web`` with its ``node_modules``.  The state folder (``$STATE_DIRECTORY`` under
systemd, else ``$XDG_STATE_HOME/faced``) keeps what one installation remembers.

Standard library only; nothing is read at import time.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from faced.errors import ConfigError, FacedError

__all__ = ["KINDS", "PACKAGE_DATA", "search_dirs", "find", "names", "resolve", "WebRoot", "web_root",
           "state_dir"]

PACKAGE_DATA = Path(__file__).resolve().parent / "data"
KINDS = ("characters", "mappings", "rigs")
_CHECKOUT = Path(__file__).resolve().parent.parent


def _kind(kind: str) -> str:
    if kind not in KINDS:
        raise ValueError(f"resource kind {kind!r}; allowed: {', '.join(KINDS)}")
    return kind


def search_dirs(kind: str, extra: Iterable[str | os.PathLike[str]] = ()) -> list[Path]:
    """The folders a ``kind`` name is looked up in, in order."""
    _kind(kind)
    xdg = os.environ.get("XDG_CONFIG_HOME") or os.path.join(os.path.expanduser("~"), ".config")
    return ([Path(p).expanduser() for p in extra]
            + [Path(xdg) / "faced" / kind, Path("/etc/faced") / kind, PACKAGE_DATA / kind])


def is_path(spec: str) -> bool:
    """True when ``spec`` names a file rather than a resource."""
    return spec.endswith(".toml") or "/" in spec or os.sep in spec


def find(kind: str, name: str, extra: Iterable[str | os.PathLike[str]] = ()) -> Path | None:
    """The file for resource ``name`` of ``kind``, or None when no folder has it."""
    for d in search_dirs(kind, extra):
        candidate = d / f"{name}.toml"
        if candidate.is_file():
            return candidate
    return None


def names(kind: str, extra: Iterable[str | os.PathLike[str]] = ()) -> list[str]:
    """Every resource name of ``kind`` found, first folder first."""
    out: list[str] = []
    for d in search_dirs(kind, extra):
        if d.is_dir():
            out += [p.stem for p in sorted(d.glob("*.toml")) if p.stem not in out]
    return out


def resolve(kind: str, spec: str, key: str, builtin: Iterable[str] = (),
            extra: Iterable[str | os.PathLike[str]] = ()) -> Path:
    """The file ``spec`` means (a path or a name); ConfigError naming ``key``, what was
    searched and the names found when there is none."""
    if is_path(spec):
        path = Path(spec).expanduser()
        if path.is_file():
            return path
        raise ConfigError(key, spec, f"an existing {kind[:-1]} file (.toml) or a {kind[:-1]} name")
    found = find(kind, spec, extra)
    if found is not None:
        return found
    known = sorted(set(builtin) | set(names(kind, extra)))
    raise ConfigError(key, spec, f"one of {', '.join(known)} or a path to a .toml file (searched "
                      + ", ".join(str(d) for d in search_dirs(kind, extra)) + ")")


class WebRoot:
    """The viewer's files: ``page`` holds index.html, style.css and js/; ``three`` the
    three.js package folder (build/, examples/jsm/, LICENSE)."""

    def __init__(self, page: Path, three: Path) -> None:
        self.page = page
        self.three = three

    def __repr__(self) -> str:
        return f"WebRoot(page={str(self.page)!r}, three={str(self.three)!r})"


def _web_candidates() -> list[tuple[Path, Path]]:
    env = os.environ.get("FACED_WEB_ROOT")
    if env:
        root = Path(env)
        return [(root, root / "vendor" / "three"), (root, root / "node_modules" / "three")]
    web = PACKAGE_DATA / "web"
    checkout = _CHECKOUT / "clients" / "web"
    return [(web, web / "vendor" / "three"), (checkout, checkout / "node_modules" / "three")]


def web_root() -> WebRoot:
    """The viewer's page and three.js; FacedError saying where it looked when missing."""
    looked = []
    for page, three in _web_candidates():
        if (page / "index.html").is_file() and (three / "build" / "three.module.js").is_file():
            return WebRoot(page, three)
        looked.append(f"{page}/index.html with {three}/build/three.module.js")
    raise FacedError("web viewer files not found (looked for " + "; ".join(looked) + "): install a faced "
                     "wheel, or in a checkout run `tools/setup.sh run` (npm installs three.js), or set "
                     "FACED_WEB_ROOT")


def state_dir() -> Path:
    """The folder for what one installation keeps (not created here)."""
    sd = os.environ.get("STATE_DIRECTORY")
    if sd:
        return Path(sd.split(":")[0])
    base = os.environ.get("XDG_STATE_HOME") or os.path.join(os.path.expanduser("~"), ".local", "state")
    return Path(base) / "faced"
