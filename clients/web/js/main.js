// faced viewer: loads a glb and plays faced frames arriving over the bridge's WebSocket.
import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";
import { makeMatcher } from "./channels.js";
import { loadCharacter } from "./character.js";
import { Panels } from "./panels.js";

const state = {
  ready: false, error: null, connected: false, daemon: null, frames: 0, applied: 0,
  lastSeq: null, lastFrame: null, latencies: [], appliedLatencies: [], renderTimes: [], frameTimes: [],
  character: null, config: null,
};
window.faced = state;

const canvas = document.getElementById("view");
function softwareGL() {  // SwiftShader / llvmpipe: skip MSAA, it halves the frame rate there
  try {
    const gl = document.createElement("canvas").getContext("webgl2");
    const ext = gl && gl.getExtension("WEBGL_debug_renderer_info");
    const name = ext ? gl.getParameter(ext.UNMASKED_RENDERER_WEBGL) : "";
    gl && gl.getExtension("WEBGL_lose_context")?.loseContext();
    return /swiftshader|llvmpipe|software/i.test(name) ? name : null;
  } catch (err) { return null; }
}
state.softwareRenderer = softwareGL();
const renderer = new THREE.WebGLRenderer({ canvas, antialias: !state.softwareRenderer, preserveDrawingBuffer: true });
// a software rasteriser renders at half resolution (4x fewer pixels to shade); ?scale=N overrides
const scaleParam = Number(new URLSearchParams(location.search).get("scale"));
renderer.setPixelRatio(scaleParam > 0 ? scaleParam : state.softwareRenderer ? 0.5 : Math.min(window.devicePixelRatio || 1, 2));
const scene = new THREE.Scene();
scene.background = new THREE.Color(0x2a2f38);
const camera = new THREE.PerspectiveCamera(28, 1, 0.01, 100);
scene.add(new THREE.HemisphereLight(0xf2f0ff, 0x40302a, 1.3));
const key = new THREE.DirectionalLight(0xffffff, 2.2); key.position.set(0.6, 0.8, 1.2); scene.add(key);
const fill = new THREE.DirectionalLight(0xbfd4ff, 0.8); fill.position.set(-1.0, 0.2, 0.6); scene.add(fill);
const rim = new THREE.DirectionalLight(0xffffff, 0.7); rim.position.set(0, 0.5, -1.2); scene.add(rim);
const controls = new OrbitControls(camera, canvas);
controls.enableDamping = false;
const panels = new Panels(document);
const connEl = document.getElementById("conn");
const ratesEl = document.getElementById("rates");

function resize() {
  const w = canvas.clientWidth, h = canvas.clientHeight;
  if (canvas.width !== Math.floor(w * renderer.getPixelRatio()) || canvas.height !== Math.floor(h * renderer.getPixelRatio())) {
    renderer.setSize(w, h, false);
    camera.aspect = w / Math.max(1, h);
    camera.updateProjectionMatrix();
  }
}

function frameCamera(ch) {
  const target = new THREE.Vector3();
  let size;
  if (ch.head) {
    const box = new THREE.Box3();
    ch.head.updateMatrixWorld(true);
    box.expandByObject(ch.head);
    ch.head.getWorldPosition(target);
    if (!box.isEmpty() && box.getSize(new THREE.Vector3()).length() < 1.0) {
      box.getCenter(target); size = box.getSize(new THREE.Vector3()).length();
    } else { target.y += 0.08; size = 0.32; }
  } else {
    const box = new THREE.Box3().setFromObject(ch.root);
    box.getCenter(target); size = box.getSize(new THREE.Vector3()).length() || 1;
  }
  const dist = size / (2 * Math.tan((camera.fov * Math.PI) / 360)) * 0.95;
  camera.position.set(target.x, target.y + size * 0.03, target.z + dist);
  camera.near = dist / 50; camera.far = dist * 50; camera.updateProjectionMatrix();
  controls.target.copy(target); controls.update();
}

function setConn(text, ok) { connEl.textContent = text; connEl.className = ok ? "ok" : "bad"; }

let pending = null;
let mixer = null, lastLive = -1e9;
const clock = new THREE.Clock();
function onMessage(msg) {
  if (msg.type === "frame") {
    state.frames++;
    state.frameTimes.push(performance.now());
    if (state.frameTimes.length > 120) state.frameTimes.shift();
    msg.received = Date.now() / 1000;
    if (state.character) {   // morphs are applied as the frame arrives; panels follow at render
      state.character.applyFrame(msg);
      if (typeof msg.t === "number") pushLatency(state.appliedLatencies, Date.now() / 1000 - msg.t);
      msg.applied = true;
    }
    pending = msg;
    lastLive = performance.now();
  } else if (msg.type === "status") {
    state.daemon = msg;
    panels.showStatus(msg);
    const rigs = msg.rigs || (msg.status && msg.status.rigs);
    if (rigs && typeof rigs === "object") for (const [n, r] of Object.entries(rigs)) panels.setRigSites(n, r.sites || r);
  } else if (msg.type === "rig") {
    panels.setRigLayout(msg);
    (state.rigLayouts = state.rigLayouts || {})[msg.source] = msg;
  } else if (msg.type === "bridge") {
    state.bridge = msg;
  }
}

let ws = null, retry = 250;
function connect() {
  const url = new URL(state.config.ws || "ws", location.href);
  url.protocol = location.protocol === "https:" ? "wss:" : "ws:";
  ws = new WebSocket(url);
  ws.onopen = () => { state.connected = true; retry = 250; };
  ws.onmessage = (ev) => { try { onMessage(JSON.parse(ev.data)); } catch (err) { state.badMessages = (state.badMessages || 0) + 1; } };
  ws.onclose = () => {
    state.connected = false; ws = null;
    setConn(`viewer bridge disconnected; reconnecting in ${(retry / 1000).toFixed(1)} s`, false);
    setTimeout(connect, retry);
    retry = Math.min(retry * 2, 4000);
  };
}

function pushLatency(list, v) { list.push(v); if (list.length > 600) list.shift(); }
function median(a) { if (!a.length) return NaN; const s = [...a].sort((x, y) => x - y); return s[Math.floor(s.length / 2)]; }

function render(now) {
  resize();
  if (pending && state.character) {
    const f = pending; pending = null;
    if (!f.applied) state.character.applyFrame(f);
    panels.showFrame(f);
    state.lastFrame = f; state.lastSeq = f.seq; state.applied++;
    if (typeof f.t === "number") pushLatency(state.latencies, Date.now() / 1000 - f.t);
  }
  const dt = clock.getDelta();
  if (mixer) {  // a glb's own animation plays while no live frames arrive
    const live = now - lastLive < 1000;
    state.animationPlaying = !live;
    if (!live) mixer.update(dt);
  }
  controls.update();
  if (state.character) state.character.beforeRender();
  renderer.render(scene, camera);
  state.renderedSeq = state.lastSeq;
  state.rendered = (state.rendered || 0) + 1;
  state.renderTimes.push(now);
  if (state.renderTimes.length > 120) state.renderTimes.shift();
  requestAnimationFrame(render);
}

function updateStats() {
  const rt = state.renderTimes, ft = state.frameTimes;
  const fps = rt.length > 1 ? (rt.length - 1) * 1000 / (rt[rt.length - 1] - rt[0]) : 0;
  const recent = ft.filter((t) => t > performance.now() - 2000);
  const fr = recent.length > 1 ? (recent.length - 1) * 1000 / (recent[recent.length - 1] - recent[0]) : 0;
  state.fps = fps; state.frameRate = fr;
  const lat = median(state.appliedLatencies.slice(-60));
  const shown = median(state.latencies.slice(-60));
  state.latencyMs = lat * 1000;
  state.displayLatencyMs = shown * 1000;
  const ms = (v) => (isFinite(v) ? (v * 1000).toFixed(1) + " ms" : "–");
  ratesEl.textContent = `${fps.toFixed(0)} fps · ${fr.toFixed(0)} frames/s · latency ${ms(lat)} applied, ${ms(shown)} on screen`;
  if (state.connected) {
    const b = state.bridge || {};
    const silent = b.daemon === false || (ft.length === 0 || performance.now() - ft[ft.length - 1] > 2500);
    if (silent) setConn(`bridge connected; daemon not publishing on ${b.zmq || "its ZeroMQ port"} (waiting)`, false);
    else setConn(`live · seq ${state.lastSeq}`, true);
  }
}

/** Project a point in the character's model frame to canvas pixel coordinates (tests). */
state.project = (xyz) => {
  const v = new THREE.Vector3(...xyz);
  if (state.character) state.character.root.localToWorld(v);
  v.project(camera);
  const r = canvas.getBoundingClientRect();
  return [r.left + (v.x + 1) / 2 * r.width, r.top + (1 - v.y) / 2 * r.height];
};
state.setView = (yawDeg) => {  // orbit the camera about the target (tests, screenshots)
  const off = camera.position.clone().sub(controls.target);
  off.applyAxisAngle(new THREE.Vector3(0, 1, 0), yawDeg * Math.PI / 180);
  camera.position.copy(controls.target).add(off); controls.update();
};
state.applyLocal = (frame) => { pending = { ...frame, t: undefined, applied: false }; lastLive = performance.now(); };
/** Statistics of a rectangle of the rendered canvas (CSS pixels, page coordinates). */
state.sample = (x, y, w, h) => {
  const r = canvas.getBoundingClientRect();
  const sx = canvas.width / r.width, sy = canvas.height / r.height;
  const c = document.createElement("canvas"); c.width = Math.round(w * sx); c.height = Math.round(h * sy);
  const ctx = c.getContext("2d");
  ctx.drawImage(canvas, (x - r.left) * sx, (y - r.top) * sy, w * sx, h * sy, 0, 0, c.width, c.height);
  const d = ctx.getImageData(0, 0, c.width, c.height).data;
  let n = 0, dark = 0, white = 0; const sum = [0, 0, 0];
  for (let i = 0; i < d.length; i += 4) {
    sum[0] += d[i]; sum[1] += d[i + 1]; sum[2] += d[i + 2]; n++;
    if (0.299 * d[i] + 0.587 * d[i + 1] + 0.114 * d[i + 2] < 60) dark++;
    if (Math.min(d[i], d[i + 1], d[i + 2]) > 170) white++;
  }
  return { mean: sum.map((v) => v / n), dark: dark / n, white: white / n, pixels: Array.from(d) };
};

async function showCharacter(source, label) {
  const matcher = makeMatcher(state.config.profile);
  const morphParam = new URLSearchParams(location.search).get("morph");   // cpu | gpu
  const cpuMorph = morphParam ? morphParam === "cpu" : !!state.softwareRenderer;
  const old = state.character;
  state.error = null;
  try {
    const ch = await loadCharacter(source, matcher, { cpuMorph });
    if (old) scene.remove(old.root);
    mixer = null; state.animation = null;
    scene.add(ch.root);
    state.character = ch;
    state.morphMode = ch.morphMode;
    frameCamera(ch);
    panels.showCharacter(ch, `${label} (profile ${state.config.profile ? state.config.profile.name : "arkit"})`);
    state.unmatched = ch.unmatched; state.missing = ch.missing; state.morphNames = ch.morphNames;
    const clips = ch.gltf.animations || [];
    if (clips.length) {
      mixer = new THREE.AnimationMixer(ch.root);
      mixer.clipAction(clips[0]).play();
      state.animation = { name: clips[0].name, duration: clips[0].duration };
      const note = document.createElement("div");
      note.textContent = `animation "${clips[0].name}" (${clips[0].duration.toFixed(1)} s) plays while no live frames arrive`;
      document.getElementById("character").appendChild(note);
    }
  } catch (err) {
    state.error = `cannot load ${label}: ${err.message || err}`;
    document.getElementById("character").textContent = state.error;
  }
  state.loads = (state.loads || 0) + 1;
}

async function main() {
  const config = await (await fetch("config.json", { cache: "no-store" })).json();
  state.config = config;
  await showCharacter(config.glb, config.glb_name || config.glb);
  document.getElementById("load").addEventListener("change", async (ev) => {
    const file = ev.target.files && ev.target.files[0];
    if (file) await showCharacter(await file.arrayBuffer(), file.name);
  });
  connect();
  setInterval(updateStats, 500);
  requestAnimationFrame(render);
  state.ready = true;
}
main().catch((err) => { state.error = String(err); setConn(String(err), false); });
