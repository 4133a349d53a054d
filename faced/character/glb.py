"""A small glTF 2.0 binary (.glb) writer and reader.

:class:`GltfBuilder` consumes numpy arrays (positions, indices, morph target deltas,
animation keys) and emits the glTF JSON document plus one binary buffer;
:func:`write_glb` packs them into the GLB container (12-byte header, a JSON chunk and a
BIN chunk, each 4-byte aligned).  :func:`read_glb` does the reverse and
:func:`read_accessor` decodes an accessor (dense or sparse) back into an array.

Pure module: standard library and numpy only.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from faced.errors import FacedError

GLB_MAGIC = 0x46546C67  # b"glTF"
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942

FLOAT = 5126
UNSIGNED_INT = 5125
UNSIGNED_SHORT = 5123
UNSIGNED_BYTE = 5121
ARRAY_BUFFER = 34962
ELEMENT_ARRAY_BUFFER = 34963

_TYPE_OF_WIDTH = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4", 16: "MAT4"}
_WIDTH_OF_TYPE = {v: k for k, v in _TYPE_OF_WIDTH.items()}
_DTYPE_OF_COMPONENT = {FLOAT: np.float32, UNSIGNED_INT: np.uint32,
                       UNSIGNED_SHORT: np.uint16, UNSIGNED_BYTE: np.uint8,
                       5122: np.int16, 5120: np.int8}


class GltfError(FacedError):
    """A glb file cannot be read (bad container, missing buffer, bad accessor)."""


@dataclass
class GltfBuilder:
    """Accumulates a glTF document and its binary buffer.

    Every ``add_*`` method returns the index of what it added.  Arrays are copied into
    the buffer 4-byte aligned; float accessors get ``min``/``max`` where glTF needs them.
    """

    doc: dict[str, Any] = field(default_factory=lambda: {
        "asset": {"version": "2.0", "generator": "faced"},
        "scenes": [], "nodes": [], "meshes": [], "materials": [],
        "accessors": [], "bufferViews": [], "buffers": [],
    })
    blob: bytearray = field(default_factory=bytearray)

    def _view(self, data: bytes, target: int | None = None) -> int:
        while len(self.blob) % 4:
            self.blob.append(0)
        view: dict[str, Any] = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        self.blob.extend(data)
        self.doc["bufferViews"].append(view)
        return len(self.doc["bufferViews"]) - 1

    def add_accessor(self, array: np.ndarray, *, target: int | None = None,
                     minmax: bool = False) -> int:
        """A dense accessor for a (count,) or (count, width) array of float32/uint."""
        arr = np.ascontiguousarray(array)
        if arr.dtype.kind == "f":
            arr = arr.astype(np.float32)
            comp = FLOAT
        elif arr.dtype == np.uint16:
            comp = UNSIGNED_SHORT
        else:
            arr = arr.astype(np.uint32)
            comp = UNSIGNED_INT
        width = 1 if arr.ndim == 1 else arr.shape[1]
        acc: dict[str, Any] = {"bufferView": self._view(arr.tobytes(), target),
                               "componentType": comp, "count": int(arr.shape[0]),
                               "type": _TYPE_OF_WIDTH[width]}
        if minmax:
            flat = arr.reshape(arr.shape[0], width)
            acc["min"] = [float(v) for v in flat.min(axis=0)]
            acc["max"] = [float(v) for v in flat.max(axis=0)]
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def add_indices(self, triangles: np.ndarray) -> int:
        flat = np.asarray(triangles, dtype=np.uint32).reshape(-1)
        return self.add_accessor(flat, target=ELEMENT_ARRAY_BUFFER)

    def add_sparse_vec3(self, delta: np.ndarray, minmax: bool, eps: float = 1e-7) -> int:
        """A VEC3 float accessor that is zero except where ``delta`` moves.

        Vertices whose delta is below ``eps`` are left out (a sparse accessor over an
        implicit zero buffer); a delta that moves nothing becomes an accessor without a
        buffer view, which glTF defines as all zeros.
        """
        d = np.asarray(delta, dtype=np.float32)
        moved = np.flatnonzero(np.abs(d).max(axis=1) > eps)
        acc: dict[str, Any] = {"componentType": FLOAT, "count": int(d.shape[0]), "type": "VEC3"}
        if minmax:
            full = np.where(np.abs(d) > eps, d, 0.0)
            acc["min"] = [float(v) for v in full.min(axis=0)]
            acc["max"] = [float(v) for v in full.max(axis=0)]
        if moved.size:
            acc["sparse"] = {
                "count": int(moved.size),
                "indices": {"bufferView": self._view(moved.astype(np.uint32).tobytes()),
                            "componentType": UNSIGNED_INT},
                "values": {"bufferView": self._view(np.ascontiguousarray(d[moved]).tobytes())},
            }
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def add(self, kind: str, item: dict[str, Any]) -> int:
        self.doc.setdefault(kind, []).append(item)
        return len(self.doc[kind]) - 1

    def to_glb(self) -> bytes:
        doc = dict(self.doc)
        doc["buffers"] = [{"byteLength": len(self.blob)}]
        for key in [k for k, v in doc.items() if isinstance(v, list) and not v]:
            del doc[key]
        return write_glb(doc, bytes(self.blob))


def write_glb(doc: dict[str, Any], blob: bytes) -> bytes:
    """Pack a glTF JSON document and its single binary buffer into GLB bytes."""
    js = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    js += b" " * (-len(js) % 4)
    bin_ = bytes(blob) + b"\0" * (-len(blob) % 4)
    total = 12 + 8 + len(js) + (8 + len(bin_) if bin_ else 0)
    out = bytearray(struct.pack("<III", GLB_MAGIC, 2, total))
    out += struct.pack("<II", len(js), CHUNK_JSON) + js
    if bin_:
        out += struct.pack("<II", len(bin_), CHUNK_BIN) + bin_
    return bytes(out)


def read_glb(data: bytes) -> tuple[dict[str, Any], bytes]:
    """Split GLB bytes into (JSON document, BIN chunk bytes)."""
    if len(data) < 20:
        raise GltfError(f"not a glb file: {len(data)} bytes; a glb starts with a 12-byte header")
    magic, version, length = struct.unpack_from("<III", data, 0)
    if magic != GLB_MAGIC:
        raise GltfError(f"not a glb file: magic {data[:4]!r}; allowed: b'glTF' (binary glTF 2.0)")
    if version != 2:
        raise GltfError(f"glb version {version}; allowed: 2")
    if length > len(data):
        raise GltfError(f"glb header says {length} bytes but the file has {len(data)}")
    offset, doc, blob = 12, None, b""
    while offset + 8 <= length:
        clen, ctype = struct.unpack_from("<II", data, offset)
        chunk = data[offset + 8: offset + 8 + clen]
        if ctype == CHUNK_JSON:
            try:
                doc = json.loads(chunk.decode("utf-8"))
            except (UnicodeDecodeError, json.JSONDecodeError) as err:
                raise GltfError(f"glb JSON chunk is not valid JSON: {err}") from err
        elif ctype == CHUNK_BIN and not blob:
            blob = bytes(chunk)
        offset += 8 + clen + (-clen % 4)
    if doc is None:
        raise GltfError("glb has no JSON chunk")
    return doc, blob


def read_accessor(doc: dict[str, Any], blob: bytes, index: int) -> np.ndarray:
    """Decode accessor ``index`` (dense, zero-initialised or sparse) into an array."""
    acc = doc["accessors"][index]
    width = _WIDTH_OF_TYPE[acc["type"]]
    dtype = np.dtype(_DTYPE_OF_COMPONENT[acc["componentType"]])
    count = acc["count"]

    def view_array(view_index: int, byte_offset: int, n: int, dt: np.dtype, w: int) -> np.ndarray:
        view = doc["bufferViews"][view_index]
        if view.get("buffer", 0) != 0:
            raise GltfError(f"bufferView {view_index} uses buffer {view['buffer']}; only the glb's own buffer is read")
        start = view.get("byteOffset", 0) + byte_offset
        stride = view.get("byteStride", 0) or dt.itemsize * w
        if stride == dt.itemsize * w:
            raw = np.frombuffer(blob, dtype=dt, count=n * w, offset=start)
            return raw.reshape(n, w) if w > 1 else raw.copy()
        rows = [np.frombuffer(blob, dtype=dt, count=w, offset=start + i * stride) for i in range(n)]
        return np.stack(rows)

    if "bufferView" in acc:
        out = np.array(view_array(acc["bufferView"], acc.get("byteOffset", 0), count, dtype, width))
    else:
        out = np.zeros((count, width) if width > 1 else count, dtype=dtype)
    sparse = acc.get("sparse")
    if sparse:
        n = sparse["count"]
        ii = sparse["indices"]
        idx = view_array(ii["bufferView"], ii.get("byteOffset", 0), n,
                         np.dtype(_DTYPE_OF_COMPONENT[ii["componentType"]]), 1)
        vv = sparse["values"]
        vals = view_array(vv["bufferView"], vv.get("byteOffset", 0), n, dtype, width)
        out[idx.astype(np.int64)] = vals
    if acc.get("normalized") and dtype.kind in "ui":
        out = out.astype(np.float32) / float(np.iinfo(dtype).max)  # type: ignore[type-var]
    return out


__all__ = ["GLB_MAGIC",
           "CHUNK_JSON",
           "CHUNK_BIN",
           "FLOAT",
           "UNSIGNED_INT",
           "UNSIGNED_SHORT",
           "UNSIGNED_BYTE",
           "ARRAY_BUFFER",
           "ELEMENT_ARRAY_BUFFER",
           "GltfError",
           "GltfBuilder",
           "write_glb",
           "read_glb",
           "read_accessor"]
