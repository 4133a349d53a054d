"""Run every benchmark area in turn: ``python -m bench [--quick]``."""

import importlib
import pkgutil
import sys

import bench

args = sys.argv[1:]
for mod in sorted(m.name for m in pkgutil.iter_modules(bench.__path__)):
    if mod.startswith("_"):
        continue
    print(f"\n===== bench.{mod} =====", flush=True)
    m = importlib.import_module(f"bench.{mod}")
    if hasattr(m, "main"):
        m.main(args)
