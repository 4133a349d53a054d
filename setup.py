"""Build step: put the web viewer's files into the wheel (metadata lives in pyproject.toml).

``build_py`` copies clients/web's page (index.html, style.css, js/*.js) and, from the npm
package that the set-up installs (clients/web/node_modules/three), the three.js modules
the page imports (followed import by import) and three's LICENSE into
``faced/data/web``, where :mod:`faced.resources` finds them in an installed faced.
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
WEB = ROOT / "clients" / "web"
THREE = WEB / "node_modules" / "three"
PAGE = ["index.html", "style.css"]
IMPORT = re.compile(r"""(?:\bfrom|\bimport)\s*\(?\s*["']([^"']+)["']""")


def _three_file(spec: str, importer: Path) -> Path | None:
    """The file an import specifier means, the page's import map applied."""
    if spec == "three":
        return THREE / "build" / "three.module.js"
    if spec.startswith("three/addons/"):
        return THREE / "examples" / "jsm" / spec[len("three/addons/"):]
    if spec.startswith("."):
        return Path(os.path.normpath(importer.parent / spec))
    return None


def web_files() -> dict[Path, Path]:
    """{source file: path inside faced/data/web} for the page and every three.js module it
    reaches."""
    if not (WEB / "index.html").is_file():
        raise SystemExit(f"building faced: {WEB}/index.html is missing")
    if not (THREE / "build" / "three.module.js").is_file():
        raise SystemExit(f"building faced: three.js is not installed in {THREE}; run `tools/setup.sh run` "
                         f"(npm ci in {WEB}) before building the wheel")
    out: dict[Path, Path] = {WEB / p: Path(p) for p in PAGE}
    todo = sorted((WEB / "js").glob("*.js"))
    out.update({f: Path("js") / f.name for f in todo})
    out[THREE / "LICENSE"] = Path("vendor/three/LICENSE")
    seen: set[Path] = set()
    while todo:
        f = todo.pop()
        if f in seen:
            continue
        seen.add(f)
        for spec in IMPORT.findall(f.read_text(encoding="utf-8")):
            target = _three_file(spec, f)
            if target is None or target in seen:
                continue
            if not target.is_file():
                raise SystemExit(f"building faced: {f} imports {spec!r}, but {target} does not exist")
            if THREE in target.parents:
                out[target] = Path("vendor/three") / target.relative_to(THREE)
            todo.append(target)
    return out


class BuildWithWeb(build_py):
    def run(self) -> None:
        super().run()
        dest = Path(self.build_lib) / "faced" / "data" / "web"
        for src, rel in web_files().items():
            target = dest / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, target)


setup(cmdclass={"build_py": BuildWithWeb})
