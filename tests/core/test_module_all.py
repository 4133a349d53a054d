"""Every module of the package names its public API in ``__all__`` and stays within 450 lines."""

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


MAX_LINES = 450


def test_every_module_stays_within_the_line_budget():
    """Modules stay at most 450 lines (issue 12): a longer one is split along its concerns."""
    long = {str(p.relative_to(ROOT)): n for p in sorted(ROOT.rglob("*.py"))
            if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert long == {}, long
