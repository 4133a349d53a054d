"""dlib's 68-point shape predictor evaluated by faced's own compiled loop: the same model
file, the same landmarks, several times faster per fit than dlib's own code here and
loaded without dlib's deserialiser (~1.1-1.6 s of CPU holding the GIL).  Two kernels do
the same arithmetic: the C library of :mod:`.ert_c` (built once per machine by the
system's C compiler; no numba at start-up, ~1.8x the numba loop's speed) and, where no
compiler is found, the numba loop below (``_fit_py``).

The model is an ensemble of regression trees (Kazemi and Sullivan, CVPR 2014): an
initial shape (68 points in a unit box) and a cascade of forests.  Each forest reads the
grey levels of a few hundred pixels placed relative to the current shape (a similarity
transform of the reference shape onto the current one, then the face box) and adds the
leaf vectors of its trees to the shape.  ``_fit_py`` (compiled) does exactly what
dlib's ``shape_predictor::operator()`` does, in the same float32 arithmetic and order
(the leaf vectors are added one tree after the other), and rounds the points to whole
pixels as dlib does; tests/devices/trackers/test_dlib.py checks every point against
dlib's on real frames.

:func:`read_dat` reads dlib's ``.dat`` serialisation (integers as a control byte whose
low nibble is the byte count and bit 7 the sign, then little-endian bytes; a float as an
integer mantissa and exponent, value = mantissa * 2**exponent) into arrays; the arrays
are cached once per model file as ``.npy`` files in a directory under
``$XDG_CACHE_HOME/faced`` (default ``~/.cache``) and memory-mapped from there (under a
millisecond; the pages are read as the fit touches them; a missing or damaged cache is
rebuilt, an unwritable one skipped).  numba compiles the two
loops once per machine into its own cache beside this module (or its user cache) when
it is the kernel.

Adapter module: numpy, numba (imported only for its kernel), the standard library.
:func:`available` says whether either kernel can be had; the dlib tracker falls back
to dlib's own fit without both.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import threading
from pathlib import Path
from typing import Any

import numpy as np

from faced.devices.trackers.base import TrackerError

__all__ = ["ShapeModel", "available", "cache_path", "load_shape_model", "read_dat"]

log = logging.getLogger("faced.tracker")
_FORMAT = 2                 # 1: one .npz (read and checksummed at each start); 2: .npy files, mapped
_kernels: tuple[Any, Any] | None = None
_kernels_lock = threading.Lock()


def available() -> bool:
    """Whether a compiled fit can be had without importing anything heavy: the C library
    is built or a C compiler is there (:mod:`.ert_c`), or numba is installed."""
    import importlib.util

    from faced.devices.trackers import ert_c
    if ert_c.library_path().is_file() or ert_c.compiler() is not None:
        return True
    try:
        return importlib.util.find_spec("numba") is not None
    except (ImportError, ValueError):
        return False


def _c_kernels(kernel: str) -> Any:
    """The C kernels for ``kernel`` "auto" or "c" (None: use numba); ImportError when "c"
    is asked for and cannot be built."""
    if kernel not in ("auto", "c", "numba"):
        raise ValueError(f"kernel {kernel!r}: allowed auto, c, numba")
    if kernel == "numba":
        return None
    from faced.devices.trackers import ert_c
    k = ert_c.kernels()
    if k is None and kernel == "c":
        raise ImportError(f"the C fit could not be built ({ert_c.last_error})")
    return k


def _tokens(data: np.ndarray) -> tuple[np.ndarray, int]:
    k = _c_kernels("auto")
    return k.tokens(data) if k is not None else _compile()[0](data)


def _compile() -> tuple[Any, Any]:
    """(tokens, fit_kernel), compiled by numba on first use (cached on disk by numba);
    ImportError without numba."""
    global _kernels
    with _kernels_lock:
        if _kernels is None:
            try:
                import numba
            except ImportError as err:
                from faced.devices.trackers import ert_c
                why = f"; the C library: {ert_c.last_error}" if ert_c.last_error else ""
                raise ImportError(f"the compiled fit needs a C compiler or numba ({err}{why}): pip install -r "
                                  "requirements/capture.txt") from err
            _skip_blas_probe()
            jit = numba.njit(cache=True, nogil=True)
            _kernels = (jit(_tokens_py), jit(_fit_py))
        return _kernels


def _skip_blas_probe() -> None:
    """numba's array support (loaded with the first compiled function) probes scipy's
    BLAS for ``np.dot`` in compiled code, importing scipy.linalg: ~0.4 s of start-up
    CPU here.  faced's loops use no BLAS, so that probe is answered "none" (compiled
    linear algebra is then unavailable to this process).  Best effort: a numba whose
    modules differ keeps its probe."""
    import sys
    if "numba.np.arraymath" in sys.modules or "scipy.linalg" in sys.modules:
        return
    try:
        import numba.np.linalg as nla
        real = nla.ensure_blas
    except (ImportError, AttributeError):
        return

    def no_blas() -> None:
        raise ImportError("no BLAS for compiled code in faced")
    nla.ensure_blas = no_blas
    try:
        import numba.np.arraymath  # noqa: F401 - reads ensure_blas once, at import
    except ImportError:
        pass
    finally:
        nla.ensure_blas = real


def _tokens_py(b: np.ndarray) -> tuple[np.ndarray, int]:
    """Every integer of a dlib serialisation stream in order, and the bytes consumed (the
    stream's length when it ends on an integer)."""
    n = b.size
    count = 0
    i = 0
    while i < n:                    # first pass: how many integers (each is 1-9 bytes)
        k = b[i] & 15
        if k > 8 or i + 1 + k > n:
            return np.empty(0, np.int64), -1 - i
        count += 1
        i += 1 + k
    out = np.empty(count, np.int64)
    i = 0
    j = 0
    while i < n:
        c = b[i]
        k = c & 15
        v = np.int64(0)
        for q in range(k):
            v |= np.int64(b[i + 1 + q]) << (8 * q)
        out[j] = -v if c & 0x80 else v
        j += 1
        i += 1 + k
    return out[:j], i


def _fit_py(gray: np.ndarray, left: float, top: float, right: float, bottom: float,
            initial: np.ndarray, anchor: np.ndarray, deltas: np.ndarray, idx1: np.ndarray,
            idx2: np.ndarray, thresh: np.ndarray, leaves: np.ndarray, out: np.ndarray) -> None:
    """dlib's shape_predictor on ``gray`` in the box (left, top, right, bottom), dlib's
    inclusive rectangle; the (P, 2) whole-pixel landmarks go to ``out``."""
    n_casc, n_trees, n_split = idx1.shape
    n_coord = initial.size
    n_pts = n_coord // 2
    n_feat = anchor.shape[1]
    h, w = gray.shape
    shape = initial.copy()
    feats = np.empty(n_feat, np.float32)
    sx = right - left
    sy = bottom - top
    mx = 0.0
    my = 0.0
    for p in range(n_pts):
        mx += initial[2 * p]
        my += initial[2 * p + 1]
    mx /= n_pts
    my /= n_pts
    ref_norm = 0.0
    for p in range(n_pts):
        ref_norm += (initial[2 * p] - mx) ** 2 + (initial[2 * p + 1] - my) ** 2
    for c in range(n_casc):
        # the similarity (scale and rotation) taking the reference shape onto the current one
        cx = 0.0
        cy = 0.0
        for p in range(n_pts):
            cx += shape[2 * p]
            cy += shape[2 * p + 1]
        cx /= n_pts
        cy /= n_pts
        sa = 0.0
        sb = 0.0
        for p in range(n_pts):
            rx = initial[2 * p] - mx
            ry = initial[2 * p + 1] - my
            ux = shape[2 * p] - cx
            uy = shape[2 * p + 1] - cy
            sa += rx * ux + ry * uy
            sb += rx * uy - ry * ux
        a = np.float32(sa / ref_norm)
        b = np.float32(sb / ref_norm)
        for f in range(n_feat):
            dx = deltas[c, f, 0]
            dy = deltas[c, f, 1]
            k = 2 * anchor[c, f]
            px = a * dx - b * dy + shape[k]
            py = b * dx + a * dy + shape[k + 1]
            x = np.floor(left + np.float64(px) * sx + 0.5)
            y = np.floor(top + np.float64(py) * sy + 0.5)
            if 0 <= x < w and 0 <= y < h:
                feats[f] = gray[int(y), int(x)]
            else:
                feats[f] = 0.0
        for t in range(n_trees):
            node = 0
            while node < n_split:
                if feats[idx1[c, t, node]] - feats[idx2[c, t, node]] > thresh[c, t, node]:
                    node = 2 * node + 1
                else:
                    node = 2 * node + 2
            leaf = leaves[c, t, node - n_split]
            for k in range(n_coord):
                shape[k] += leaf[k]
    for p in range(n_pts):
        out[p, 0] = np.floor(left + np.float64(shape[2 * p]) * sx + 0.5)
        out[p, 1] = np.floor(top + np.float64(shape[2 * p + 1]) * sy + 0.5)


def read_dat(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """The arrays of a dlib shape predictor file (format version 1): ``initial`` (2P,),
    ``idx1``/``idx2`` (C, T, S) feature indices, ``thresh`` (C, T, S), ``leaves``
    (C, T, S+1, 2P), ``anchor`` (C, F) point indices, ``deltas`` (C, F, 2).  TrackerError naming the
    file when it is not one."""
    def bad(why: str) -> TrackerError:
        return TrackerError(f"dlib tracker: cannot load model {path}: not a dlib shape predictor ({why})")

    try:
        data = np.frombuffer(Path(path).read_bytes(), np.uint8)   # a pipe too
    except OSError as err:
        raise TrackerError(f"dlib tracker: cannot read model {path}: {err.strerror or err}") from err
    tokens, end = _tokens(data)
    if end != data.size:
        raise bad(f"a malformed integer at byte {-1 - end}" if end < 0 else "it does not end on an integer")
    t = tokens
    i = 0

    def take(k: int) -> np.ndarray:
        nonlocal i
        out = t[i:i + k]
        if out.size != k:
            raise bad("it ends early")
        i += k
        return out

    def floats(a: np.ndarray) -> np.ndarray:
        return np.ldexp(a[..., 0].astype(np.float64), a[..., 1].astype(np.int32)).astype(np.float32)

    version, nr, nc = (int(v) for v in take(3))
    if version != 1 or nc not in (1, -1) or not 0 < abs(nr) <= 4096:
        raise bad(f"version {version}, initial shape {nr}x{nc}")
    dims = abs(nr)
    initial = floats(take(2 * dims).reshape(dims, 2))
    n_casc = int(take(1)[0])
    if not 0 < n_casc <= 100 or i + 2 > t.size:
        raise bad(f"{n_casc} cascades")
    n_trees, n_split = int(t[i]), int(t[i + 1])
    depth = int(round(np.log2(n_split + 1))) if n_split > 0 else 0
    if not 0 < n_trees <= 100000 or depth < 1 or 2 ** depth - 1 != n_split or depth > 10:
        raise bad(f"{n_trees} trees of {n_split} splits")
    n_leaf = n_split + 1
    per_tree = 1 + 4 * n_split + 1 + n_leaf * (2 + 2 * dims)
    per_casc = 1 + n_trees * per_tree
    casc = take(n_casc * per_casc).reshape(n_casc, per_casc)
    if np.any(casc[:, 0] != n_trees):
        raise bad("forests of different sizes")
    trees = casc[:, 1:].reshape(n_casc, n_trees, per_tree)
    if np.any(trees[:, :, 0] != n_split) or np.any(trees[:, :, 1 + 4 * n_split] != n_leaf):
        raise bad("trees of different depths")
    splits = trees[:, :, 1:1 + 4 * n_split].reshape(n_casc, n_trees, n_split, 4)
    leaf_rows = trees[:, :, 2 + 4 * n_split:].reshape(n_casc, n_trees, n_leaf, 2 + 2 * dims)
    if np.any(np.abs(leaf_rows[..., 0]) != dims) or np.any(np.abs(leaf_rows[..., 1]) != 1):
        raise bad("leaf vectors of another size")
    if int(take(1)[0]) != n_casc:
        raise bad("the anchor table does not match the cascades")
    n_feat = int(t[i]) if i < t.size else 0
    if n_feat <= 0:
        raise bad("no feature pixels")
    anchors = take(n_casc * (1 + n_feat)).reshape(n_casc, 1 + n_feat)[:, 1:]
    rest = t[i:]
    comps = (rest.size - 1 - n_casc) // (n_casc * n_feat * 2)
    if comps not in (2, 3) or rest.size != 1 + n_casc * (1 + n_feat * comps * 2):
        raise bad(f"an unexpected pixel-delta table ({rest.size} integers)")
    deltas = rest[1:].reshape(n_casc, 1 + n_feat * comps * 2)[:, 1:].reshape(n_casc, n_feat, comps, 2)
    idx = splits[..., :2]
    if idx.min() < 0 or idx.max() >= n_feat or anchors.min() < 0 or anchors.max() >= dims // 2:
        raise bad("an index out of range")
    return {
        "initial": initial.reshape(-1),
        "idx1": idx[..., 0].astype(np.int32), "idx2": idx[..., 1].astype(np.int32),
        "thresh": floats(splits[..., 2:]),
        "leaves": floats(leaf_rows[..., 2:].reshape(n_casc, n_trees, n_leaf, dims, 2)),
        "anchor": anchors.astype(np.int32),
        "deltas": floats(deltas[:, :, :2, :]),
    }


class ShapeModel:
    """The arrays of a shape predictor and the compiled fit (module docstring)."""

    KEYS = ("initial", "idx1", "idx2", "thresh", "leaves", "anchor", "deltas")

    def __init__(self, arrays: dict[str, np.ndarray], kernel: str = "auto") -> None:
        c = np.ascontiguousarray
        self.initial = c(arrays["initial"], np.float32)
        self.idx1, self.idx2 = c(arrays["idx1"], np.int32), c(arrays["idx2"], np.int32)
        self.thresh = c(arrays["thresh"], np.float32)
        self.leaves = c(arrays["leaves"], np.float32)
        self.anchor = c(arrays["anchor"], np.int32)
        self.deltas = c(arrays["deltas"], np.float32)
        self.n_points = self.initial.size // 2
        self._check()
        ck = _c_kernels(kernel)
        self.kernel = "c" if ck is not None else "numba"
        self._fit = ck.bind(self) if ck is not None else self._numba_fit()
        #: ert_c's fit of some stages, a flipped view read in place (C only; None with numba)
        self.fit_staged = ck.bind_staged(self) if ck is not None else None
        self.n_stages = int(self.idx1.shape[0])
        self.fit(np.zeros((8, 8), np.uint8), (0, 0, 7, 7))  # numba loads its compiled code now (~0.5 s)

    def _numba_fit(self) -> Any:
        kernel = _compile()[1]
        consts = (self.initial, self.anchor, self.deltas, self.idx1, self.idx2, self.thresh, self.leaves)

        def fit(gray: np.ndarray, left: float, top: float, right: float, bottom: float, out: np.ndarray) -> None:
            kernel(gray, left, top, right, bottom, *consts, out)
        return fit

    def _check(self) -> None:
        """Shapes and indices consistent (the compiled loop does not check bounds): a
        ValueError otherwise (a damaged cache is then rebuilt)."""
        n_casc, n_trees, n_split = self.idx1.shape
        n_feat = self.anchor.shape[1] if self.anchor.ndim == 2 else 0
        ok = (self.initial.ndim == 1 and self.initial.size % 2 == 0 and n_feat > 0
              and self.idx2.shape == self.thresh.shape == self.idx1.shape
              and self.leaves.shape == (n_casc, n_trees, n_split + 1, self.initial.size)
              and self.anchor.shape[0] == n_casc and self.deltas.shape == (n_casc, n_feat, 2)
              and min(self.idx1.min(), self.idx2.min(), self.anchor.min()) >= 0
              and max(self.idx1.max(), self.idx2.max()) < n_feat and self.anchor.max() < self.n_points)
        if not ok:
            raise ValueError("inconsistent shape model arrays")

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: getattr(self, k) for k in self.KEYS}

    def fit(self, gray: np.ndarray, rect: tuple[int, int, int, int]) -> np.ndarray:
        """The (P, 2) landmarks (whole pixels, float64) of the face in ``rect`` = (left,
        top, right, bottom), dlib's inclusive rectangle, of the grey uint8 image ``gray``
        (C-contiguous).  Releases the GIL while it runs."""
        out = np.empty((self.n_points, 2), np.float64)
        left, top, right, bottom = (float(v) for v in rect)
        self._fit(gray, left, top, right, bottom, out)
        return out


def cache_path(model: Path) -> Path:
    """Where the arrays of ``model`` are cached (a directory of ``.npy`` files): keyed by
    its path, size and mtime."""
    st = model.stat()
    key = hashlib.sha1(f"{_FORMAT}:{model.resolve()}:{st.st_size}:{st.st_mtime_ns}".encode()).hexdigest()[:16]
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "faced" / f"{model.stem}-{key}"


def _read_cache(path: Path) -> dict[str, np.ndarray]:
    """The cached arrays, memory-mapped copy-on-write (the pages come from the page cache
    as the fit reads them: no 65 MB read and checksum at start-up).  OSError/ValueError
    when missing or damaged."""
    return {k: np.load(path / f"{k}.npy", mmap_mode="c", allow_pickle=False) for k in ShapeModel.KEYS}


def _write_cache(path: Path, sm: ShapeModel) -> None:
    """Write the cache directory atomically (a temporary directory renamed into place);
    a damaged one is replaced, and the earlier ``.npz`` caches of the same model name
    (the format before this one) are removed."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
    try:
        tmp.mkdir(parents=True)
        for k, v in sm.arrays().items():
            np.save(tmp / f"{k}.npy", np.asarray(v), allow_pickle=False)
        if path.exists():
            shutil.rmtree(path, ignore_errors=True)
        os.replace(tmp, path)
        for old in path.parent.glob(f"{path.name.rsplit('-', 1)[0]}-*.npz"):
            old.unlink(missing_ok=True)
    except OSError:
        pass                          # unwritable (or another process won the race): no cache
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def load_shape_model(model: Path, cache: bool = True, strict: bool = True,
                     kernel: str = "auto") -> ShapeModel | None:
    """The :class:`ShapeModel` of the dlib file ``model``: from the cache when there (a
    regular model file only), else read from the file (about as long as dlib's own load)
    and cached.  TrackerError when the file is not a shape predictor.  When numba fails
    (missing, or cannot compile or load its code): TrackerError if ``strict``, else a
    warning in the log and None (the caller uses dlib's own fit).  ``kernel``: "auto" (the
    C library of :mod:`.ert_c` when it can be built, else numba), "c" or "numba"."""
    if kernel not in ("auto", "c", "numba"):
        raise ValueError(f"kernel {kernel!r}: allowed auto, c, numba")
    try:
        return _load(model, cache, kernel)
    except TrackerError:
        raise                      # not a model file: dlib's fit would refuse it too
    except Exception as err:  # numba missing, or failing to compile or load its code
        if strict:
            raise TrackerError(f"dlib tracker: the compiled fit is unavailable: {type(err).__name__}: "
                               f"{err}") from err
        log.warning("the compiled 68-point fit is unavailable (%s: %s); using dlib's",
                    type(err).__name__, err)
        return None


def _load(model: Path, cache: bool, kernel: str) -> ShapeModel:
    use_cache = cache and model.is_file()
    path = cache_path(model) if use_cache else None
    if path is not None and path.is_dir():
        try:
            return ShapeModel(_read_cache(path), kernel)
        except (OSError, ValueError, EOFError):
            pass                      # a damaged cache is rebuilt
    try:
        sm = ShapeModel(read_dat(model), kernel)
    except ValueError as err:
        raise TrackerError(f"dlib tracker: cannot load model {model}: not a dlib shape predictor ({err})") from err
    if path is not None:
        _write_cache(path, sm)
    return sm
