"""Write the Unity .meta files the package needs (Unity requires them in read-only
packages).  GUIDs are derived from the file's path, so re-running is stable; existing
.meta files are kept.  Usage: python clients/unity/make_meta.py
"""

from __future__ import annotations

import hashlib
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent / "com.faced.receiver"
TAIL = "  externalObjects: {}\n  userData: \n  assetBundleName: \n  assetBundleVariant: \n"
IMPORTERS = {
    ".cs": "MonoImporter:\n  externalObjects: {}\n  serializedVersion: 2\n  defaultReferences: []\n"
           "  executionOrder: 0\n  icon: {instanceID: 0}\n  userData: \n  assetBundleName: \n"
           "  assetBundleVariant: \n",
    ".asmdef": "AssemblyDefinitionImporter:\n" + TAIL,
    ".md": "TextScriptImporter:\n" + TAIL,
    ".json": "TextScriptImporter:\n" + TAIL,
}


def guid(rel: str) -> str:
    return hashlib.md5(f"com.faced.receiver/{rel}".encode()).hexdigest()


def meta_text(path: Path) -> str:
    rel = path.relative_to(PACKAGE).as_posix()
    head = f"fileFormatVersion: 2\nguid: {guid(rel)}\n"
    if path.is_dir():
        return head + "folderAsset: yes\nDefaultImporter:\n" + TAIL
    if path.name == "package.json":
        return head + "PackageManifestImporter:\n" + TAIL
    return head + IMPORTERS.get(path.suffix, "DefaultImporter:\n" + TAIL)


def assets(root: Path = PACKAGE) -> list[Path]:
    """Every file and folder that needs a .meta: no .meta files, no hidden files, and not
    the "~" folders themselves (Unity skips them; their content is copied on import)."""
    return sorted(p for p in root.rglob("*")
                  if p.suffix != ".meta" and not p.name.endswith("~")
                  and not any(part.startswith(".") for part in p.parts))


def main() -> None:
    for p in assets():
        meta = p.with_name(p.name + ".meta")
        if not meta.exists():
            meta.write_text(meta_text(p))
            print("wrote", meta.relative_to(PACKAGE))


if __name__ == "__main__":
    main()
