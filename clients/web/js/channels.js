// faced's canonical channels (mirrors faced/channels.py) and character-profile matching.

export const ARKIT_NAMES = [
  "eyeBlinkLeft", "eyeLookDownLeft", "eyeLookInLeft", "eyeLookOutLeft", "eyeLookUpLeft",
  "eyeSquintLeft", "eyeWideLeft",
  "eyeBlinkRight", "eyeLookDownRight", "eyeLookInRight", "eyeLookOutRight", "eyeLookUpRight",
  "eyeSquintRight", "eyeWideRight",
  "jawForward", "jawLeft", "jawRight", "jawOpen",
  "mouthClose", "mouthFunnel", "mouthPucker", "mouthLeft", "mouthRight",
  "mouthSmileLeft", "mouthSmileRight", "mouthFrownLeft", "mouthFrownRight",
  "mouthDimpleLeft", "mouthDimpleRight", "mouthStretchLeft", "mouthStretchRight",
  "mouthRollLower", "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper",
  "mouthPressLeft", "mouthPressRight", "mouthLowerDownLeft", "mouthLowerDownRight",
  "mouthUpperUpLeft", "mouthUpperUpRight",
  "browDownLeft", "browDownRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight",
  "cheekPuff", "cheekSquintLeft", "cheekSquintRight",
  "noseSneerLeft", "noseSneerRight",
  "tongueOut",
];

export const REGION_NAMES = ["brows", "eyes", "gaze", "cheeks", "nose", "mouth", "jaw", "tongue", "head"];

export function regionOf(name) {
  if (name.startsWith("brow")) return "brows";
  if (/^eye(Blink|Squint|Wide)/.test(name)) return "eyes";
  if (name.startsWith("eyeLook") || /^eye(Yaw|Pitch)/.test(name)) return "gaze";
  if (name.startsWith("cheek")) return "cheeks";
  if (name.startsWith("nose")) return "nose";
  if (name.startsWith("mouth")) return "mouth";
  if (name.startsWith("jaw")) return "jaw";
  if (name.startsWith("tongue")) return "tongue";
  return "head";
}

const LOWER = new Map(ARKIT_NAMES.map((n) => [n.toLowerCase(), n]));
const SIDE = /^(.+?)[_.\- ]?(l|r|left|right)$/i;

/** The canonical ARKit name for a character's morph target name, or null (arkit profile):
 *  any case, `_L`/`_R`/`.L`/`Left` suffixes, and a `prefix.`/`prefix:` namespace stripped. */
export function canonicalArkit(raw) {
  const candidates = [raw];
  const cut = raw.search(/[.:|][^.:|]*$/);
  if (cut > 0) candidates.push(raw.slice(cut + 1));
  for (const name of candidates) {
    const hit = LOWER.get(name.toLowerCase());
    if (hit) return hit;
    const m = SIDE.exec(name);
    if (m) {
      const side = m[2].toLowerCase().startsWith("l") ? "Left" : "Right";
      const s = LOWER.get((m[1] + side).toLowerCase());
      if (s) return s;
    }
  }
  return null;
}

/** Build a matcher from a profile description sent by the bridge:
 *  {name, map: {characterName: canonicalName or [[canonical, scale], ...]}}.
 *  Names not in an explicit map fall back to the arkit rules when profile.fallback_arkit. */
export function makeMatcher(profile) {
  const explicit = new Map();
  const map = (profile && profile.map) || {};
  for (const [charName, target] of Object.entries(map)) {
    const list = Array.isArray(target) ? target : [[target, 1.0]];
    explicit.set(charName.toLowerCase(), list.map((t) => (Array.isArray(t) ? t : [t, 1.0])));
  }
  const fallback = !profile || profile.fallback_arkit !== false;
  return (charName) => {
    const e = explicit.get(charName.toLowerCase());
    if (e) return e;
    if (fallback) {
      const c = canonicalArkit(charName);
      if (c) return [[c, 1.0]];
    }
    return null;
  };
}
