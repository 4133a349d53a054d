"""MediaPipe's canonical face at the 68 iBUG points, read from the face_landmarker.task file.

MediaPipe's landmarks are projections of its face mesh, a deformation of one canonical 3D
face; that face's depths are what its 2D points carry, so the retargeter's personalised
pose model takes its depths from it (docs/fidelity.md, round 8) instead of faced's generic
face.  The canonical mesh is in the task bundle (a zip) as
``geometry_pipeline_metadata_landmarks.binarypb``: a protocol-buffer message whose field 1
(canonical_mesh) holds field 3 (vertex_buffer), packed little-endian float32 x, y, z, u, v
per vertex in centimetres (+x the subject's left, +y up, +z out of the face).  Read with a
few lines of the protocol-buffer wire format (no protobuf dependency).

Pure module: numpy and the standard library.
"""

from __future__ import annotations

import functools
import zipfile
from pathlib import Path

import numpy as np

from faced.devices.trackers.base import TrackerError

__all__ = ["canonical_face", "GEOMETRY_FILE"]

GEOMETRY_FILE = "geometry_pipeline_metadata_landmarks.binarypb"


def _varint(b: bytes, i: int) -> tuple[int, int]:
    v = s = 0
    while True:
        if i >= len(b):
            raise ValueError("truncated varint")
        c = b[i]
        i += 1
        v |= (c & 0x7F) << s
        s += 7
        if c < 0x80:
            return v, i


def _fields(b: bytes) -> list[tuple[int, bytes | int]]:
    """(field number, value) of one message, in order (wire types 0, 1, 2, 5)."""
    out: list[tuple[int, bytes | int]] = []
    i = 0
    while i < len(b):
        key, i = _varint(b, i)
        wt, size = key & 7, {1: 8, 5: 4}.get(key & 7, 0)
        if wt == 0:
            v, i = _varint(b, i)
            out.append((key >> 3, v))
            continue
        if wt == 2:
            size, i = _varint(b, i)
        elif not size:
            raise ValueError(f"unsupported wire type {wt}")
        out.append((key >> 3, b[i:i + size]))
        i += size
    return out


@functools.cache
def canonical_face(task: Path | str) -> np.ndarray:
    """(68, 3) millimetres, head frame (+X the subject's left, +Y up, +Z out of the face):
    the canonical mesh of the ``face_landmarker.task`` at ``task``, at the vertices of
    :data:`faced.devices.trackers.mediapipe.MESH_TO_IBUG68`.  TrackerError when the file
    has no readable canonical mesh."""
    from faced.devices.trackers.mediapipe import MESH_TO_IBUG68
    try:
        meta = zipfile.ZipFile(task).read(GEOMETRY_FILE)
        mesh = next(v for f, v in _fields(meta) if f == 1 and isinstance(v, bytes))
        floats = b"".join(v for f, v in _fields(mesh) if f == 3 and isinstance(v, bytes))
        vertices = np.frombuffer(floats, dtype="<f4").reshape(-1, 5)[:, :3].astype(float)
    except (OSError, KeyError, StopIteration, ValueError, zipfile.BadZipFile) as err:
        raise TrackerError(f"mediapipe tracker: no canonical face mesh in {task} ({GEOMETRY_FILE}: {err})") from err
    if vertices.shape[0] < 468 or not np.isfinite(vertices).all():
        raise TrackerError(f"mediapipe tracker: canonical mesh in {task} has {vertices.shape[0]} vertices, "
                           "expected 468 finite ones")
    face: np.ndarray = vertices[list(MESH_TO_IBUG68)] * 10.0
    face.setflags(write=False)
    return face
