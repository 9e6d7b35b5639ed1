// Campaigns page logic without the DOM: progress and status text, the histogram and Pareto
// scatter geometry, the sensitivity heatmap's colours and cell labels (docs/frontend.md).

import { fmtNum } from "./format";
import { niceStep, niceTicks } from "./ticks";

export interface ProgressLike { flights_done: number; flights_planned: number; status_counts: Record<string, number> }

/** Still running: some planned flights have no result yet (the page polls then). */
export function unfinished(c: ProgressLike): boolean {
  return c.flights_done < c.flights_planned;
}

/** "3 / 4 flights (75 %)". */
export function progressText(c: ProgressLike): string {
  const pct = c.flights_planned > 0 ? Math.floor((100 * c.flights_done) / c.flights_planned) : 100;
  return `${c.flights_done} / ${c.flights_planned} flights (${pct} %)`;
}

/** "ok 3 · crashed 1", ok first, then the other statuses alphabetically. */
export function statusText(counts: Record<string, number>): string {
  const keys = Object.keys(counts).sort((a, b) => (a === "ok" ? -1 : b === "ok" ? 1 : a.localeCompare(b)));
  return keys.length ? keys.map((k) => `${k} ${counts[k]}`).join(" · ") : "no flight finished yet";
}

/** A linear map of [d0, d1] onto [r0, r1]; a zero-width domain maps to the range's middle. */
export function linear(d0: number, d1: number, r0: number, r1: number): (v: number) => number {
  if (!(d1 !== d0)) return () => (r0 + r1) / 2;
  return (v) => r0 + ((v - d0) / (d1 - d0)) * (r1 - r0);
}

export interface Box { width: number; height: number; left: number; right: number; top: number; bottom: number }
export const PLOT_BOX: Box = { width: 320, height: 180, left: 48, right: 10, top: 10, bottom: 34 };

export interface Bar { x: number; y: number; w: number; h: number; lo: number; hi: number; count: number }

/** Bars of a histogram (edges from the API) in SVG units of `box`, y up from the bottom axis. */
export function histogramBars(edges: number[], counts: number[], box: Box = PLOT_BOX): Bar[] {
  if (edges.length !== counts.length + 1 || !counts.length) return [];
  const x = linear(edges[0], edges[edges.length - 1], box.left, box.width - box.right);
  const top = Math.max(...counts, 1);
  const y = linear(0, top, box.height - box.bottom, box.top);
  return counts.map((count, i) => {
    const x0 = x(edges[i]), x1 = x(edges[i + 1]);
    const w = Math.max(1, x1 - x0 - 1);
    return { x: x0, y: y(count), w: edges.length === 2 ? box.width - box.left - box.right : w, h: y(0) - y(count),
      lo: edges[i], hi: edges[i + 1], count };
  });
}

/** A tick's label at the decimals its step needs ("0.0005" for a step of 0.0005, "10000"). */
export function tickLabel(v: number, step: number): string {
  // niceStep's steps are 1, 2 or 5 x 10^k: the step's leading digit is the last one needed
  return v.toFixed(Math.min(12, Math.max(0, -Math.floor(Math.log10(step) + 1e-9))));
}

export interface Dot { index: number; px: number; py: number; x: number; y: number; front: boolean }

/** Scatter points in SVG units of `box`, the axes padded 5 % so no point sits on a frame. */
export function scatterDots(points: { index: number; x: number; y: number; front: boolean }[], box: Box = PLOT_BOX):
  { dots: Dot[]; xTicks: { v: number; px: number; label: string }[]; yTicks: { v: number; py: number; label: string }[] } {
  if (!points.length) return { dots: [], xTicks: [], yTicks: [] };
  const pad = (lo: number, hi: number): [number, number] => {
    const d = hi - lo || Math.abs(hi) || 1;
    return [lo - 0.05 * d, hi + 0.05 * d];
  };
  const [x0, x1] = pad(Math.min(...points.map((p) => p.x)), Math.max(...points.map((p) => p.x)));
  const [y0, y1] = pad(Math.min(...points.map((p) => p.y)), Math.max(...points.map((p) => p.y)));
  const sx = linear(x0, x1, box.left, box.width - box.right);
  const sy = linear(y0, y1, box.height - box.bottom, box.top);
  return {
    dots: points.map((p) => ({ index: p.index, x: p.x, y: p.y, front: p.front, px: sx(p.x), py: sy(p.y) })),
    xTicks: niceTicks(x0, x1, 4).filter((v) => v >= x0 && v <= x1).map((v) => ({ v, px: sx(v), label: tickLabel(v, niceStep(x0, x1, 4)) })),
    yTicks: niceTicks(y0, y1, 4).filter((v) => v >= y0 && v <= y1).map((v) => ({ v, py: sy(v), label: tickLabel(v, niceStep(y0, y1, 4)) })),
  };
}

/** The front as a staircase through its dots sorted by x (what "non-dominated" looks like). */
export function frontPath(dots: Dot[]): string {
  const f = dots.filter((d) => d.front).sort((a, b) => a.x - b.x);
  return f.map((d, i) => `${i ? "L" : "M"}${d.px.toFixed(1)},${d.py.toFixed(1)}`).join(" ");
}

/** Diverging colour of a rank correlation: blue (-1) through near-white (0) to red (+1);
 * null (no rho: too few flights, a constant input) gets the theme's "missing" grey. */
export function rhoColor(rho: number | null | undefined, missing: [number, number, number]): string {
  if (rho == null || !Number.isFinite(rho)) return `rgb(${missing.join(", ")})`;
  const t = Math.max(-1, Math.min(1, rho));
  const white: [number, number, number] = [247, 247, 247];
  const end: [number, number, number] = t < 0 ? [33, 102, 172] : [178, 24, 43];
  const a = Math.abs(t);
  const c = white.map((w, i) => Math.round(w + (end[i] - w) * a));
  return `rgb(${c.join(", ")})`;
}

/** Text colour readable on rhoColor(rho). */
export function rhoInk(rho: number | null | undefined): string {
  return rho != null && Math.abs(rho) > 0.6 ? "#ffffff" : "#1b1d21";
}

export interface SensitivityLike { input: string; metric: string; n: number; rho?: number | null; p_value?: number | null; note?: string | null }

/** The cell's text ("0.82") and its full reading for screen readers and the tooltip. */
export function cellText(s: SensitivityLike): { text: string; label: string } {
  const what = `${s.metric} against ${s.input}`;
  if (s.rho == null) return { text: "–", label: `${what}: no correlation, ${s.note ?? "not computed"} (n = ${s.n})` };
  return { text: fmtNum(s.rho, 2), label: `${what}: Spearman rho ${fmtNum(s.rho, 3)}, p = ${fmtNum(s.p_value, 3)}, n = ${s.n}` };
}

/** The matrix as rows (inputs) x columns (metrics); a missing pair is undefined. */
export function sensitivityGrid<T extends SensitivityLike>(cells: T[], inputs: string[], metrics: string[]): (T | undefined)[][] {
  const at = new Map(cells.map((c) => [`${c.input}\u0000${c.metric}`, c]));
  return inputs.map((i) => metrics.map((m) => at.get(`${i}\u0000${m}`)));
}

/** The value of a flight's input or metric as the tables show it. */
export function fmtValue(v: number | null | undefined): string {
  if (v == null || !Number.isFinite(v)) return "n/a";
  const a = Math.abs(v);
  return a !== 0 && (a < 1e-3 || a >= 1e5) ? v.toExponential(3) : String(Number(v.toPrecision(4)));
}
