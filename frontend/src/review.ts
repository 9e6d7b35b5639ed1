// Flight review logic (no DOM): mode bands and event marks for the time plots, message
// severities, the per-plot anchors, one-line explanations of derived quantities, and the
// 3D path projection with attitude triads.

import type { FlightReport, FlightReview } from "./types";

export interface Band { start: number; end: number; color: string; label: string }
export interface Mark { t: number; color: string; label: string }

/** One colour per PX4 mode name (Flight Review shades each mode in its own colour). */
export const MODE_COLORS: Record<string, string> = {
  MANUAL: "#ff7f0e", STABILIZED: "#bcbd22", ACRO: "#8c564b", ALTCTL: "#e377c2", POSCTL: "#2ca02c",
  OFFBOARD: "#1f77b4", HOLD: "#17becf", TAKEOFF: "#9467bd", LAND: "#7f7f7f", RTL: "#d62728",
  MISSION: "#393b79", DESCEND: "#637939", TERMINATION: "#000000", PRECLAND: "#8c6d31",
  FOLLOW_TARGET: "#843c39", READY: "#17becf",
};
const OTHER_MODE = "#aaaaaa";

export function modeColor(mode: string): string {
  return MODE_COLORS[mode] ?? OTHER_MODE;
}

/** Bands of the armed mode intervals (disarmed time stays unshaded, as in Flight Review). */
export function modeBands(modes: FlightReview["modes"]): Band[] {
  return modes.filter((m) => m.armed && m.end_s > m.start_s)
    .map((m) => ({ start: m.start_s, end: m.end_s, color: modeColor(m.mode), label: m.mode }));
}

const EVENT_COLORS: Record<string, string> = {
  arm: "#2ca02c", disarm: "#d62728", mode: "#555555", takeoff: "#1f77b4", landing: "#9467bd", failsafe: "#e4002b",
};

export function eventMarks(events: FlightReview["events"]): Mark[] {
  return events.map((e) => ({ t: e.t_s, color: EVENT_COLORS[e.kind] ?? "#555", label: `${e.kind}: ${e.text}` }));
}

/** CSS class of a message's severity (colours in style.css). */
export function severityClass(severity: string): string {
  return `sev-${["debug", "info", "warning", "error", "fatal"].includes(severity) ? severity : "unknown"}`;
}

/** The anchor id of a plot from its title: lower case, words joined by "-". */
export function plotSlug(title: string): string {
  return title.normalize("NFKD").toLowerCase().replace(/[^a-z0-9]+/g, "-").replace(/^-+|-+$/g, "") || "plot";
}

/** One line per derived quantity, shown on hover. The report's own `explanations` (with the
 * vehicle config's numbers) take precedence over this table; it covers the keys the report does
 * not explain and reports cached before it did (the same definitions: docs/api.md,
 * voliro_core/analysis/efficiency.py). */
export const EXPLANATIONS: Record<string, string> = {
  energy_j: "Energy drawn from the battery: the integral of battery voltage × current over the flight.",
  pos_err: "Position error: distance between the vehicle's position and its setpoint, paired by vehicle time.",
  att_err: "Attitude error: the rotation angle between the vehicle's attitude and its setpoint attitude.",
  eta_p: "η_P = P_ideal(|F_b|) / p: the least power that produces the rotors' net force F_b over the electrical power drawn (in steady hover the paper's p_h / p; airborne only).",
  eta_f: "η_f = |Σ thrust vectors| / Σ thrust magnitudes: the share of rotor thrust not cancelled by tilting (airborne only).",
  time_near_singularity_s: "Time the desired body force was within the config's angles of an allocation singularity (rank loss or an arm axis), airborne.",
  link_gaps: "Stretches where the ground station heard nothing from the vehicle; nothing is interpolated across them.",
  rates_fft: "Amplitude spectrum 2/N·|FFT| of the body rates over the flight, as Flight Review's Angular Velocity FFT.",
  vibration: "Vibration level: the variation of the acceleration within each second (or PX4's own vibration metric).",
  hover_power: "Electrical power needed to hover with the body force in that direction.",
  force_envelope: "Largest force the vehicle can produce in that body direction.",
  condition_number: "Condition number of the allocation: large values mean small wrench changes need large actuator changes.",
};

export function explain(key: string, report?: FlightReport | null): string {
  const own = (report as { explanations?: Record<string, string> } | null | undefined)?.explanations;
  return own?.[key] ?? EXPLANATIONS[key] ?? "";
}

// --- 3D path --------------------------------------------------------------------------------

export type Vec3 = [number, number, number];

/** Body axes x, y, z in the world frame of a unit quaternion wxyz (body -> world). */
export function triad(q: ArrayLike<number>): [Vec3, Vec3, Vec3] {
  const [w, x, y, z] = [q[0], q[1], q[2], q[3]];
  return [
    [1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)],
    [2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)],
    [2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)],
  ];
}

/** Orthographic view of world ENU from a camera at azimuth (about z; 0: looking north) and
 * elevation above the horizon; returns screen (right, up) and depth (towards the viewer). */
export function project(p: ArrayLike<number>, azimuthRad: number, elevationRad: number): Vec3 {
  const ca = Math.cos(azimuthRad), sa = Math.sin(azimuthRad);
  const ce = Math.cos(elevationRad), se = Math.sin(elevationRad);
  const right = ca * p[0] + sa * p[1];
  const fwd = -sa * p[0] + ca * p[1];
  // seen from above at elevation > 0: farther points (larger fwd) sit higher on the screen
  return [right, ce * p[2] + se * fwd, se * p[2] - ce * fwd];
}

/** Indices of `count` evenly spaced samples of `n` (the attitude triads along the path). */
export function evenIndices(n: number, count: number): number[] {
  if (n <= 0 || count <= 0) return [];
  if (count >= n) return Array.from({ length: n }, (_, i) => i);
  const out: number[] = [];
  for (let k = 0; k < count; k++) out.push(Math.round((k * (n - 1)) / Math.max(count - 1, 1)));
  return [...new Set(out)];
}

/** Colour-range bounds at the given quantiles of the finite values (a map whose values are
 * nearly uniform except a few extremes then still shows its structure). */
export function quantileRange(values: ArrayLike<number | null>, lo = 0.02, hi = 0.98, log = false): [number, number] {
  const v: number[] = [];
  for (let i = 0; i < values.length; i++) {
    const x = values[i];
    if (x != null && Number.isFinite(x) && (!log || x > 0)) v.push(x);
  }
  if (!v.length) return [0, 1];
  v.sort((a, b) => a - b);
  const at = (f: number) => v[Math.min(v.length - 1, Math.max(0, Math.round(f * (v.length - 1))))];
  const a = at(lo), b = at(hi);
  return a === b ? [a, a + (Math.abs(a) || 1) * 1e-3] : [a, b];
}
