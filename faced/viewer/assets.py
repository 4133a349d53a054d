"""Files the viewer serves: the page, three.js, the character glb, the page's config.

``web_root()`` finds clients/web (``FACED_WEB_ROOT`` overrides); ``resolve(root, path)``
maps a URL path to a file (the page's own files and ``/vendor/three/...`` from
node_modules/three, nothing else); ``reference_head()`` returns the generated head, cached
under ``$XDG_CACHE_HOME/faced`` by a hash of the generator's source; ``page_profile``
turns a character profile into the map the page matches morph target names with.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

from faced.errors import ConfigError, FacedError

CONTENT_TYPES = {
    ".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
    ".mjs": "text/javascript; charset=utf-8", ".css": "text/css; charset=utf-8",
    ".json": "application/json", ".glb": "model/gltf-binary", ".png": "image/png",
    ".svg": "image/svg+xml", ".wasm": "application/wasm",
}
PAGE_FILES = ("index.html", "style.css")


def web_root() -> Path:
    env = os.environ.get("FACED_WEB_ROOT")
    root = Path(env) if env else Path(__file__).resolve().parents[2] / "clients" / "web"
    if not (root / "index.html").is_file():
        raise FacedError(f"web viewer files not found: {root}/index.html; set FACED_WEB_ROOT to "
                         "the clients/web folder of a faced checkout")
    if not (root / "node_modules" / "three" / "build" / "three.module.js").is_file():
        raise FacedError(f"three.js is not installed in {root}/node_modules; run `tools/setup.sh run` "
                         f"(or `npm ci` in {root})")
    return root


def resolve(root: Path, url_path: str) -> Path | None:
    """The file for ``url_path`` (query stripped), or None if it is not served."""
    path = url_path.split("?", 1)[0].split("#", 1)[0]
    if path in ("", "/"):
        path = "/index.html"
    rel = path.lstrip("/")
    if rel.startswith("vendor/three/"):
        base = root / "node_modules" / "three"
        rel = rel[len("vendor/three/"):]
        if not (rel.startswith("build/") or rel.startswith("examples/jsm/")):
            return None
    elif rel in PAGE_FILES or (rel.startswith("js/") and rel.endswith(".js")):
        base = root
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
