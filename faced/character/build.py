"""Assemble the reference head into a glb.

Consumes the parts (:mod:`faced.character.skin`, :mod:`faced.character.parts`) and the
morph targets (:mod:`faced.character.targets`); emits GLB bytes with:

* node ``Neck`` (static), node ``Head`` (the one to rotate; its origin is the top of the
  neck) with children ``Face`` (mesh ``Face``: skin, lips, lids, brows, teeth, tongue,
  mouth; 52 morph targets named in ``mesh.extras.targetNames``), ``EyeLeft`` and
  ``EyeRight`` (mesh ``Eye``; rotate these nodes to aim the eyes);
* PBR materials per surface and vertex colours (COLOR_0) for the skin's lips and cheeks;
* POSITION and NORMAL target deltas as sparse accessors (only the vertices that move).

Pure numpy + :mod:`faced.character.glb`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from faced.channels import ARKIT_NAMES
from faced.character import parts as pt
from faced.character.glb import ARRAY_BUFFER, GltfBuilder
from faced.character.mesh import merge, vertex_normals
from faced.character.skin import build_skin
from faced.character.targets import face_targets

#: The rotation pivot of the Head node (top of the neck) in the head's frame.
HEAD_PIVOT = np.array([0.0, -0.064, -0.024])

MATERIALS = {
    # name: (linear base colour, roughness, double sided)
    "skin": ((1.0, 1.0, 1.0), 0.62, False),
    "brow": ((0.055, 0.030, 0.018), 0.9, True),
    "teeth": ((0.86, 0.83, 0.76), 0.35, True),
    "tongue": ((0.62, 0.20, 0.20), 0.55, False),
    "mouth": ((0.07, 0.012, 0.012), 0.9, True),
    "sclera": ((0.88, 0.87, 0.84), 0.25, False),
    "iris": ((0.09, 0.24, 0.36), 0.3, False),
    "pupil": ((0.01, 0.01, 0.012), 0.2, False),
}


def face_parts():
    upper, lower = pt.teeth()
    return [build_skin(), pt.lids(1.0), pt.lids(-1.0), pt.brow(1.0), pt.brow(-1.0),
            upper, lower, pt.tongue(), pt.mouth_cavity()]


def face_geometry():
    """(pos, colour, {material: triangles}, attrs, part ranges, {name: delta})."""
    parts = face_parts()
    pos, color, tris, attrs, ranges = merge(parts)
    return pos, color, tris, attrs, ranges, face_targets(pos, attrs, ranges)


def build_head() -> bytes:
    """The reference head as GLB bytes (deterministic)."""
    pos, color, tris, _attrs, _ranges, deltas = face_geometry()
    all_tris = np.concatenate(list(tris.values()))
    normals = vertex_normals(pos, all_tris)

    b = GltfBuilder()
    mat_index = {}
    for name, (rgb, rough, double) in MATERIALS.items():
        m: dict[str, Any] = {"name": name, "pbrMetallicRoughness": {
            "baseColorFactor": [*rgb, 1.0], "metallicFactor": 0.0, "roughnessFactor": rough}}
        if double:
            m["doubleSided"] = True
        mat_index[name] = b.add("materials", m)

    # one primitive per material, each with only its own vertices (small morph textures)
    prims = []
    moved_normals = {name: vertex_normals(pos + deltas[name], all_tris) - normals for name in ARKIT_NAMES}
    for mat, tri in tris.items():
        used = np.unique(tri)
        remap = np.full(len(pos), -1)
        remap[used] = np.arange(used.size)
        targets = [{"POSITION": b.add_sparse_vec3(deltas[name][used], minmax=True, eps=1e-6),
                    "NORMAL": b.add_sparse_vec3(moved_normals[name][used], minmax=False, eps=2e-3)}
                   for name in ARKIT_NAMES]
        prims.append({"attributes": {
            "POSITION": b.add_accessor(pos[used], target=ARRAY_BUFFER, minmax=True),
            "NORMAL": b.add_accessor(normals[used], target=ARRAY_BUFFER),
            "COLOR_0": b.add_accessor(color[used], target=ARRAY_BUFFER)},
            "indices": b.add_indices(remap[tri]), "material": mat_index[mat], "targets": targets})
    face_mesh = b.add("meshes", {"name": "Face", "primitives": prims,
                                 "weights": [0.0] * len(ARKIT_NAMES),
                                 "extras": {"targetNames": list(ARKIT_NAMES)}})

    eye_prims = []
    for mat, (epos, etri) in pt.eyeball().items():
        eye_prims.append({"attributes": {
            "POSITION": b.add_accessor(epos, target=ARRAY_BUFFER, minmax=True),
            "NORMAL": b.add_accessor(vertex_normals(epos, etri), target=ARRAY_BUFFER)},
            "indices": b.add_indices(etri), "material": mat_index[mat]})
    eye_mesh = b.add("meshes", {"name": "Eye", "primitives": eye_prims})

    npos, ntri = pt.neck()
    neck_mesh = b.add("meshes", {"name": "Neck", "primitives": [{"attributes": {
        "POSITION": b.add_accessor(npos, target=ARRAY_BUFFER, minmax=True),
        "NORMAL": b.add_accessor(vertex_normals(npos, ntri), target=ARRAY_BUFFER),
        "COLOR_0": b.add_accessor(np.repeat(color[:1], len(npos), 0), target=ARRAY_BUFFER)},
        "indices": b.add_indices(ntri), "material": mat_index["skin"]}]})

    pivot = [float(v) for v in HEAD_PIVOT]
    face_node = b.add("nodes", {"name": "Face", "mesh": face_mesh,
                                "translation": [-v for v in pivot]})
    eye_nodes = []
    for name, s in (("EyeLeft", 1.0), ("EyeRight", -1.0)):
        c = pt.eye_centre(s) - HEAD_PIVOT
        eye_nodes.append(b.add("nodes", {"name": name, "mesh": eye_mesh,
                                         "translation": [float(v) for v in c]}))
    head = b.add("nodes", {"name": "Head", "translation": pivot,
                           "children": [face_node, *eye_nodes]})
    neck = b.add("nodes", {"name": "Neck", "mesh": neck_mesh})
    root = b.add("nodes", {"name": "FacedHead", "children": [neck, head]})
    b.add("scenes", {"name": "faced reference head", "nodes": [root]})
    b.doc["scene"] = 0
    b.doc["asset"]["extras"] = {"faced": "reference head generated by `faced character`; "
                                         "52 ARKit morph targets on mesh Face"}
    return b.to_glb()


__all__ = ["HEAD_PIVOT", "MATERIALS", "face_parts", "face_geometry", "build_head"]
