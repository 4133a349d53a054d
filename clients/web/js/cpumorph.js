// Morph targets blended on the CPU (sparse), for software WebGL (SwiftShader, llvmpipe).
// three.js blends morph targets in the vertex shader with a loop over every target; a
// software rasteriser runs that loop for every vertex each frame whatever the weights.
// Here each target keeps only the vertices it moves, and positions/normals are rebuilt
// only when the weights change.  mesh.morphTargetInfluences keeps working as usual
// (AnimationMixer, our applyWeights), so the rest of the page does not know the difference.

function sparse(attr, count, itemSize) {
  const a = attr.array;
  const idx = [];
  for (let v = 0; v < count; v++) {
    const o = v * itemSize;
    if (a[o] !== 0 || a[o + 1] !== 0 || a[o + 2] !== 0) idx.push(v);
  }
  const index = Uint32Array.from(idx);
  const values = new Float32Array(index.length * 3);
  for (let k = 0; k < index.length; k++) {
    const o = index[k] * itemSize;
    values[3 * k] = a[o]; values[3 * k + 1] = a[o + 1]; values[3 * k + 2] = a[o + 2];
  }
  return { index, values };
}

function plain(attr) {
  return attr && !attr.isInterleavedBufferAttribute && attr.array instanceof Float32Array && !attr.normalized;
}

/** Move a mesh's morph targets to the CPU; returns an updater, or null if not possible. */
export function toCpuMorph(mesh) {
  const g = mesh.geometry;
  const mp = g.morphAttributes.position;
  if (!mp || !mp.length || !g.morphTargetsRelative) return null;
  const mn = g.morphAttributes.normal;
  const pos = g.attributes.position, nor = g.attributes.normal;
  if (!plain(pos) || mp.some((a) => !plain(a)) || (mn && (!plain(nor) || mn.some((a) => !plain(a))))) return null;
  const count = pos.count;
  const posTargets = mp.map((a) => sparse(a, count, a.itemSize));
  const norTargets = mn ? mn.map((a) => sparse(a, count, a.itemSize)) : null;
  const newPos = pos.clone(), newNor = nor ? nor.clone() : null;   // own copies (accessors may be shared)
  const basePos = Float32Array.from(pos.array), baseNor = nor ? Float32Array.from(nor.array) : null;
  g.setAttribute("position", newPos);
  if (newNor) g.setAttribute("normal", newNor);
  delete g.morphAttributes.position;
  delete g.morphAttributes.normal;
  if (g.morphAttributes.color) delete g.morphAttributes.color;
  mesh.frustumCulled = false;            // the bounding sphere is the rest pose's
  const last = new Float32Array(mp.length).fill(NaN);

  function blend(out, base, targets, infl) {
    out.set(base);
    for (let t = 0; t < targets.length; t++) {
      const w = infl[t];
      if (!w) continue;
      const { index, values } = targets[t];
      for (let k = 0; k < index.length; k++) {
        const o = index[k] * 3;
        out[o] += w * values[3 * k]; out[o + 1] += w * values[3 * k + 1]; out[o + 2] += w * values[3 * k + 2];
      }
    }
  }

  return {
    mesh,
    update() {
      const infl = mesh.morphTargetInfluences;
      let changed = false;
      for (let t = 0; t < last.length; t++) if (infl[t] !== last[t]) { changed = true; last[t] = infl[t]; }
      if (!changed) return false;
      blend(newPos.array, basePos, posTargets, infl);
      newPos.needsUpdate = true;
      if (norTargets) { blend(newNor.array, baseNor, norTargets, infl); newNor.needsUpdate = true; }
      return true;
    },
  };
}
