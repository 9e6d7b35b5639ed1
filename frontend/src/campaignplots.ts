// Campaigns page drawing: per-metric histograms and the Pareto scatter as SVG (each with an
// accessible name and its numbers as text), the sensitivity matrix as a table coloured as a
// heatmap (the table is its own accessible alternative). Geometry: ./campaigns. Ink from the
// theme (var(--fg) etc. in campaigns.css), so a theme change needs no redraw.

import { h } from "./dom";
import { fmtNum } from "./format";
import { cellText, frontPath, histogramBars, PLOT_BOX, rhoColor, rhoInk, scatterDots, sensitivityGrid, type Dot } from "./campaigns";
import { plotInk } from "./theme";
import type { CampaignHistogram, CampaignPareto, CampaignSensitivity } from "./types";

const SVG_NS = "http://www.w3.org/2000/svg";

function s<K extends keyof SVGElementTagNameMap>(tag: K, attrs: Record<string, string | number> = {}, ...children: (SVGElement | string)[]): SVGElementTagNameMap[K] {
  const el = document.createElementNS(SVG_NS, tag);
  for (const [k, v] of Object.entries(attrs)) el.setAttribute(k, String(v));
  for (const c of children) el.append(c);
  return el;
}

function frame(label: string, xLabel: string, yLabel: string): SVGSVGElement {
  const b = PLOT_BOX;
  return s("svg", { viewBox: `0 0 ${b.width} ${b.height}`, class: "cmp-plot", role: "img", "aria-label": label },
    s("line", { x1: b.left, y1: b.height - b.bottom, x2: b.width - b.right, y2: b.height - b.bottom, class: "axis" }),
    s("line", { x1: b.left, y1: b.top, x2: b.left, y2: b.height - b.bottom, class: "axis" }),
    s("text", { x: (b.left + b.width - b.right) / 2, y: b.height - 4, "text-anchor": "middle", class: "lbl" }, xLabel),
    s("text", { x: 10, y: (b.top + b.height - b.bottom) / 2, "text-anchor": "middle", class: "lbl",
      transform: `rotate(-90 10 ${(b.top + b.height - b.bottom) / 2})` }, yLabel));
}

/** One metric's histogram; flights without a value are named under it, not binned. */
export function histogramFigure(hist: CampaignHistogram): HTMLElement {
  const bars = histogramBars(hist.edges, hist.counts);
  const label = hist.n
    ? `Histogram of ${hist.metric}: ${hist.n} flights from ${fmtNum(hist.edges[0], 4)} to ${fmtNum(hist.edges[hist.edges.length - 1], 4)}` +
      `, counts ${hist.counts.join(", ")}`
    : `Histogram of ${hist.metric}: no flight has a value`;
  const svg = frame(label, hist.metric, "flights");
  const b = PLOT_BOX;
  for (const bar of bars) {
    svg.append(s("rect", { x: bar.x, y: bar.y, width: bar.w, height: Math.max(0, bar.h), class: "bar" },
      s("title", {}, `${fmtNum(bar.lo, 4)} to ${fmtNum(bar.hi, 4)}: ${bar.count} flights`)));
  }
  if (hist.edges.length) {
    const lo = hist.edges[0], hi = hist.edges[hist.edges.length - 1];
    svg.append(s("text", { x: b.left, y: b.height - b.bottom + 12, "text-anchor": "start", class: "tick" }, fmtNum(lo, 3)),
      s("text", { x: b.width - b.right, y: b.height - b.bottom + 12, "text-anchor": "end", class: "tick" }, fmtNum(hi, 3)));
  }
  const top = Math.max(0, ...hist.counts);
  svg.append(s("text", { x: b.left - 4, y: b.top + 8, "text-anchor": "end", class: "tick" }, String(top)));
  return h("figure", { class: "cmp-fig", "data-testid": `hist-${hist.metric}`, "data-n": String(hist.n) }, svg,
    h("figcaption", {}, `${hist.metric}: ${hist.n} flights`, hist.missing ? `, ${hist.missing} without a value (failed or no samples)` : ""));
}

/** The inputs x metrics Spearman matrix as a table, each cell coloured by rho. */
export function sensitivityTable(cells: CampaignSensitivity[], inputs: string[], metrics: string[]): HTMLElement {
  const grid = sensitivityGrid(cells, inputs, metrics);
  const missing = plotInk().missing;
  return h("div", { class: "scroll cmp-heat-wrap" }, h("table", { class: "list cmp-heat", "data-testid": "sensitivity" },
    h("caption", {}, "Spearman rank correlation of each metric (columns) with each input (rows); – where it cannot be computed"),
    h("thead", {}, h("tr", {}, h("th", { scope: "col" }, "input"), ...metrics.map((m) => h("th", { scope: "col" }, m)))),
    h("tbody", {}, ...grid.map((row, r) => h("tr", {}, h("th", { scope: "row" }, inputs[r]), ...row.map((c) => {
      if (!c) return h("td", {}, "");
      const { text, label } = cellText(c);
      const td = h("td", { title: label, "aria-label": label, "data-input": c.input, "data-metric": c.metric }, text);
      td.style.backgroundColor = rhoColor(c.rho, missing); // CSSOM: the CSP refuses inline style attributes
      td.style.color = c.rho == null ? "" : rhoInk(c.rho);
      return td;
    }))))));
}

/** The Pareto scatter: every ok flight, the front highlighted and joined; each point a button. */
export function paretoFigure(p: CampaignPareto, selected: number | null, onPick: (index: number) => void): HTMLElement {
  const { dots, xTicks, yTicks } = scatterDots(p.points);
  const label = `Pareto front of ${p.x} (${p.x_sense}) against ${p.y} (${p.y_sense}): ${p.points.length} flights, ` +
    `${p.front.length} on the front (flights ${p.front.join(", ") || "none"})`;
  const svg = frame(label, `${p.x} (${p.x_sense})`, `${p.y} (${p.y_sense})`);
  const b = PLOT_BOX;
  for (const t of xTicks) svg.append(s("text", { x: t.px, y: b.height - b.bottom + 12, "text-anchor": "middle", class: "tick" }, t.label));
  for (const t of yTicks) svg.append(s("text", { x: b.left - 3, y: t.py + 3, "text-anchor": "end", class: "tick" }, t.label));
  const path = frontPath(dots);
  if (path) svg.append(s("path", { d: path, class: "front-line" }));
  const dot = (d: Dot) => {
    const name = `flight ${d.index}: ${p.x} ${fmtNum(d.x, 4)}, ${p.y} ${fmtNum(d.y, 4)}${d.front ? ", on the Pareto front" : ""}`;
    const c = s("circle", { cx: d.px, cy: d.py, r: d.front ? 5 : 3.5, tabindex: 0, role: "button", "aria-label": name,
      class: `pt${d.front ? " front" : ""}${d.index === selected ? " sel" : ""}`, "data-index": d.index, "data-front": String(d.front) },
    s("title", {}, name));
    c.addEventListener("click", () => onPick(d.index));
    c.addEventListener("keydown", (e) => { if (e.key === "Enter" || e.key === " ") { e.preventDefault(); onPick(d.index); } });
    return c;
  };
  // dominated points first, so the front's are on top and get the clicks where they overlap
  for (const d of dots.filter((x) => !x.front)) svg.append(dot(d));
  for (const d of dots.filter((x) => x.front)) svg.append(dot(d));
  return h("figure", { class: "cmp-fig cmp-pareto", "data-testid": "pareto" }, svg,
    h("figcaption", {}, p.note ?? `${p.front.length} of ${p.points.length} flights on the front (larger dots, joined); ` +
      "click a point (or focus it and press Enter) for that flight"));
}
