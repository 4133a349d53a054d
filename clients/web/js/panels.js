// The side panel: channel bars, region drivers, the rig's 2D space, warnings.
import { ARKIT_NAMES, REGION_NAMES } from "./channels.js";

const ANGLES = [["headYaw", "head", "yaw"], ["headPitch", "head", "pitch"], ["headRoll", "head", "roll"],
  ["eyeYawLeft", "left", "yaw"], ["eyePitchLeft", "left", "pitch"],
  ["eyeYawRight", "right", "yaw"], ["eyePitchRight", "right", "pitch"]];
const PALETTE = ["#5aa0e6", "#e6a05a", "#8fdc8f", "#d68fe0", "#e6e05a", "#5ae0d6", "#f07a7a", "#a0a0ff"];

export class Panels {
  constructor(doc) {
    this.doc = doc;
    this.bars = new Map();
    const box = doc.getElementById("bars");
    const make = (name, angle) => {
      const row = doc.createElement("div");
      row.className = "bar";
      row.innerHTML = `<span class="name" title="${name}">${name}</span><span class="track"><span class="fill${angle ? " angle" : ""}"></span></span><span class="val">0</span>`;
      box.appendChild(row);
      this.bars.set(name, { row, name: row.children[0], fill: row.querySelector(".fill"), val: row.children[2], last: null });
    };
    ARKIT_NAMES.forEach((n) => make(n, false));
    ANGLES.forEach(([n]) => make(n, true));
    this.regionRows = new Map();
    const tbody = doc.querySelector("#regions tbody");
    for (const r of REGION_NAMES) {
      const tr = doc.createElement("tr");
      tr.innerHTML = `<td>${r}</td><td class="none">–</td>`;
      tbody.appendChild(tr);
      this.regionRows.set(r, tr.children[1]);
    }
    this.rigCanvas = doc.getElementById("rig");
    this.rigLabel = doc.getElementById("rig-label");
    this.rigSites = new Map();     // rig source -> {expr: [x, y]} (from status or frames)
    this.drawRig(null, null);
  }

  showCharacter(ch, source) {
    const d = this.doc;
    const nMatched = ARKIT_NAMES.length - ch.missing.length;
    d.getElementById("character").textContent =
      `${source}: ${ch.meshes.length} mesh(es) with morph targets, ${ch.morphNames.length} target names, ` +
      `${nMatched}/52 ARKit channels matched; head node: ${ch.head ? ch.head.name : "none"}; ` +
      `eyes: ${[ch.eyes.left, ch.eyes.right].filter(Boolean).map((e) => e.name).join(", ") || "none"}`;
    const warn = [];
    if (ch.morphNames.length === 0) warn.push("This glb has no morph targets: faced's weights cannot move it (only the head node, if any).");
    else if (nMatched === 0) warn.push("None of this glb's morph target names match faced's channels (ARKit names, _L/_R spellings) or the character profile.");
    if (ch.unmatched.length) warn.push(`${ch.unmatched.length} morph target name(s) are unknown to the profile (listed below).`);
    if (ch.missing.length && ch.morphNames.length) warn.push(`${ch.missing.length} ARKit channel(s) have no morph target on this character (struck through in the bars).`);
    if (!ch.head) warn.push("No node named Head: head rotation is not shown.");
    const w = d.getElementById("warnings");
    w.innerHTML = "";
    for (const text of warn) { const div = d.createElement("div"); div.textContent = text; w.appendChild(div); }
    d.getElementById("unmatched-count").textContent = String(ch.unmatched.length);
    const ul = d.getElementById("unmatched");
    ul.innerHTML = "";
    for (const n of ch.unmatched) { const li = d.createElement("li"); li.textContent = n; ul.appendChild(li); }
    if (ch.unmatched.length) d.getElementById("unmatched-box").open = true;
    for (const bar of this.bars.values()) bar.name.classList.remove("absent");
    for (const n of ch.missing) this.bars.get(n).name.classList.add("absent");
  }

  showFrame(frame) {
    const w = frame.weights || {};
    for (const n of ARKIT_NAMES) this.setBar(n, w[n] || 0, false);
    const h = frame.head || {};
    const g = frame.gaze || {};
    for (const [name, part, key] of ANGLES) {
      const src = part === "head" ? h : (g[part] || {});
      this.setBar(name, src[key], true);
    }
    const regions = (frame.sources && frame.sources.regions) || {};
    const alpha = (frame.sources && frame.sources.alpha) || {};
    for (const [r, cell] of this.regionRows) {
      const s = regions[r];
      const text = s ? `${s}${alpha[s] !== undefined ? ` (${Number(alpha[s]).toFixed(2)})` : ""}` : "–";
      if (cell.textContent !== text) { cell.textContent = text; cell.className = s ? "" : "none"; }
    }
    this.drawRigFromExtra(frame.extra || {});
  }

  setBar(name, value, angle) {
    const bar = this.bars.get(name);
    const known = typeof value === "number" && isFinite(value);
    const v = known ? value : 0;
    if (bar.last === v) return;
    bar.last = v;
    if (angle) {
      const frac = Math.max(-1, Math.min(1, v / 45));
      bar.fill.style.width = `${Math.abs(frac) * 50}%`;
      bar.fill.style.left = frac >= 0 ? "50%" : `${50 + frac * 50}%`;
      bar.val.textContent = known ? v.toFixed(0) + "°" : "–";
    } else {
      bar.fill.style.width = `${Math.max(0, Math.min(1, v)) * 100}%`;
      bar.val.textContent = v.toFixed(2);
    }
  }

  /** The daemon's status message: version, rate, uptime, each source's state. */
  showStatus(st) {
    const d = this.doc;
    const up = Number(st.uptime_s || 0);
    const tick = (st.tick && st.tick.lateness_ms) || {};
    d.getElementById("daemon").textContent = `faced ${st.version || "?"} (protocol ${st.protocol ?? st.v}) · ` +
      `${Number(st.rate_hz || 0).toFixed(0)} Hz · up ${up < 120 ? up.toFixed(0) + " s" : (up / 60).toFixed(1) + " min"}` +
      (tick.n ? ` · tick lateness p99 ${Number(tick.p99).toFixed(1)} ms` : "");
    const tbody = d.querySelector("#sources tbody");
    const rows = [];
    for (const [name, src] of Object.entries(st.sources || {})) {
      if (!src || typeof src !== "object") continue;
      const state = src.enabled === false ? "stopped" : String(src.state || "?");
      const alpha = typeof src.alpha === "number" ? src.alpha.toFixed(2) : "";
      rows.push([name, state, alpha, String(src.message || "")]);
    }
    const key = JSON.stringify(rows);
    if (key === this.lastSources) return;
    this.lastSources = key;
    tbody.innerHTML = "";
    for (const [name, state, alpha, msg] of rows) {
      const tr = d.createElement("tr");
      const cells = [[name, ""], [state, `state-${state}`], [alpha, ""], [msg, "msg"]];
      for (const [text, cls] of cells) {
        const td = d.createElement("td"); td.textContent = text; if (cls) td.className = cls; tr.appendChild(td);
      }
      tbody.appendChild(tr);
    }
  }

  setRigSites(name, sites) { if (sites && typeof sites === "object") this.rigSites.set(name, { sites }); }

  /** A rig layout from the bridge: {source, name, sites: {expr: [x, y]}, bounds, labels}. */
  setRigLayout(msg) { this.rigSites.set(msg.source, msg); }

  /** Find a rig in frame.extra: an entry with a 2D "point" and per-expression influences. */
  drawRigFromExtra(extra) {
    for (const [name, e] of Object.entries(extra)) {
      if (!e || typeof e !== "object") continue;
      const point = e.point || e.position || e.xy;
      const raw = e.influence || e.influences || e.weights;
      const infl = raw && typeof raw === "object" && !Array.isArray(raw) ? raw : {};
      if (Array.isArray(point) && point.length >= 2 && typeof point[0] === "number") {
        if (e.sites || e.expressions) this.setRigSites(name, e.sites || e.expressions);
        this.drawRig({ name, rig: e.rig || e.name, point, infl }, this.rigSites.get(name) || null);
        return;
      }
    }
  }

  drawRig(state, layout) {
    const c = this.rigCanvas;
    const ctx = c.getContext("2d");
    const H = c.height, W = Math.min(c.width - 78, H), pad = 14;   // plot; pie and legend to its right
    const [x0, y0, x1, y1] = (layout && layout.bounds) || [-1, -1, 1, 1];
    const labels = (layout && layout.labels) || ["valence", "arousal"];
    const sites = layout && layout.sites;
    const toPx = ([x, y]) => [pad + (x - x0) / (x1 - x0) * (W - 2 * pad), H - pad - (y - y0) / (y1 - y0) * (H - 2 * pad)];
    ctx.clearRect(0, 0, c.width, H);
    ctx.strokeStyle = "#2c3038";
    ctx.beginPath(); ctx.moveTo(W / 2, pad); ctx.lineTo(W / 2, H - pad); ctx.moveTo(pad, H / 2); ctx.lineTo(W - pad, H / 2); ctx.stroke();
    ctx.fillStyle = "#556"; ctx.font = "10px sans-serif";
    ctx.fillText(labels[0], W - pad - 6 * labels[0].length, H / 2 - 3); ctx.fillText(labels[1], W / 2 + 3, pad + 8);
    if (!state) return;
    this.rigLabel.textContent = `source ${state.name}${state.rig ? ` · rig ${state.rig}` : ""} · point (${state.point.map((v) => Number(v).toFixed(2)).join(", ")})`;
    const names = Object.keys(state.infl);
    const color = new Map(names.map((n, i) => [n, PALETTE[i % PALETTE.length]]));
    const [px, py] = toPx(state.point);
    if (sites) {
      for (const [n, xy] of Object.entries(sites)) {
        if (!Array.isArray(xy)) continue;
        const [sx, sy] = toPx(xy);
        const w = state.infl[n] || 0;
        if (w > 0.001) { ctx.strokeStyle = color.get(n) || "#889"; ctx.setLineDash([3, 3]); ctx.beginPath(); ctx.moveTo(px, py); ctx.lineTo(sx, sy); ctx.stroke(); ctx.setLineDash([]); }
        ctx.strokeStyle = "#ccd"; ctx.beginPath(); ctx.arc(sx, sy, 4, 0, 2 * Math.PI); ctx.stroke();
        ctx.fillStyle = "#99a"; ctx.fillText(n, sx + 5, sy - 4);
      }
    }
    ctx.fillStyle = "#fff"; ctx.beginPath(); ctx.arc(px, py, 4.5, 0, 2 * Math.PI); ctx.fill();
    // influence pie (top right), as in the paper's Fig. 5
    const cx = W + (c.width - W) / 2, cy = 30, r = 24;
    let a0 = -Math.PI / 2;
    const total = names.reduce((s, n) => s + Math.max(0, state.infl[n] || 0), 0) || 1;
    for (const n of names) {
      const frac = Math.max(0, state.infl[n] || 0) / total;
      if (frac <= 0) continue;
      ctx.fillStyle = color.get(n);
      ctx.beginPath(); ctx.moveTo(cx, cy); ctx.arc(cx, cy, r, a0, a0 + frac * 2 * Math.PI); ctx.closePath(); ctx.fill();
      a0 += frac * 2 * Math.PI;
    }
    let y = cy + r + 16;
    const shown = names.filter((n) => (state.infl[n] || 0) > 0.005).sort((a, b) => state.infl[b] - state.infl[a]);
    for (const n of shown.slice(0, 10)) {
      ctx.fillStyle = color.get(n); ctx.fillRect(W + 2, y - 7, 7, 7);
      ctx.fillStyle = "#bbc"; ctx.fillText(`${n} ${(100 * state.infl[n] / total).toFixed(0)}%`, W + 12, y);
      y += 12;
    }
  }
}
