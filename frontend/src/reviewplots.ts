// Flight review drawing: mode shading and event lines on uPlot time plots, the 3D path with
// attitude triads (a canvas projection), the mode legend, message log and parameter tables.

import type uPlot from "uplot";
import { h } from "./dom";
import { fmtNum } from "./format";
import { PALETTE, repaintOnThemeChange } from "./plots";
import { plotInk } from "./theme";
import { type Band, evenIndices, type Mark, modeColor, project, severityClass, triad } from "./review";
import type { FlightReview } from "./types";

/** A uPlot plugin shading each band (translucent) and drawing a line at each mark, under
 * the series. */
export function shadingPlugin(bands: Band[], marks: Mark[]): uPlot.Plugin {
  return {
    hooks: {
      drawAxes: [(u: uPlot) => {
        const { ctx, bbox } = u;
        ctx.save();
        ctx.beginPath();
        ctx.rect(bbox.left, bbox.top, bbox.width, bbox.height);
        ctx.clip();
        ctx.globalAlpha = 0.14;
        for (const b of bands) {
          const x0 = u.valToPos(b.start, "x", true), x1 = u.valToPos(b.end, "x", true);
          ctx.fillStyle = b.color;
          ctx.fillRect(Math.min(x0, x1), bbox.top, Math.max(1, Math.abs(x1 - x0)), bbox.height);
        }
        ctx.globalAlpha = 0.8;
        ctx.lineWidth = 1;
        for (const m of marks) {
          const x = Math.round(u.valToPos(m.t, "x", true)) + 0.5;
          ctx.strokeStyle = m.color;
          ctx.setLineDash([3, 3]);
          ctx.beginPath();
          ctx.moveTo(x, bbox.top);
          ctx.lineTo(x, bbox.top + bbox.height);
          ctx.stroke();
        }
        ctx.restore();
      }],
    },
  };
}

/** The mode colours used on the plots, with the events' meaning. */
export function modeLegend(review: FlightReview): HTMLElement {
  const seen = [...new Set(review.modes.filter((m) => m.armed).map((m) => m.mode))];
  return h("div", { class: "mode-legend", "data-testid": "mode-legend" },
    h("span", {}, "Flight modes (shaded while armed): "),
    ...seen.map((m) => {
      const swatch = h("span", { class: "swatch" });
      swatch.style.backgroundColor = modeColor(m); // CSSOM: the page's CSP refuses inline style attributes
      return h("span", { class: "mode-chip", "data-mode": m }, swatch, m);
    }),
    h("span", {}, " · dashed lines: events (arm, disarm, mode change, take-off, landing, failsafe)"));
}

export function eventsTable(review: FlightReview): HTMLElement {
  if (!review.events.length) return h("p", {}, "No events recorded.");
  return h("table", { class: "list", "data-testid": "events" },
    h("thead", {}, h("tr", {}, ...["time (s)", "event", ""].map((c) => h("th", { scope: "col" }, c)))),
    h("tbody", {}, ...review.events.map((e) => h("tr", { "data-kind": e.kind },
      h("td", {}, fmtNum(e.t_s, 1)), h("td", {}, e.kind), h("td", {}, e.text)))));
}

// PX4 colours some console messages with ANSI escapes ("\x1b[32mReady for takeoff!\x1b[0m")
const ANSI_ESCAPE = new RegExp("\u001b\\[[0-9;]*[A-Za-z]", "g");

/** A vehicle message without its terminal colour codes. */
export function plainText(text: string): string {
  return text.replace(ANSI_ESCAPE, "");
}

export function messagesTable(review: FlightReview): HTMLElement {
  if (!review.messages.length) return h("p", {}, review.unavailable.messages ?? "No messages.");
  return h("div", { class: "scroll log-scroll" }, h("table", { class: "list", "data-testid": "message-log" },
    h("thead", {}, h("tr", {}, ...["time (s)", "severity", "message"].map((c) => h("th", { scope: "col" }, c)))),
    h("tbody", {}, ...review.messages.map((m) => h("tr", { class: severityClass(m.severity), "data-severity": m.severity },
      h("td", {}, fmtNum(m.t_s, 2)), h("td", {}, m.severity), h("td", {}, plainText(m.text)))))));
}

export function paramsTable(review: FlightReview): HTMLElement {
  const p = review.parameters;
  const note = h("p", {}, `${p.changed.length} of ${p.compared} parameters differ from ${p.defaults_source || "their defaults"}`
    + `${p.without_default ? `; ${p.without_default} without a known default are not compared` : ""} (RC and calibration parameters left out).`);
  const rows = p.changed.map((c) => h("tr", { "data-param": c.name },
    h("td", {}, c.name), h("td", {}, String(+c.value.toPrecision(7))), h("td", {}, String(+c.default.toPrecision(7))), h("td", {}, c.description)));
  const inFlight = p.changed_in_flight.length
    ? h("p", {}, "Changed during the flight: ", p.changed_in_flight.map((c) => `${c.name} = ${+c.value.toPrecision(7)} at ${fmtNum(c.t_s, 1)} s`).join("; "))
    : "";
  return h("div", {}, note, h("div", { class: "scroll log-scroll" }, h("table", { class: "list", "data-testid": "changed-params" },
    h("thead", {}, h("tr", {}, ...["name", "value", "default", "description"].map((c) => h("th", { scope: "col" }, c)))),
    h("tbody", {}, ...rows))), inFlight);
}

const AXIS_COLORS = ["#d62728", "#2ca02c", "#1f77b4"]; // body x, y, z: red, green, blue

/** The path in 3D (orthographic, seen from azimuth -60°, elevation 30°) with the vehicle's
 * body axes drawn at evenly spaced samples; drag to turn the view. */
export function path3d(path: FlightReview["path"], widthPx = 520, heightPx = 360, triads = 24): HTMLCanvasElement {
  const canvas = h("canvas", { class: "path3d", width: widthPx, height: heightPx, role: "img", tabindex: "0",
    "aria-label": "3D flight path with the vehicle's attitude (body x red, y green, z blue) along it; drag or use the arrow keys to turn" });
  const ctx = canvas.getContext("2d");
  const pts = path.position_m;
  if (!ctx || !pts.length) return canvas;
  let az = -Math.PI / 3, el = Math.PI / 6;
  const c: [number, number, number] = [0, 1, 2].map((k) => {
    let lo = Infinity, hi = -Infinity;
    for (const p of pts) { lo = Math.min(lo, p[k]); hi = Math.max(hi, p[k]); }
    return (lo + hi) / 2;
  }) as [number, number, number];
  let span = 0.5;
  for (const p of pts) span = Math.max(span, Math.hypot(p[0] - c[0], p[1] - c[1], p[2] - c[2]) * 2);
  const scale = (Math.min(widthPx, heightPx) - 40) / span;
  const arm = span / 14; // triad length: a fixed share of the path's size
  const idx = evenIndices(pts.length, triads);
  const draw = () => {
    ctx.clearRect(0, 0, widthPx, heightPx);
    const scr = (p: ArrayLike<number>): [number, number] => {
      const [r, u] = project([p[0] - c[0], p[1] - c[1], p[2] - c[2]], az, el);
      return [widthPx / 2 + r * scale, heightPx / 2 - u * scale];
    };
    // ground grid at the lowest point
    ctx.strokeStyle = plotInk().grid;
    ctx.lineWidth = 1;
    const zg = Math.min(...pts.map((p) => p[2]));
    for (let k = -2; k <= 2; k++) {
      const a = scr([c[0] + (k * span) / 4, c[1] - span / 2, zg]), b = scr([c[0] + (k * span) / 4, c[1] + span / 2, zg]);
      const d = scr([c[0] - span / 2, c[1] + (k * span) / 4, zg]), e = scr([c[0] + span / 2, c[1] + (k * span) / 4, zg]);
      ctx.beginPath(); ctx.moveTo(...a); ctx.lineTo(...b); ctx.moveTo(...d); ctx.lineTo(...e); ctx.stroke();
    }
    ctx.strokeStyle = PALETTE[0];
    ctx.lineWidth = 2;
    ctx.beginPath();
    pts.forEach((p, i) => (i ? ctx.lineTo(...scr(p)) : ctx.moveTo(...scr(p))));
    ctx.stroke();
    ctx.lineWidth = 1.5;
    for (const i of idx) {
      const q = path.quat_wxyz[i];
      if (!q) continue;
      const o = scr(pts[i]);
      triad(q).forEach((ax, k) => {
        ctx.strokeStyle = AXIS_COLORS[k];
        ctx.beginPath();
        ctx.moveTo(...o);
        ctx.lineTo(...scr([pts[i][0] + ax[0] * arm, pts[i][1] + ax[1] * arm, pts[i][2] + ax[2] * arm]));
        ctx.stroke();
      });
    }
    const dot = (p: ArrayLike<number>, color: string) => { ctx.fillStyle = color; ctx.beginPath(); ctx.arc(...scr(p), 4, 0, 2 * Math.PI); ctx.fill(); };
    dot(pts[0], "#2ca02c");
    dot(pts[pts.length - 1], "#d62728");
    ctx.fillStyle = plotInk().text;
    ctx.font = "12px system-ui, sans-serif";
    ctx.fillText(`${span.toFixed(2)} m across · view az ${Math.round((az * 180) / Math.PI)}°, el ${Math.round((el * 180) / Math.PI)}°`, 8, heightPx - 8);
  };
  let drag: [number, number] | null = null;
  canvas.addEventListener("pointerdown", (e) => { drag = [e.clientX, e.clientY]; canvas.setPointerCapture?.(e.pointerId); });
  canvas.addEventListener("pointerup", () => { drag = null; });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    az -= (e.clientX - drag[0]) * 0.01;
    el = Math.max(-Math.PI / 2, Math.min(Math.PI / 2, el + (e.clientY - drag[1]) * 0.01));
    drag = [e.clientX, e.clientY];
    draw();
  });
  canvas.addEventListener("keydown", (e) => {
    const step = Math.PI / 18;
    if (e.key === "ArrowLeft") az += step; else if (e.key === "ArrowRight") az -= step;
    else if (e.key === "ArrowUp") el = Math.min(Math.PI / 2, el + step); else if (e.key === "ArrowDown") el = Math.max(-Math.PI / 2, el - step);
    else return;
    e.preventDefault();
    draw();
  });
  draw();
  repaintOnThemeChange(canvas, draw);
  return canvas;
}
