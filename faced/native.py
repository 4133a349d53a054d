"""Small C libraries that faced builds itself (the 68-point fit,
:mod:`faced.devices.trackers.ert_c`; the retargeting's per-frame arithmetic,
:mod:`faced.retarget._kernel`): compiled once per machine by the system's C compiler into
faced's cache and loaded with :mod:`ctypes`.

A library is ``$XDG_CACHE_HOME/faced/NAME-KEY.so`` (default ``~/.cache``), KEY a hash of
its source, its flags and the machine, so a changed source builds a new file and stale
ones are never loaded.  The compiler is ``$CC`` when set, else ``cc``, ``gcc`` or
``clang`` from ``PATH``.  The build writes to a private name and renames, so processes
that build at once never load half a file.  :meth:`NativeLibrary.get` returns None (and
says why in :attr:`NativeLibrary.last_error`) when there is neither a built library nor a
compiler, or the build or load fails; a damaged library is rebuilt once.  Adapter module:
the standard library only.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Generic, TypeVar

__all__ = ["NativeLibrary", "compiler"]

T = TypeVar("T")


def compiler() -> str | None:
    """The C compiler's path: ``$CC`` when set (None if it is not found), else the first
    of cc, gcc, clang on PATH."""
    cc = os.environ.get("CC")
    if cc:
        return shutil.which(cc)
    return next((p for p in (shutil.which(n) for n in ("cc", "gcc", "clang")) if p), None)


class NativeLibrary(Generic[T]):
    """One C source built into faced's cache; ``load(path)`` wraps the built file (it
    raises OSError or RuntimeError when the file is unusable)."""

    def __init__(self, name: str, source: str, flags: Sequence[str], load: Callable[[Path], T]) -> None:
        self.name, self.source, self.flags, self.load = name, source, tuple(flags), load
        self.last_error = ""
        self._lock = threading.Lock()
        self._loaded: dict[Path, T | None] = {}   # per library path (XDG_CACHE_HOME may change)

    def path(self) -> Path:
        key = hashlib.sha1((self.source + "\0" + " ".join(self.flags) + "\0" + os.uname().machine).encode())
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
        return base / "faced" / f"{self.name}-{key.hexdigest()[:16]}.so"

    def get(self) -> T | None:
        """The loaded library (built on first use, once per machine), or None with
        :attr:`last_error` saying why (no compiler, a failed build or load)."""
        path = self.path()
        with self._lock:
            if path in self._loaded:
                return self._loaded[path]
            self._loaded[path] = None
            for attempt in (0, 1):
                try:
                    if attempt or not path.is_file():
                        self._build(path)
                    self._loaded[path] = self.load(path)
                    break
                except (OSError, RuntimeError, subprocess.SubprocessError) as err:
                    self.last_error = f"{type(err).__name__}: {err}"
                    if attempt or not path.is_file():
                        break        # the build failed: no second try (a damaged library is rebuilt once)
            return self._loaded[path]

    def _build(self, path: Path) -> None:
        """Compile the source into ``path`` (atomically); RuntimeError saying why not."""
        cc = compiler()
        if cc is None:
            cc_env = os.environ.get("CC")
            raise RuntimeError(f"no C compiler ({'$CC=' + cc_env if cc_env else 'cc, gcc, clang'} not found)")
        path.parent.mkdir(parents=True, exist_ok=True)
        tag = f"{os.getpid()}.{threading.get_ident()}"
        src, tmp = path.with_name(f".{path.stem}.{tag}.c"), path.with_name(f".{path.stem}.{tag}.so")
        try:
            src.write_text(self.source, encoding="utf-8")
            proc = subprocess.run([cc, *self.flags, "-o", str(tmp), str(src), "-lm"], capture_output=True,
                                  text=True, timeout=120)
            if proc.returncode != 0:
                raise RuntimeError(f"{cc} failed: {(proc.stderr or proc.stdout).strip()[-300:]}")
            os.replace(tmp, path)
        finally:
            for p in (src, tmp):
                p.unlink(missing_ok=True)
