"""A take as a glTF animation on a character.

Consumes a :class:`~faced.export.take.Take` and a character glb (its JSON and BIN chunk);
emits a new glb: the character unchanged plus one animation ``faced take`` with

* a ``weights`` channel for every node whose mesh has morph targets, the targets' names
  (``mesh.extras.targetNames``) matched to ARKit channels through the character profile
  (ARKit names in any case or with ``_L``/``_R`` spellings by default);
* a ``rotation`` channel for the head node (named ``Head``, or ``...head``) composed with
  its rest rotation, and for ``EyeLeft``/``EyeRight`` (or ``LeftEye``/``eye_L`` ...) from
  the gaze angles, or from the eyeLook weights when the take has no gaze.

Linear interpolation, times in seconds from the first frame.  Pure numpy.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from faced import channels
from faced.character.glb import FLOAT, GltfError, read_glb, write_glb
from faced.export.take import Take
from faced.retarget.options import LOOK_MAX

HEAD_EXACT = re.compile(r"^head$", re.IGNORECASE)
HEAD_LOOSE = re.compile(r"(^|[:_.|])head$", re.IGNORECASE)
EYE = {"left": re.compile(r"(^|[:_.|])(eye[_.\- ]?l(eft)?|left[_.\- ]?eye)$", re.IGNORECASE),
       "right": re.compile(r"(^|[:_.|])(eye[_.\- ]?r(ight)?|right[_.\- ]?eye)$", re.IGNORECASE)}
#: A take without gaze angles (an ARKit source's eyeLook* alone): the eye angle of weight 1, the gaze's
#: own convention (eyeLook* = angle / look_max, docs/fidelity.md round 35): the default of
#: :func:`export_animation`'s ``look_max`` (``faced export --config``: the config's gaze look_max)
EYE_YAW_DEG = EYE_PITCH_DEG = LOOK_MAX


@dataclass
class ExportReport:
    frames: int = 0
    duration: float = 0.0
    morph_nodes: list[str] = field(default_factory=list)
    matched: dict[str, int] = field(default_factory=dict)   # mesh name -> targets driven
    unmatched: dict[str, list[str]] = field(default_factory=dict)
    head_node: str | None = None
    eye_nodes: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


# ---- quaternions (x, y, z, w) ------------------------------------------------------------
def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ax, ay, az, aw = np.moveaxis(np.asarray(a, dtype=float), -1, 0)
    bx, by, bz, bw = np.moveaxis(np.asarray(b, dtype=float), -1, 0)
    return np.stack([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz], axis=-1)


def qinv(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    return q * np.array([-1.0, -1.0, -1.0, 1.0])


def euler_quats(yaw: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """q_yaw(+Y) * q_pitch(-X) per frame (faced's convention, no roll)."""
    hy, hp = np.radians(yaw) / 2, np.radians(-np.asarray(pitch)) / 2
    qy = np.stack([np.zeros_like(hy), np.sin(hy), np.zeros_like(hy), np.cos(hy)], -1)
    qp = np.stack([np.sin(hp), np.zeros_like(hp), np.zeros_like(hp), np.cos(hp)], -1)
    return qmul(qy, qp)


def canonical_target(name: str) -> str | None:
    """ARKit name of a morph target name: any case, _L/_R, a ``prefix.``/``prefix:`` cut."""
    for cand in (name, re.split(r"[.:|]", name)[-1]):
        c = channels.canonical(cand)
        if c is not None and channels.INDEX[c] < channels.N_ARKIT:
            return c
    return None


def target_matrix(names: list[str], profile: Any | None) -> tuple[np.ndarray, list[str]]:
    """(targets x 52 coefficients, unmatched names) for a mesh's target names."""
    m = np.zeros((len(names), channels.N_ARKIT))
    unmatched = []
    table = profile.as_dict() if profile is not None and not profile.identity else None
    lower = {k.lower(): v for k, v in (table or {}).items()}
    for i, name in enumerate(names):
        if table is not None and name.lower() in lower:
            for arkit, coef in lower[name.lower()].items():
                m[i, channels.INDEX[arkit]] = coef
            continue
        c = canonical_target(name) if table is None else None
        if c is None:
            unmatched.append(name)
        else:
            m[i, channels.INDEX[c]] = 1.0
    return m, unmatched


def _node_rotation(node: dict) -> np.ndarray:
    return np.array(node.get("rotation", [0.0, 0.0, 0.0, 1.0]), dtype=float)


def _parents(doc: dict) -> dict[int, int]:
    out = {}
    for i, n in enumerate(doc.get("nodes", [])):
        for c in n.get("children", []):
            out[c] = i
    return out


def _rotation_in_model(doc: dict, parents: dict[int, int], index: int) -> np.ndarray:
    """The rest rotation of node ``index``'s parent chain (not the node itself)."""
    q = np.array([0.0, 0.0, 0.0, 1.0])
    i = parents.get(index)
    chain = []
    while i is not None:
        chain.append(i)
        i = parents.get(i)
    for j in reversed(chain):
        q = qmul(q, _node_rotation(doc["nodes"][j]))
    return q


def _find(doc: dict, patterns: list[re.Pattern]) -> int | None:
    for pat in patterns:
        for i, n in enumerate(doc.get("nodes", [])):
            if pat.search(n.get("name", "")):
                return i
    return None


def _drive_rotation(doc: dict, parents: dict[int, int], index: int, q: np.ndarray) -> np.ndarray:
    """Per-frame local rotations so the node turns by ``q`` (model frame) from its rest."""
    parent = _rotation_in_model(doc, parents, index)
    rest = _node_rotation(doc["nodes"][index])
    local = qmul(qmul(qinv(parent)[None], q), qmul(parent, rest)[None])
    local /= np.linalg.norm(local, axis=1, keepdims=True)
    # keep consecutive keys in the same hemisphere so LINEAR blends take the short way
    flip = np.cumsum(np.r_[0, (np.einsum("ij,ij->i", local[1:], local[:-1]) < 0)]) % 2 == 1
    local[flip] *= -1
    return local


def export_animation(take: Take, character: bytes, profile: Any | None = None,
                     name: str = "faced take", look_max: float = LOOK_MAX) -> tuple[bytes, ExportReport]:
    """The take as a glTF animation on ``character``; eye angles from the take's gaze, or (a take
    without them) ``look_max`` degrees per eyeLook* weight, the gaze stage's look_max."""
    doc, blob = read_glb(character)
    report = ExportReport(frames=take.n, duration=take.duration)
    buffers = doc.get("buffers") or []
    if buffers and "uri" in buffers[0]:
        raise GltfError("the character's buffer 0 is an external file (uri); allowed: a "
                        "self-contained .glb")
    data = bytearray(blob)
    views = doc.setdefault("bufferViews", [])
    accessors = doc.setdefault("accessors", [])

    def add(array: np.ndarray, gl_type: str, minmax: bool = False) -> int:
        arr = np.ascontiguousarray(array, dtype=np.float32)
        while len(data) % 4:
            data.append(0)
        views.append({"buffer": 0, "byteOffset": len(data), "byteLength": arr.nbytes})
        data.extend(arr.tobytes())
        acc = {"bufferView": len(views) - 1, "componentType": FLOAT,
               "count": int(arr.shape[0]), "type": gl_type}
        if minmax:
            acc["min"] = [float(arr.min())]
            acc["max"] = [float(arr.max())]
        accessors.append(acc)
        return len(accessors) - 1

    times = add(take.times, "SCALAR", minmax=True)
    samplers: list[dict] = []
    chans: list[dict] = []
    meshes = doc.get("meshes", [])
    for ni, node in enumerate(doc.get("nodes", [])):
        if "mesh" not in node:
            continue
        mesh = meshes[node["mesh"]]
        n_targets = len((mesh.get("primitives") or [{}])[0].get("targets", []))
        if not n_targets:
            continue
        names = list((mesh.get("extras") or {}).get("targetNames") or [])
        mesh_name = mesh.get("name", f"mesh {node['mesh']}")
        if len(names) != n_targets:
            report.warnings.append(f"mesh {mesh_name!r} has {n_targets} morph targets but "
                                   f"{len(names)} names in extras.targetNames; not animated")
            continue
        if "matrix" in node:
            report.warnings.append(f"node {node.get('name', ni)!r} uses a matrix; glTF cannot "
                                   "animate it; not animated")
            continue
        m, unmatched = target_matrix(names, profile)
        report.matched[mesh_name] = int((m.sum(axis=1) > 0).sum())
        if unmatched:
            report.unmatched[mesh_name] = unmatched
        out = np.clip(take.weights @ m.T, 0.0, 1.0)          # (frames, targets)
        samplers.append({"input": times, "output": add(out.reshape(-1), "SCALAR"),
                         "interpolation": "LINEAR"})
        chans.append({"sampler": len(samplers) - 1, "target": {"node": ni, "path": "weights"}})
        report.morph_nodes.append(node.get("name", str(ni)))
    if not report.morph_nodes:
        report.warnings.append("the character has no morph targets with names: no weights animated")

    parents = _parents(doc)
    head = _find(doc, [HEAD_EXACT, HEAD_LOOSE])
    rotations: list[tuple[int, np.ndarray]] = []
    if head is not None and "matrix" not in doc["nodes"][head]:
        rotations.append((head, take.head_quat))
        report.head_node = doc["nodes"][head].get("name")
    else:
        report.warnings.append("no node named Head: head rotation not animated")
    w = take.weights
    ix = channels.INDEX
    for k, side in enumerate(("left", "right")):
        eye = _find(doc, [EYE[side]])
        if eye is None or "matrix" in doc["nodes"][eye]:
            continue
        s = "Left" if side == "left" else "Right"
        sign = 1.0 if side == "left" else -1.0
        yaw = sign * look_max * (w[:, ix[f"eyeLookOut{s}"]] - w[:, ix[f"eyeLookIn{s}"]])
        pitch = look_max * (w[:, ix[f"eyeLookUp{s}"]] - w[:, ix[f"eyeLookDown{s}"]])
        known = take.gaze_known
        yaw = np.where(known, take.gaze[:, 2 * k], yaw)
        pitch = np.where(known, take.gaze[:, 2 * k + 1], pitch)
        rotations.append((eye, euler_quats(yaw, pitch)))
        report.eye_nodes.append(doc["nodes"][eye].get("name"))
    ext = doc.get("extensions") or {}
    if "VRM" in ext and "VRMC_vrm" not in ext:
        # VRM 0.x avatars look down -Z: faced's frame is the model's turned 180 degrees about Y
        rotations = [(i, q * np.array([-1.0, 1.0, -1.0, 1.0])) for i, q in rotations]
        report.warnings.append("VRM 0.x avatar (faces -Z): rotations turned into its frame")
    for index, q in rotations:
        local = _drive_rotation(doc, parents, index, q)
        samplers.append({"input": times, "output": add(local, "VEC4"), "interpolation": "LINEAR"})
        chans.append({"sampler": len(samplers) - 1, "target": {"node": index, "path": "rotation"}})

    if not chans:
        raise GltfError("nothing to animate: the character has no named morph targets and no "
                        "Head node; allowed: a glb with mesh.extras.targetNames or a node named Head")
    doc.setdefault("animations", []).append({"name": name, "samplers": samplers, "channels": chans})
    if buffers:
        buffers[0]["byteLength"] = len(data)
    else:
        doc["buffers"] = [{"byteLength": len(data)}]
    doc.setdefault("asset", {"version": "2.0"})
    return write_glb(doc, bytes(data)), report


__all__ = ["HEAD_EXACT",
           "HEAD_LOOSE",
           "EYE",
           "ExportReport",
           "qmul",
           "qinv",
           "euler_quats",
           "canonical_target",
           "target_matrix",
           "export_animation"]
