// Marker colours. By label the body's sides are told apart as in the common mocap
// tools: left markers warm, right markers green/cyan, centre ones blue/violet,
// unlabelled ones grey. By residual a green-yellow-red ramp; by state measured,
// gap-filled and unlabelled samples each get one colour.

function hash(s) {
  let h = 2166136261;
  for (let i = 0; i < s.length; ++i) {
    h ^= s.charCodeAt(i);
    h = Math.imul(h, 16777619);
  }
  return (h >>> 0) / 4294967296;
}

// Strips a subject prefix ("Male:LFWT" -> "LFWT").
export function bareLabel(label) {
  const k = label.lastIndexOf(':');
  return k >= 0 ? label.slice(k + 1) : label;
}

export function isUnlabelled(label) {
  return label.startsWith('*');
}

// [r, g, b] in 0..1 for a label.
export function labelColor(label) {
  const b = bareLabel(label);
  if (isUnlabelled(b)) return [0.6, 0.6, 0.6];
  const u = hash(b);
  let hue;
  if (b[0] === 'L') hue = 0.0 + 0.11 * u;        // red .. orange
  else if (b[0] === 'R') hue = 0.27 + 0.2 * u;  // green .. cyan
  else hue = 0.58 + 0.17 * u;                   // blue .. violet
  return hsl(hue, 0.85, 0.58);
}

export function hsl(h, s, l) {
  const a = s * Math.min(l, 1 - l);
  const f = (n) => {
    const k = (n + h * 12) % 12;
    return l - a * Math.max(-1, Math.min(k - 3, 9 - k, 1));
  };
  return [f(0), f(8), f(4)];
}

// Green at 0, yellow at half of `max`, red at `max` and beyond.
export function residualColor(r, max) {
  const t = Math.max(0, Math.min(1, r / max));
  const g = [0.18, 0.8, 0.44], y = [0.95, 0.77, 0.06], red = [0.91, 0.3, 0.24];
  const [a, b, u] = t < 0.5 ? [g, y, t * 2] : [y, red, (t - 0.5) * 2];
  return [a[0] + (b[0] - a[0]) * u, a[1] + (b[1] - a[1]) * u, a[2] + (b[2] - a[2]) * u];
}

export const STATE_COLORS = {
  measured: [0.3, 0.63, 1.0],
  filled: [1.0, 0.6, 0.1],
  unlabelled: [0.6, 0.6, 0.6],
  unknown: [0.85, 0.85, 0.85],
};

export function cssColor([r, g, b]) {
  return `rgb(${Math.round(r * 255)}, ${Math.round(g * 255)}, ${Math.round(b * 255)})`;
}
