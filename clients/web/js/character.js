// A loaded character: morph targets matched to faced channels, head and eye nodes.
import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
import { ARKIT_NAMES } from "./channels.js";
import { toCpuMorph } from "./cpumorph.js";

const HEAD_RE = /(^|[:_.|])head$/i;
const EYE_RE = {
  left: /(^|[:_.|])(eye[_.\- ]?l(eft)?|left[_.\- ]?eye)$/i,
  right: /(^|[:_.|])(eye[_.\- ]?r(ight)?|right[_.\- ]?eye)$/i,
};
const D2R = Math.PI / 180;

/** A rotation for yaw/pitch(/roll) in degrees in the glTF character frame
 *  (faced/channels.py euler_to_quat: q = q_yaw * q_pitch * q_roll, pitch > 0 looks up). */
export function eulerQuat(yaw, pitch, roll = 0) {
  const qy = new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(0, 1, 0), yaw * D2R);
  const qp = new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(1, 0, 0), -pitch * D2R);
  const qr = new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(0, 0, 1), roll * D2R);
  return qy.multiply(qp).multiply(qr);
}

/** Drives one node by a rotation given in the model's frame, keeping its rest pose. */
class Rotator {
  constructor(node, root, facesBack = false) {
    this.node = node;
    this.facesBack = facesBack;   // VRM 0.x models face -Z: faced's frame is turned 180 deg about Y
    this.rest = node.quaternion.clone();
    root.updateMatrixWorld(true);
    const rootInv = new THREE.Quaternion();
    root.getWorldQuaternion(rootInv).invert();
    const parentQ = new THREE.Quaternion();
    if (node.parent) node.parent.getWorldQuaternion(parentQ);
    this.parentInModel = rootInv.clone().multiply(parentQ);       // parent's rotation in the model frame
    this.parentInv = this.parentInModel.clone().invert();
    this.restInModel = this.parentInModel.clone().multiply(this.rest);
  }
  apply(q) {  // node local = parent^-1 * q * restInModel
    const qm = this.facesBack ? new THREE.Quaternion(-q.x, q.y, -q.z, q.w) : q;
    this.node.quaternion.copy(this.parentInv).multiply(qm).multiply(this.restInModel);
  }
}

/** Load a character from a URL or from the bytes of a glb (an ArrayBuffer). */
export async function loadCharacter(source, matcher, { cpuMorph = false } = {}) {
  const loader = new GLTFLoader();
  const gltf = source instanceof ArrayBuffer ? await loader.parseAsync(source, "") : await loader.loadAsync(source);
  const root = gltf.scene;
  const ext = (gltf.parser && gltf.parser.json && gltf.parser.json.extensions) || {};
  const facesBack = !!ext.VRM && !ext.VRMC_vrm;     // VRM 0.x: the avatar looks down -Z
  if (facesBack) root.rotation.y = Math.PI;          // turn it to face the camera
  const meshes = [];
  const allNames = new Set();
  root.traverse((obj) => {
    if ((obj.isMesh || obj.isSkinnedMesh) && obj.morphTargetDictionary) meshes.push(obj);
  });
  // per channel: list of [mesh, index, scale]
  const bindings = new Map(ARKIT_NAMES.map((n) => [n, []]));
  const unmatched = new Set();
  for (const mesh of meshes) {
    for (const [name, index] of Object.entries(mesh.morphTargetDictionary)) {
      allNames.add(name);
      const hits = matcher(name);
      if (!hits) { unmatched.add(name); continue; }
      for (const [canon, scale] of hits) {
        if (bindings.has(canon)) bindings.get(canon).push([mesh, index, scale]);
        else unmatched.add(name);
      }
    }
  }
  const missing = ARKIT_NAMES.filter((n) => bindings.get(n).length === 0);
  let head = null;
  const eyes = { left: null, right: null };
  root.traverse((obj) => {
    if (!head && /^head$/i.test(obj.name)) head = obj;
    for (const s of ["left", "right"]) if (!eyes[s] && EYE_RE[s].test(obj.name)) eyes[s] = obj;
  });
  if (!head) root.traverse((obj) => { if (!head && obj !== root && HEAD_RE.test(obj.name)) head = obj; });
  const headRot = head ? new Rotator(head, root, facesBack) : null;
  const eyeRot = { left: eyes.left ? new Rotator(eyes.left, root, facesBack) : null,
                   right: eyes.right ? new Rotator(eyes.right, root, facesBack) : null };
  const touched = new Set();
  const cpu = cpuMorph ? meshes.map(toCpuMorph).filter(Boolean) : [];
  /** Before each render: rebuild CPU-morphed vertices whose weights changed. */
  function beforeRender() { for (const c of cpu) c.update(); }

  function applyWeights(weights) {
    for (const mesh of touched) mesh.morphTargetInfluences.fill(0);
    touched.clear();
    for (const [name, value] of Object.entries(weights)) {
      const list = bindings.get(name);
      if (!list) continue;
      for (const [mesh, index, scale] of list) {
        const infl = mesh.morphTargetInfluences;
        infl[index] = Math.min(1, infl[index] + value * scale);
        touched.add(mesh);
      }
    }
  }

  function applyFrame(frame) {
    applyWeights(frame.weights || {});
    const h = frame.head;
    if (headRot && h) {
      const q = Array.isArray(h.quat) && h.quat.length === 4
        ? new THREE.Quaternion(h.quat[0], h.quat[1], h.quat[2], h.quat[3])
        : eulerQuat(h.yaw || 0, h.pitch || 0, h.roll || 0);
      headRot.apply(q);
    }
    const w = frame.weights || {};
    for (const s of ["left", "right"]) {
      if (!eyeRot[s]) continue;
      const g = frame.gaze && frame.gaze[s];
      let yaw, pitch;
      if (g) { yaw = g.yaw || 0; pitch = g.pitch || 0; }
      else {  // from the eyeLook weights: out/in are toward +X for the left eye's "out"
        const S = s === "left" ? "Left" : "Right";
        const sign = s === "left" ? 1 : -1;
        yaw = sign * 30 * ((w[`eyeLookOut${S}`] || 0) - (w[`eyeLookIn${S}`] || 0));
        pitch = 25 * ((w[`eyeLookUp${S}`] || 0) - (w[`eyeLookDown${S}`] || 0));
      }
      eyeRot[s].apply(eulerQuat(yaw, pitch));
    }
  }

  return {
    root, gltf, meshes, head, eyes, bindings, missing, facesBack,
    unmatched: [...unmatched].sort(), morphNames: [...allNames],
    applyFrame, applyWeights, beforeRender, morphMode: cpu.length ? "cpu" : "gpu",
  };
}
