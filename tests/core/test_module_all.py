"""Every module of the package names its public API in ``__all__``."""

from __future__ import annotations

import ast
from pathlib import Path

import faced

ROOT = Path(faced.__file__).parent


def test_every_module_has_all():
    missing = []
    for path in sorted(ROOT.rglob("*.py")):
        if path.name == "__main__.py":
            continue
        tree = ast.parse(path.read_text())
        if not any(isinstance(n, (ast.Assign, ast.AnnAssign)) and any(
                isinstance(t, ast.Name) and t.id == "__all__"
                for t in (n.targets if isinstance(n, ast.Assign) else [n.target])) for n in tree.body):
            missing.append(str(path.relative_to(ROOT)))
    assert missing == [], missing
