"""Files the viewer serves: the page, three.js, the character glb, the page's config.

``web_root()`` finds the page and three.js (:mod:`faced.resources`); ``resolve(root, path)``
maps a URL path to a file (the page's own files and ``/vendor/three/...`` from the
three.js package, nothing else); ``reference_head()`` returns the generated head, cached
under ``$XDG_CACHE_HOME/faced`` by a hash of the generator's source; ``page_profile``
turns a character profile into the map the page matches morph target names with.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

from faced import resources
from faced.errors import ConfigError, FacedError
from faced.resources import WebRoot

__all__ = ["CONTENT_TYPES", "PAGE_FILES", "web_root", "resolve", "content_type", "cache_dir", "reference_head",
           "page_profile"]

CONTENT_TYPES = {
    ".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
    ".mjs": "text/javascript; charset=utf-8", ".css": "text/css; charset=utf-8",
    ".json": "application/json", ".glb": "model/gltf-binary", ".png": "image/png",
    ".svg": "image/svg+xml", ".wasm": "application/wasm",
}
PAGE_FILES = ("index.html", "style.css")


def web_root() -> WebRoot:
    """The page and three.js (:func:`faced.resources.web_root`: package data, a checkout's
    clients/web, or ``FACED_WEB_ROOT``)."""
    return resources.web_root()


def resolve(root: WebRoot, url_path: str) -> Path | None:
    """The file for ``url_path`` (query stripped), or None if it is not served."""
    path = url_path.split("?", 1)[0].split("#", 1)[0]
    if path in ("", "/"):
        path = "/index.html"
    rel = path.lstrip("/")
    if rel.startswith("vendor/three/"):
        base = root.three
        rel = rel[len("vendor/three/"):]
        if not (rel.startswith("build/") or rel.startswith("examples/jsm/") or rel == "LICENSE"):
            return None
    elif rel in PAGE_FILES or (rel.startswith("js/") and rel.endswith(".js")):
        base = root.page
    else:
        return None
    target = (base / rel).resolve()
    if base.resolve() not in target.parents or not target.is_file():
        return None
    return target


def content_type(path: Path) -> str:
    return CONTENT_TYPES.get(path.suffix.lower(), "application/octet-stream")


def _generator_hash() -> str:
    pkg = Path(__file__).resolve().parents[1] / "character"
    h = hashlib.sha256()
    for f in sorted(pkg.glob("*.py")):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "faced"


def reference_head() -> Path:
    """The generated reference head, made on first use and cached."""
    name = f"head-{_generator_hash()}.glb"
    for folder in (cache_dir(), Path(tempfile.gettempdir()) / f"faced-{os.getuid()}"):
        path = folder / name
        if path.is_file():
            return path
        try:
            from faced.character import build_head
            folder.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".tmp{os.getpid()}")
            tmp.write_bytes(build_head())
            tmp.replace(path)
            return path
        except OSError:
            continue          # an unwritable cache: try the next place
    raise FacedError(f"cannot write the reference head to {cache_dir()} or the temp folder")


def page_profile(spec: str) -> dict:
    """``{name, map: {character name: [[ARKit name, coefficient], ...]}, fallback_arkit}``.

    The arkit profile has an empty map: the page matches ARKit names itself (any case,
    ``_L``/``_R`` spellings, a ``prefix.`` namespace).  Other profiles list every output.
    """
    from faced import profiles

    try:
        prof = profiles.load(spec, "--profile")
    except ConfigError:
        raise
    if prof.identity:
        return {"name": prof.name, "map": {}, "fallback_arkit": True}
    return {"name": prof.name, "fallback_arkit": False,
            "map": {out: [[k, v] for k, v in mix.items()] for out, mix in prof.as_dict().items()}}
