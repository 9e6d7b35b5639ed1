// Plot helpers: uPlot for time series (fast: a 2,000-point, 12-series plot draws in a few ms),
// canvases for the path projections and the azimuth/elevation maps.

import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import { h } from "./dom";
import { onThemeChange, plotInk } from "./theme";
import { niceTicks } from "./ticks";

export const PALETTE = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b",
  "#e377c2", "#7f7f7f", "#bcbd22", "#17becf", "#393b79", "#637939"];

export interface SeriesSpec {
  label: string;
  color?: string;
  dash?: number[];
  width?: number;
  /** "y" (left axis, default) or "r" (right axis). */
  scale?: "y" | "r";
}

export interface TimePlot {
  el: HTMLElement;
  plot: uPlot;
  setData(cols: (number | null)[][]): void;
  destroy(): void;
}

/** A time-series plot that fills its container's width. x is seconds. */
/** Width new plots start with (px) until their container is measured; set by pages that know it. */
export let initialPlotWidth = 600;
export function setInitialPlotWidth(px: number): void {
  if (Number.isFinite(px) && px > 100) initialPlotWidth = Math.floor(px);
}

export interface PlotExtras {
  /** uPlot plugins (the report's mode shading). */
  plugins?: uPlot.Plugin[];
  /** x-axis label; "time (s)" by default. */
  xLabel?: string;
  /** Left axis from 0 (a magnitude such as speed): a constant or tiny series still gets ticks. */
  yFromZero?: boolean;
}

// Axes, grid and labels take the theme's ink when drawn; a theme change redraws every plot.
const livePlots = new Set<uPlot>();
const axisInk = { stroke: () => plotInk().axis, grid: { stroke: () => plotInk().grid }, ticks: { stroke: () => plotInk().grid } };

/** Canvases drawn once (paths, maps) redraw themselves on a theme change while on the page. */
interface Repaint { canvas: HTMLCanvasElement; draw: () => void; bornMs: number }
const repaints = new Set<Repaint>();
const REPAINT_GRACE_MS = 10_000; // a canvas not yet attached may be about to be

export function repaintOnThemeChange(canvas: HTMLCanvasElement, draw: () => void): void {
  const now = performance.now();
  for (const r of repaints) if (!r.canvas.isConnected && now - r.bornMs > REPAINT_GRACE_MS) repaints.delete(r);
  repaints.add({ canvas, draw, bornMs: now });
}

if (typeof document !== "undefined") {
  onThemeChange(() => {
    for (const p of livePlots) p.redraw(false, false);
    for (const r of repaints) r.draw();
  });
}

export function timePlot(title: string, yLabel: string, series: SeriesSpec[], height = 200, rightLabel?: string,
  extras: PlotExtras = {}): TimePlot {
  const el = h("figure", { class: "plot", "aria-label": `${title} plot` });
  const opts: uPlot.Options = {
    title,
    width: initialPlotWidth,
    height,
    plugins: extras.plugins,
    scales: { x: { time: false },
      ...(extras.yFromZero ? { y: { range: (_u: uPlot, _min: number, max: number): uPlot.Range.MinMax => [0, max > 0 ? max * 1.1 : 1] } } : {}) },
    legend: { live: false },
    cursor: { drag: { x: true, y: false } },
    axes: [
      { label: extras.xLabel ?? "time (s)", size: 40, ...axisInk },
      { label: yLabel, size: 60, scale: "y", ...axisInk },
      ...(rightLabel ? [{ label: rightLabel, size: 60, scale: "r", side: 1 as const, ...axisInk, grid: { show: false } }] : []),
    ],
    series: [
      { label: "t (s)" },
      ...series.map((s, i) => ({
        label: s.label,
        stroke: s.color ?? PALETTE[i % PALETTE.length],
        width: s.width ?? 1.5,
        dash: s.dash,
        scale: s.scale ?? "y",
        spanGaps: false,
        points: { show: false },
      })),
    ],
  };
  const empty: uPlot.AlignedData = [[], ...series.map(() => [])] as unknown as uPlot.AlignedData;
  const plot = new uPlot(opts, empty, el);
  livePlots.add(plot);
  // an accessible name on uPlot's canvas (a screen reader otherwise meets an unnamed canvas)
  plot.ctx.canvas.setAttribute("role", "img");
  plot.ctx.canvas.setAttribute("aria-label", `${title}: ${series.map((x) => x.label).join(", ")} over ${extras.xLabel ?? "time (s)"}`);
  let ro: ResizeObserver | null = null;
  if (typeof ResizeObserver !== "undefined") {
    ro = new ResizeObserver((entries) => {
      const w = Math.floor(entries[0].contentRect.width);
      if (w > 50 && Math.abs(w - plot.width) > 2) plot.setSize({ width: w, height });
    });
    ro.observe(el);
  }
  return {
    el,
    plot,
    setData: (cols) => {
      plot.setData(cols as unknown as uPlot.AlignedData);
      el.dataset.points = String(cols[0]?.length ?? 0);
    },
    destroy: () => { ro?.disconnect(); livePlots.delete(plot); plot.destroy(); },
  };
}

/** Column `c` of a list of rows, null-safe: rows[i]?.[c]. */
export function column(rows: ArrayLike<ArrayLike<number | null> | null>, c: number, scale = 1): (number | null)[] {
  const out: (number | null)[] = new Array(rows.length);
  for (let i = 0; i < rows.length; i++) {
    const v = rows[i]?.[c];
    out[i] = v == null || !Number.isFinite(v) ? null : v * scale;
  }
  return out;
}

// --- path projections -----------------------------------------------------------------------

/** Top (x-y) and side (x-z) views of a 3D path, equal axes with ticks in metres, start green,
 * end red; redrawn in the theme's ink when the theme changes. */
export function pathPlot(points: ArrayLike<ArrayLike<number>>, widthPx = 520, heightPx = 240): HTMLCanvasElement {
  const canvas = h("canvas", { class: "path", width: widthPx, height: heightPx, role: "img",
    "aria-label": "Trajectory path: top view (x east, y north, m) and side view (x east, z up, m); start green, end red" });
  const ctx = canvas.getContext("2d");
  if (!ctx || points.length === 0) return canvas;
  const half = widthPx / 2;
  const views: [number, number, string, string][] = [[0, 1, "top view: x east (m)", "y north"], [0, 2, "side view: x east (m)", "z up"]];
  // room for the tick labels: left of the frame (vertical axis), under it (horizontal axis)
  const left = 40, right = 8, top = 18, bottom = 34;
  const draw = () => {
    const ink = plotInk();
    ctx.clearRect(0, 0, widthPx, heightPx);
    ctx.font = "11px system-ui, sans-serif";
    views.forEach(([a, b, xLabel, yLabel], v) => {
      const x0 = v * half;
      let minA = Infinity, maxA = -Infinity, minB = Infinity, maxB = -Infinity;
      for (let i = 0; i < points.length; i++) {
        minA = Math.min(minA, points[i][a]); maxA = Math.max(maxA, points[i][a]);
        minB = Math.min(minB, points[i][b]); maxB = Math.max(maxB, points[i][b]);
      }
      const fw = half - left - right, fh = heightPx - top - bottom; // the frame
      const scale = Math.min(fw, fh) / (Math.max(maxA - minA, maxB - minB, 0.5) * 1.15);
      const cA = (minA + maxA) / 2, cB = (minB + maxB) / 2;
      const fx = x0 + left, fy = top;
      const px = (va: number) => fx + fw / 2 + (va - cA) * scale;
      const py = (vb: number) => fy + fh / 2 - (vb - cB) * scale;
      ctx.strokeStyle = ink.frame;
      ctx.lineWidth = 1;
      ctx.strokeRect(fx, fy, fw, fh);
      ctx.fillStyle = ink.text;
      // horizontal axis: ticks over the frame's whole width, labelled under it
      ctx.textAlign = "center";
      for (const tv of niceTicks(cA - fw / 2 / scale, cA + fw / 2 / scale, 5)) {
        const x = px(tv);
        ctx.strokeStyle = ink.grid;
        ctx.beginPath(); ctx.moveTo(x, fy); ctx.lineTo(x, fy + fh); ctx.stroke();
        ctx.fillText(String(tv), x, fy + fh + 12);
      }
      ctx.fillText(xLabel, fx + fw / 2, heightPx - 6);
      // vertical axis
      ctx.textAlign = "right";
      for (const tv of niceTicks(cB - fh / 2 / scale, cB + fh / 2 / scale, 5)) {
        const y = py(tv);
        ctx.strokeStyle = ink.grid;
        ctx.beginPath(); ctx.moveTo(fx, y); ctx.lineTo(fx + fw, y); ctx.stroke();
        ctx.fillText(String(tv), fx - 4, y + 4);
      }
      ctx.textAlign = "left";
      ctx.fillText(`${yLabel} (m)`, fx, top - 5);
      ctx.strokeStyle = PALETTE[0];
      ctx.lineWidth = 2;
      ctx.beginPath();
      for (let i = 0; i < points.length; i++) {
        if (i === 0) ctx.moveTo(px(points[i][a]), py(points[i][b]));
        else ctx.lineTo(px(points[i][a]), py(points[i][b]));
      }
      ctx.stroke();
      const dot = (p: ArrayLike<number>, color: string) => {
        ctx.fillStyle = color;
        ctx.beginPath();
        ctx.arc(px(p[a]), py(p[b]), 4, 0, 2 * Math.PI);
        ctx.fill();
      };
      dot(points[0], "#2ca02c");
      dot(points[points.length - 1], "#d62728");
    });
  };
  draw();
  repaintOnThemeChange(canvas, draw);
  return canvas;
}

// --- azimuth/elevation maps -----------------------------------------------------------------

// viridis at 9 stops; interpolated linearly
const VIRIDIS: [number, number, number][] = [[68, 1, 84], [71, 44, 122], [59, 81, 139], [44, 113, 142],
  [33, 144, 141], [39, 173, 129], [92, 200, 99], [170, 220, 50], [253, 231, 37]];

export function colormap(f: number): [number, number, number] {
  const x = Math.min(Math.max(Number.isFinite(f) ? f : 0, 0), 1) * (VIRIDIS.length - 1);
  const i = Math.min(Math.floor(x), VIRIDIS.length - 2);
  const t = x - i;
  const [a, b] = [VIRIDIS[i], VIRIDIS[i + 1]];
  return [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t];
}

/** Azimuth/elevation (deg) of a direction: az = atan2(y, x), el = asin(z/|d|). */
export function azEl(d: ArrayLike<number>): [number, number] {
  const n = Math.hypot(d[0], d[1], d[2]) || 1;
  return [(Math.atan2(d[1], d[0]) * 180) / Math.PI, (Math.asin(Math.max(-1, Math.min(1, d[2] / n))) * 180) / Math.PI];
}

/** For each cell of a gridW x gridH equirectangular grid, the index of the nearest direction. */
export function nearestGrid(directions: ArrayLike<ArrayLike<number>>, gridW: number, gridH: number): Int32Array {
  const n = directions.length;
  const ux = new Float64Array(n), uy = new Float64Array(n), uz = new Float64Array(n);
  for (let k = 0; k < n; k++) {
    const d = directions[k];
    const norm = Math.hypot(d[0], d[1], d[2]) || 1;
    ux[k] = d[0] / norm; uy[k] = d[1] / norm; uz[k] = d[2] / norm;
  }
  const out = new Int32Array(gridW * gridH);
  for (let r = 0; r < gridH; r++) {
    const el = (Math.PI / 2) - ((r + 0.5) / gridH) * Math.PI;
    const ce = Math.cos(el), se = Math.sin(el);
    for (let c = 0; c < gridW; c++) {
      const az = -Math.PI + ((c + 0.5) / gridW) * 2 * Math.PI;
      const x = ce * Math.cos(az), y = ce * Math.sin(az), z = se;
      let best = 0, bestDot = -2;
      for (let k = 0; k < n; k++) {
        const dot = x * ux[k] + y * uy[k] + z * uz[k];
        if (dot > bestDot) { bestDot = dot; best = k; }
      }
      out[r * gridW + c] = best;
    }
  }
  return out;
}

export interface MapSpec {
  title: string;
  unit: string;
  values: ArrayLike<number | null>;
  log?: boolean;
  /** Clip the colour range (e.g. condition numbers that go to infinity). */
  clipMax?: number;
  /** Colour range; give two maps the same one to compare them. Default: their own data. */
  range?: [number, number];
  points?: ArrayLike<ArrayLike<number>>;
}

export function finiteRange(values: ArrayLike<number | null>, log: boolean, clipMax?: number): [number, number] {
  let lo = Infinity, hi = -Infinity;
  for (let i = 0; i < values.length; i++) {
    let v = values[i];
    if (v == null || !Number.isFinite(v) || (log && v <= 0)) continue;
    if (clipMax !== undefined) v = Math.min(v, clipMax);
    lo = Math.min(lo, v); hi = Math.max(hi, v);
  }
  if (!Number.isFinite(lo)) return [0, 1];
  return lo === hi ? [lo, lo + 1] : [lo, hi];
}

/** An az/el heat map of one quantity over body-force directions, with optional flight points. */
export function sphereMap(spec: MapSpec, nearest: Int32Array, gridW: number, gridH: number): HTMLElement {
  const W = 360, H = 180, left = 36, bottom = 22, top = 20, right = 70;
  const canvas = h("canvas", { width: W + left + right, height: H + top + bottom, role: "img",
    "aria-label": `${spec.title} over force directions (azimuth/elevation)` });
  const ctx = canvas.getContext("2d");
  const [lo, hi] = spec.range ?? finiteRange(spec.values, !!spec.log, spec.clipMax);
  const norm = (v: number | null): number => {
    if (v == null || Number.isNaN(v)) return NaN;
    const c = Math.min(spec.clipMax ?? Infinity, v);
    return spec.log ? (Math.log10(Math.max(c, lo)) - Math.log10(lo)) / (Math.log10(hi) - Math.log10(lo) || 1) : (c - lo) / (hi - lo);
  };
  const draw = () => {
    if (!ctx) return;
    const ink = plotInk();
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    const small = document.createElement("canvas");
    small.width = gridW; small.height = gridH;
    const sctx = small.getContext("2d");
    if (sctx) {
      const img = sctx.createImageData(gridW, gridH);
      for (let i = 0; i < nearest.length; i++) {
        const f = norm(spec.values[nearest[i]]);
        const [r, g, b] = Number.isNaN(f) ? ink.missing : colormap(f);
        img.data[4 * i] = r; img.data[4 * i + 1] = g; img.data[4 * i + 2] = b; img.data[4 * i + 3] = 255;
      }
      sctx.putImageData(img, 0, 0);
      ctx.imageSmoothingEnabled = true;
      ctx.drawImage(small, left, top, W, H);
    }
    ctx.fillStyle = ink.text;
    ctx.font = "12px system-ui, sans-serif";
    ctx.fillText(spec.title, left, 14);
    ctx.font = "10px system-ui, sans-serif";
    for (const az of [-180, -90, 0, 90, 180]) ctx.fillText(`${az}°`, left + ((az + 180) / 360) * W - 8, top + H + 14);
    for (const el of [90, 0, -90]) ctx.fillText(`${el}°`, 2, top + ((90 - el) / 180) * H + 4);
    // colour bar
    const bx = left + W + 10;
    for (let y = 0; y < H; y++) {
      const [r, g, b] = colormap(1 - y / H);
      ctx.fillStyle = `rgb(${r | 0},${g | 0},${b | 0})`;
      ctx.fillRect(bx, top + y, 12, 1);
    }
    ctx.fillStyle = ink.text;
    const lbl = (v: number) => (Math.abs(v) >= 100 ? v.toFixed(0) : Math.abs(v) >= 1 ? v.toFixed(2) : v.toFixed(3));
    // five ticks along the bar (log-spaced on a log scale): the values the colours stand for
    for (let k = 0; k <= 4; k++) {
      const f = k / 4;
      const v = spec.log ? 10 ** (Math.log10(lo) + f * (Math.log10(hi) - Math.log10(lo))) : lo + f * (hi - lo);
      const y = top + (1 - f) * H;
      ctx.fillRect(bx + 12, y - 0.5, 3, 1);
      ctx.fillText(`${k === 4 ? "≥" : k === 0 ? "≤" : ""}${lbl(v)}`, bx + 17, Math.min(top + H, Math.max(top + 8, y + 4)));
    }
    if (spec.unit) ctx.fillText(spec.unit, bx, top - 6);
    if (spec.points) {
      ctx.strokeStyle = "#fff";
      ctx.fillStyle = "#e4002b";
      for (let i = 0; i < spec.points.length; i++) {
        const [az, el] = azEl(spec.points[i]);
        const x = left + ((az + 180) / 360) * W, y = top + ((90 - el) / 180) * H;
        ctx.beginPath();
        ctx.arc(x, y, 3, 0, 2 * Math.PI);
        ctx.fill();
        ctx.stroke();
      }
    }
  };
  draw();
  repaintOnThemeChange(canvas, draw);
  return h("figure", { class: "map" }, canvas,
    h("figcaption", {}, `${spec.title}: azimuth (x) / elevation (y) of the desired body force${spec.log ? ", log colour scale" : ""}${spec.points ? "; red dots: this flight" : ""}.`));
}
