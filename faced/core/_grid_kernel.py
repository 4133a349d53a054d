"""The natural-neighbour grid query as a small CPython extension: the cell lookup and the
bilinear blend of :class:`faced.core.natural_neighbour.NaturalNeighbours` (method
``"grid"``) in one C call that returns a new numpy array, about a fifth of the Python
query's time (bench/rig.py measures both).

The extension is built once per machine by the system's C compiler into faced's cache
(:class:`faced.native.NativeLibrary`: ``$XDG_CACHE_HOME/faced/nn_grid-KEY.so``, KEY a hash of
the source, the flags, the Python ABI and the numpy headers) and loaded as a module.  It
needs Python's and numpy's C headers; without them, without a compiler, when the build
fails, or with ``FACED_RIG_KERNEL=python``, :func:`accelerate` returns the Python query
unchanged (it stays the reference: tests/core/test_grid_kernel.py compares the two), and
:data:`last_error` says why.

The C query handles the plain cells, points outside the domain (clamped) and any number
that converts to a float; it hands the call to the Python query for what that query does
beyond a table lookup: the cells within the refinement radius of a site, NaN (the Python
query raises its :class:`~faced.core.natural_neighbour.SiteError`), and arguments that are
not numbers.  The blend is ``k0 + fx k1 + fy k2 + fx fy k3`` per site in that order
(``-ffp-contract=off``), the Python query's dot of the same four factors: results agree
to the last bits.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import os
import re
import sysconfig
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

__all__ = ["SOURCE", "accelerate", "extension", "last_error"]

SOURCE = r"""
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stddef.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

typedef struct {
    PyObject_HEAD
    vectorcallfunc vectorcall;
    double x0, y0, x1, y1, sx, sy;
    Py_ssize_t last, top, n;
    Py_buffer coef;            /* (cells, 4, n) float64: k0, k1, k2, k3 per cell */
    Py_buffer plain;           /* (cells,) bytes: 1 where the table alone answers */
    int have_coef, have_plain;
    PyObject *fallback;        /* the Python query: refined cells, NaN, non-numbers */
} Grid;

static double as_double(PyObject *o, int *ok)
{
    if (PyFloat_CheckExact(o))
        return PyFloat_AS_DOUBLE(o);
    double v = PyFloat_AsDouble(o);
    if (v == -1.0 && PyErr_Occurred()) {
        PyErr_Clear();
        *ok = 0;
    }
    return v;
}

static PyObject *grid_vectorcall(PyObject *self, PyObject *const *args, size_t nargsf, PyObject *kwnames)
{
    Grid *g = (Grid *)self;
    if (PyVectorcall_NARGS(nargsf) != 2 || kwnames != NULL)
        return PyObject_Vectorcall(g->fallback, args, nargsf, kwnames);
    int ok = 1;
    double x = as_double(args[0], &ok), y = as_double(args[1], &ok);
    if (!ok || !(x == x && y == y))
        return PyObject_Vectorcall(g->fallback, args, nargsf, kwnames);
    if (x < g->x0) x = g->x0; else if (x > g->x1) x = g->x1;
    if (y < g->y0) y = g->y0; else if (y > g->y1) y = g->y1;
    double u = (x - g->x0) * g->sx, v = (y - g->y0) * g->sy;
    Py_ssize_t c = (Py_ssize_t)u, r = (Py_ssize_t)v;
    if (c > g->top) c = g->top;
    if (r > g->top) r = g->top;
    double fx = u - (double)c, fy = v - (double)r, fxy = fx * fy;
    Py_ssize_t cell = r * g->last + c;
    if (!((const unsigned char *)g->plain.buf)[cell])
        return PyObject_Vectorcall(g->fallback, args, nargsf, kwnames);
    npy_intp n = (npy_intp)g->n;
    PyObject *out = PyArray_SimpleNew(1, &n, NPY_DOUBLE);
    if (out == NULL)
        return NULL;
    double *o = (double *)PyArray_DATA((PyArrayObject *)out);
    const double *k = (const double *)g->coef.buf + cell * 4 * g->n;
    for (Py_ssize_t i = 0; i < g->n; i++)
        o[i] = k[i] + fx * k[g->n + i] + fy * k[2 * g->n + i] + fxy * k[3 * g->n + i];
    return out;
}

static int grid_traverse(PyObject *self, visitproc visit, void *arg)
{
    Grid *g = (Grid *)self;
    Py_VISIT(g->fallback);
    if (g->have_coef) Py_VISIT(g->coef.obj);
    if (g->have_plain) Py_VISIT(g->plain.obj);
    return 0;
}

static int grid_clear(PyObject *self)
{
    Grid *g = (Grid *)self;
    Py_CLEAR(g->fallback);
    if (g->have_coef) { PyBuffer_Release(&g->coef); g->have_coef = 0; }
    if (g->have_plain) { PyBuffer_Release(&g->plain); g->have_plain = 0; }
    return 0;
}

static void grid_dealloc(PyObject *self)
{
    PyObject_GC_UnTrack(self);
    grid_clear(self);
    Py_TYPE(self)->tp_free(self);
}

/* Grid(coef, plain, x0, y0, x1, y1, sx, sy, last, fallback) */
static PyObject *grid_new(PyTypeObject *type, PyObject *args, PyObject *kwds)
{
    PyObject *coef, *plain, *fallback;
    double x0, y0, x1, y1, sx, sy;
    Py_ssize_t last;
    if (kwds != NULL && PyDict_GET_SIZE(kwds) > 0) {
        PyErr_SetString(PyExc_TypeError, "Grid() takes positional arguments only");
        return NULL;
    }
    if (!PyArg_ParseTuple(args, "OOddddddnO", &coef, &plain, &x0, &y0, &x1, &y1, &sx, &sy, &last, &fallback))
        return NULL;
    if (!PyCallable_Check(fallback) || last < 1) {
        PyErr_SetString(PyExc_ValueError, "Grid(): fallback must be callable and last >= 1");
        return NULL;
    }
    Grid *g = (Grid *)type->tp_alloc(type, 0);
    if (g == NULL)
        return NULL;
    g->vectorcall = grid_vectorcall;
    if (PyObject_GetBuffer(coef, &g->coef, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | PyBUF_ND) < 0)
        goto fail;
    g->have_coef = 1;
    if (PyObject_GetBuffer(plain, &g->plain, PyBUF_C_CONTIGUOUS) < 0)
        goto fail;
    g->have_plain = 1;
    Py_ssize_t cells = last * last;
    if (g->coef.ndim != 3 || strcmp(g->coef.format, "d") != 0 || g->coef.shape[0] != cells
            || g->coef.shape[1] != 4 || g->plain.len != cells) {
        PyErr_Format(PyExc_ValueError, "Grid(): coef must be float64 (%zd, 4, n) and plain %zd bytes",
                     cells, cells);
        goto fail;
    }
    g->x0 = x0; g->y0 = y0; g->x1 = x1; g->y1 = y1; g->sx = sx; g->sy = sy;
    g->last = last; g->top = last - 1; g->n = g->coef.shape[2];
    Py_INCREF(fallback);
    g->fallback = fallback;
    return (PyObject *)g;
fail:
    Py_DECREF(g);
    return NULL;
}

static PyTypeObject GridType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "faced_nn_grid.Grid",
    .tp_doc = "A natural-neighbour grid query: Grid(...)(x, y) -> weights",
    .tp_basicsize = sizeof(Grid),
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_GC | Py_TPFLAGS_HAVE_VECTORCALL,
    .tp_vectorcall_offset = offsetof(Grid, vectorcall),
    .tp_call = PyVectorcall_Call,
    .tp_new = grid_new,
    .tp_traverse = grid_traverse,
    .tp_clear = grid_clear,
    .tp_dealloc = grid_dealloc,
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "faced_nn_grid", NULL, -1, NULL};

PyMODINIT_FUNC PyInit_faced_nn_grid(void)
{
    import_array();
    if (PyType_Ready(&GridType) < 0)
        return NULL;
    PyObject *m = PyModule_Create(&module);
    if (m == NULL)
        return NULL;
    Py_INCREF(&GridType);
    if (PyModule_AddObject(m, "Grid", (PyObject *)&GridType) < 0) {
        Py_DECREF(&GridType);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
"""

last_error = ""
_NAME = "faced_nn_grid"


def _flags() -> tuple[str, ...]:
    py_inc = sysconfig.get_paths()["include"]
    abi = re.sub(r"[^A-Za-z0-9_]", "_", str(sysconfig.get_config_var("SOABI") or "py"))
    npv = re.sub(r"[^A-Za-z0-9_]", "_", np.__version__)
    return ("-O2", "-shared", "-fPIC", "-ffp-contract=off", "-fno-fast-math", f"-I{py_inc}",
            f"-I{np.get_include()}", f"-DFACED_PYABI_{abi}", f"-DFACED_NUMPY_{npv}")


def _load(path: Path) -> ModuleType:
    loader = importlib.machinery.ExtensionFileLoader(_NAME, str(path))
    spec = importlib.util.spec_from_loader(_NAME, loader)
    if spec is None:
        raise RuntimeError(f"cannot load {path}")
    try:
        mod = importlib.util.module_from_spec(spec)
        loader.exec_module(mod)
    except ImportError as err:
        raise RuntimeError(f"cannot load {path}: {err}") from err
    return mod


_LIBRARY: Any = None


def extension() -> ModuleType | None:
    """The built extension, or None with :data:`last_error` saying why."""
    global last_error, _LIBRARY
    if os.environ.get("FACED_RIG_KERNEL", "").lower() == "python":
        last_error = "FACED_RIG_KERNEL=python"
        return None
    if not Path(sysconfig.get_paths()["include"], "Python.h").is_file():
        last_error = f"no Python C headers (Python.h) in {sysconfig.get_paths()['include']}"
        return None
    if _LIBRARY is None:
        from faced.native import NativeLibrary

        _LIBRARY = NativeLibrary("nn_grid", SOURCE, _flags(), _load)
    mod: ModuleType | None = _LIBRARY.get()
    last_error = _LIBRARY.last_error if mod is None else ""
    return mod


def accelerate(query: Callable[[float, float], np.ndarray], coef: np.ndarray, plain: np.ndarray,
               bounds: tuple[float, float, float, float], scale: tuple[float, float, int]
               ) -> Callable[[float, float], np.ndarray]:
    """The C query over ``coef`` ((cells, 4, n) bilinear coefficients) where ``plain`` (one
    bool per cell) is true, ``query`` everywhere else; ``query`` itself when there is no
    extension."""
    mod = extension()
    if mod is None:
        return query
    x0, y0, x1, y1 = bounds
    sx, sy, last = scale
    grid: Callable[[float, float], np.ndarray] = mod.Grid(
        np.ascontiguousarray(coef, dtype=np.float64), np.ascontiguousarray(plain, dtype=np.uint8).tobytes(),
        x0, y0, x1, y1, sx, sy, last, query)
    return grid
