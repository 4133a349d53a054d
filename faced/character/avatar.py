"""Rest poses from the user's avatar: a VRM 0.x / 1.0 file or a glTF with named nodes.

Consumes a ``.vrm``, ``.glb`` or ``.gltf`` file; emits a :class:`faced.wire.vmc.RestPose`
with each humanoid bone's local position and rotation in Unity's frame, so a VMC
receiver's model keeps its own proportions.  Where the bones are:

* VRM 1.0: ``extensions.VRMC_vrm.humanoid.humanBones`` (``{"head": {"node": i}, ...}``);
  the model faces +Z, so glTF -> Unity negates x (UniVRM 1.0's conversion).
* VRM 0.x: ``extensions.VRM.humanoid.humanBones`` (``[{"bone": "head", "node": i}, ...]``);
  the model faces -Z, so glTF -> Unity negates z (UniVRM 0.x's conversion).
* Otherwise nodes named like the bones (``Head``, ``LeftEye`` / ``EyeLeft`` / ``eye.L`` /
  ``J_Adj_L_FaceEye`` ..., any case): glTF's +Z-facing convention, x negated.

A node's ``translation``/``rotation`` (or ``matrix``) is its local transform.  A file that
is not glTF, has no humanoid or lacks Head raises :class:`AvatarError` naming the file
and what is missing; the sink then falls back to the template humanoid.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from faced.character.glb import GltfError, read_glb
from faced.errors import FacedError
from faced.wire.vmc import BoneRest, RestPose, TEMPLATE_HUMANOID

__all__ = ["AvatarError", "load_avatar", "rest_pose_from_gltf"]

_UNITY_BONES = {n.lower(): n for n, _ in TEMPLATE_HUMANOID} | {"upperchest": "UpperChest", "jaw": "Jaw"}
#: VRM 1.0 renamed the thumb bones (metacarpal, proximal, distal = Unity's proximal,
#: intermediate, distal).
_VRM1_THUMBS = {"thumbmetacarpal": "ThumbProximal", "thumbproximal": "ThumbIntermediate",
                "thumbdistal": "ThumbDistal"}
#: Node names accepted for each face bone when the file has no VRM humanoid.
_NODE_NAMES = {
    "Head": ("head", "j_bip_c_head", "mixamorig:head", "head_jnt", "bip01_head", "cc_base_head"),
    "LeftEye": ("lefteye", "eyeleft", "eye_l", "eye.l", "l_eye", "j_adj_l_faceeye", "j_bip_l_eye",
                "mixamorig:lefteye", "cc_base_l_eye"),
    "RightEye": ("righteye", "eyeright", "eye_r", "eye.r", "r_eye", "j_adj_r_faceeye", "j_bip_r_eye",
                 "mixamorig:righteye", "cc_base_r_eye"),
}


class AvatarError(FacedError):
    """The avatar file cannot give rest poses (not glTF, no humanoid, no Head)."""


def _unity_name(vrm_bone: str, vrm1: bool) -> str | None:
    low = vrm_bone.lower()
    if vrm1:
        for side in ("left", "right"):
            if low.startswith(side) and low[len(side):] in _VRM1_THUMBS:
                return side.capitalize() + _VRM1_THUMBS[low[len(side):]]
    return _UNITY_BONES.get(low)


def _quat_from_matrix(m: list[float]) -> tuple[float, float, float, float]:
    """Rotation of a column-major 4x4 glTF matrix (scale divided out)."""
    cols = [m[0:3], m[4:7], m[8:11]]
    s = [math.sqrt(sum(c * c for c in col)) or 1.0 for col in cols]
    r = [[cols[j][i] / s[j] for j in range(3)] for i in range(3)]   # r[row][col]
    tr = r[0][0] + r[1][1] + r[2][2]
    if tr > 0:
        k = 0.5 / math.sqrt(tr + 1.0)
        return ((r[2][1] - r[1][2]) * k, (r[0][2] - r[2][0]) * k, (r[1][0] - r[0][1]) * k, 0.25 / k)
    i = max(range(3), key=lambda a: r[a][a])
    j, k_ = (i + 1) % 3, (i + 2) % 3
    t = math.sqrt(max(0.0, 1.0 + r[i][i] - r[j][j] - r[k_][k_])) * 2
    q = [0.0, 0.0, 0.0, (r[k_][j] - r[j][k_]) / t]
    q[i], q[j], q[k_] = 0.25 * t, (r[j][i] + r[i][j]) / t, (r[k_][i] + r[i][k_]) / t
    return (q[0], q[1], q[2], q[3])


def _numbers(value: Any, n: int, what: str) -> list[float]:
    if (not isinstance(value, list) or len(value) != n
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)):
        raise AvatarError(f"{what}: expected {n} finite numbers, got {value!r}")
    return [float(v) for v in value]


def _local(node: dict[str, Any], what: str) -> tuple[list[float], list[float]]:
    if "matrix" in node:
        m = _numbers(node["matrix"], 16, f"{what}.matrix")
        return m[12:15], list(_quat_from_matrix(m))
    t = _numbers(node.get("translation", [0.0, 0.0, 0.0]), 3, f"{what}.translation")
    r = _numbers(node.get("rotation", [0.0, 0.0, 0.0, 1.0]), 4, f"{what}.rotation")
    return t, r


def _to_unity(t: list[float], r: list[float], flip: str) -> BoneRest:
    if flip == "z":   # VRM 0.x: mirror z
        return BoneRest((t[0], t[1], -t[2]), (-r[0], -r[1], r[2], r[3]))
    return BoneRest((-t[0], t[1], t[2]), (r[0], -r[1], -r[2], r[3]))


def rest_pose_from_gltf(doc: dict[str, Any], source: str) -> RestPose:
    """The humanoid rest pose in a parsed glTF document; AvatarError when there is none."""
    nodes = doc.get("nodes")
    if not isinstance(nodes, list) or not nodes:
        raise AvatarError(f"avatar {source}: the glTF has no nodes, so no Head bone")
    ext: dict[str, Any] = doc["extensions"] if isinstance(doc.get("extensions"), dict) else {}
    bone_nodes: dict[str, int] = {}
    if isinstance(ext.get("VRMC_vrm"), dict):
        kind, flip = "VRM 1.0 (extensions.VRMC_vrm.humanoid.humanBones)", "x"
        vrm1: dict[str, Any] = ext["VRMC_vrm"]
        humanoid = vrm1.get("humanoid")
        human = humanoid.get("humanBones") if isinstance(humanoid, dict) else None
        if not isinstance(human, dict):
            raise AvatarError(f"avatar {source}: VRM 1.0 file without extensions.VRMC_vrm.humanoid.humanBones")
        for bone, ref in human.items():
            name = _unity_name(str(bone), vrm1=True)
            if name and isinstance(ref, dict) and isinstance(ref.get("node"), int):
                bone_nodes[name] = ref["node"]
    elif isinstance(ext.get("VRM"), dict):
        kind, flip = "VRM 0.x (extensions.VRM.humanoid.humanBones)", "z"
        vrm0: dict[str, Any] = ext["VRM"]
        humanoid = vrm0.get("humanoid")
        human = humanoid.get("humanBones") if isinstance(humanoid, dict) else None
        if not isinstance(human, list):
            raise AvatarError(f"avatar {source}: VRM 0.x file without extensions.VRM.humanoid.humanBones")
        for item in human:
            if isinstance(item, dict) and isinstance(item.get("node"), int):
                name = _unity_name(str(item.get("bone", "")), vrm1=False)
                if name:
                    bone_nodes[name] = item["node"]
    else:
        kind, flip = "glTF nodes named Head / LeftEye / RightEye", "x"
        by_name = {str(n.get("name", "")).lower(): i for i, n in enumerate(nodes) if isinstance(n, dict)}
        for bone, aliases in _NODE_NAMES.items():
            idx = next((by_name[a] for a in aliases if a in by_name), None)
            if idx is not None:
                bone_nodes[bone] = idx
        if "Head" not in bone_nodes:
            raise AvatarError(f"avatar {source}: no VRM humanoid (extensions.VRMC_vrm or extensions.VRM) "
                              f"and no node named Head (accepted: {', '.join(_NODE_NAMES['Head'])})")
    if "Head" not in bone_nodes:
        raise AvatarError(f"avatar {source}: the {kind} humanoid has no head bone")
    bones: dict[str, BoneRest] = {}
    for name, idx in bone_nodes.items():
        if not 0 <= idx < len(nodes) or not isinstance(nodes[idx], dict):
            raise AvatarError(f"avatar {source}: bone {name} points at node {idx}; the file has {len(nodes)} nodes")
        t, r = _local(nodes[idx], f"avatar {source}: node {idx} ({name})")
        bones[name] = _to_unity(t, r, flip)
    return RestPose(bones, f"{source} ({kind})")


def load_avatar(path: str | Path) -> RestPose:
    """Read ``path`` (.vrm/.glb binary glTF or .gltf JSON) into a rest pose."""
    p = Path(path).expanduser()
    try:
        data = p.read_bytes()
    except OSError as err:
        raise AvatarError(f"avatar {p}: cannot read the file ({err.strerror})") from err
    if data[:4] == b"glTF":
        try:
            doc, _ = read_glb(data)
        except GltfError as err:
            raise AvatarError(f"avatar {p}: {err}") from err
    elif data.lstrip()[:1] == b"{":
        try:
            doc = json.loads(data.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as err:
            raise AvatarError(f"avatar {p}: not valid glTF JSON ({err})") from err
    else:
        raise AvatarError(f"avatar {p}: not a glTF/VRM file (starts with {data[:8]!r}; allowed: a .vrm or "
                          ".glb binary glTF 2.0, or a .gltf JSON file)")
    if not isinstance(doc, dict):
        raise AvatarError(f"avatar {p}: the glTF JSON is not an object")
    return rest_pose_from_gltf(doc, str(p))

