// Flight report: setpoint vs actual, tilt, rotor power, battery, efficiency over time; the
// efficiency map with this flight's hover points; force envelope and condition-number maps.

import type { AppContext, Page } from "../app";
import { h, message } from "../dom";
import { lttbIndices, pick } from "../downsample";
import { fmtDuration, fmtEnergy, fmtNum } from "../format";
import { perf } from "../perf";
import { column, finiteRange, nearestGrid, PALETTE, setInitialPlotWidth, sphereMap, timePlot, type TimePlot } from "../plots";
import type { AnalysisMaps, FlightReport } from "../types";
import { linkGapsText } from "../recording";

const errorText = (e: unknown) => (e instanceof Error ? e.message : String(e));
const MAX_POINTS = 1500; // more than a laptop plot has pixels
const GRID_W = 120;
const GRID_H = 60;
const RAD2DEG = 180 / Math.PI;

/** Condition numbers are unbounded at singularities; colour them up to this (log scale). */
const COND_CLIP = 1e3;

let mapsCache: Promise<AnalysisMaps> | null = null;

export function reportPlots(r: FlightReport): { el: HTMLElement; plots: TimePlot[] } {
  const s = r.series;
  // one index set for all plots, chosen on the position error (where the interesting things are)
  const idx = lttbIndices(s.t_s, s.pos_err_m.length ? s.pos_err_m : s.t_s, MAX_POINTS);
  const t = pick(s.t_s, idx);
  const rows = <T,>(a: T[]) => pick(a, idx);
  const plots: TimePlot[] = [];
  const add = (p: TimePlot, cols: (number | null)[][]) => { plots.push(p); p.setData([t, ...cols]); return p.el; };
  const pos = rows(s.position_m), spPos = rows(s.setpoint_position_m);
  const eul = rows(s.euler_deg), spEul = rows(s.setpoint_euler_deg);
  const tm = rows(s.tilt_meas_rad), tc = rows(s.tilt_cmd_rad), rp = rows(s.rotor_power_w);
  const dashed = [5, 4];
  const xyz = ["x", "y", "z"], rpy = ["roll", "pitch", "yaw"];
  const el = h("div", { class: "report-plots" },
    add(timePlot("Position: actual vs setpoint", "m", [...xyz.map((n, i) => ({ label: n, color: PALETTE[i] })),
      ...xyz.map((n, i) => ({ label: `${n} setpoint`, color: PALETTE[i], dash: dashed }))]),
    [0, 1, 2].map((c) => column(pos, c)).concat([0, 1, 2].map((c) => column(spPos, c)))),
    add(timePlot("Attitude: actual vs setpoint", "°", [...rpy.map((n, i) => ({ label: n, color: PALETTE[i] })),
      ...rpy.map((n, i) => ({ label: `${n} setpoint`, color: PALETTE[i], dash: dashed }))]),
    [0, 1, 2].map((c) => column(eul, c)).concat([0, 1, 2].map((c) => column(spEul, c)))),
    add(timePlot("Tracking error", "pos. error (m)", [{ label: "position (m)" }, { label: "attitude (°)", scale: "r" }], 200, "att. error (°)"),
      [rows(s.pos_err_m), rows(s.att_err_deg)]),
    add(timePlot("Tilt angles: measured (solid) vs commanded (dashed)", "°", [
      ...Array.from({ length: 6 }, (_, i) => ({ label: `arm ${i + 1}`, color: PALETTE[i] })),
      ...Array.from({ length: 6 }, (_, i) => ({ label: `arm ${i + 1} cmd`, color: PALETTE[i], dash: dashed }))]),
    [...Array.from({ length: 6 }, (_, i) => column(tm, i, RAD2DEG)), ...Array.from({ length: 6 }, (_, i) => column(tc, i, RAD2DEG))]),
    add(timePlot("Rotor power", "W", Array.from({ length: 12 }, (_, j) => ({ label: `rotor ${j + 1}`, color: PALETTE[j], dash: j >= 6 ? dashed : undefined }))),
      Array.from({ length: 12 }, (_, j) => column(rp, j))),
    add(timePlot("Battery", "voltage (V)", [{ label: "voltage (V)" }, { label: "remaining (%)", scale: "r" }], 200, "remaining (%)"),
      [rows(s.battery_voltage_v), rows(s.battery_remaining).map((v) => (v == null ? null : v * 100))]),
    add(timePlot("Efficiency", "η", [{ label: "η_P" }, { label: "η_f" }], 180), [rows(s.eta_p), rows(s.eta_f)]));
  return { el, plots };
}

export function reportMaps(m: AnalysisMaps, r: FlightReport | null): HTMLElement {
  const nearest = nearestGrid(m.directions, GRID_W, GRID_H);
  const pts = r?.hover_points.force_dir_b;
  type Extra = { log?: boolean; clipMax?: number; points?: boolean; range?: [number, number] };
  const map = (title: string, unit: string, values: (number | null)[], extra: Extra = {}) =>
    sphereMap({ title, unit, values, log: extra.log, clipMax: extra.clipMax, range: extra.range,
      points: extra.points ? pts : undefined }, nearest, GRID_W, GRID_H);
  // pairs share one colour scale so they can be compared by eye
  const envRange = finiteRange([...m.force_envelope_n, ...m.force_envelope_physical_n], false);
  const condRange = finiteRange([...m.cond_plain, ...m.cond_handled], true, COND_CLIP);
  return h("div", { class: "maps" },
    map("Hover power", "W", m.hover_power_w, { points: true }),
    map("η_P (power efficiency)", "", m.eta_p, { points: true }),
    map("η_f (force efficiency)", "", m.eta_f, { points: true }),
    map("Force envelope (allocator)", "N", m.force_envelope_n, { range: envRange }),
    map("Force envelope (physical)", "N", m.force_envelope_physical_n, { range: envRange }),
    map("Condition number, plain pseudo-inverse", "", m.cond_plain, { log: true, clipMax: COND_CLIP, range: condRange }),
    map("Condition number, singularity handling", "", m.cond_handled, { log: true, clipMax: COND_CLIP, range: condRange }));
}

export const reportPage: Page = (ctx: AppContext, root: HTMLElement) => {
  const flightId = decodeURIComponent(location.hash.split("/")[2] ?? "");
  const summary = h("div", { "data-testid": "report-metrics" }, message("info", "Loading the report..."));
  const plotsBox = h("div", { "data-testid": "report-plots" });
  const mapsBox = h("div", { "data-testid": "report-maps" }, message("info", "Computing the maps..."));
  let plots: TimePlot[] = [];
  let disposed = false;
  root.append(
    h("p", {}, h("a", { href: "#/flights" }, "← Flights")),
    h("h1", {}, `Flight report`),
    h("section", { class: "card", "aria-label": "Metrics" }, summary),
    h("section", { class: "card", "aria-label": "Time series" }, h("h2", {}, "Over time"), plotsBox),
    h("section", { class: "card", "aria-label": "Maps" }, h("h2", {}, "Efficiency, envelope and conditioning over force directions"),
      h("p", {}, "Each map shows one quantity for hovering with the desired body force pointing in a direction (azimuth, elevation in the body frame). Red dots: where this flight hovered."), mapsBox));

  const reportP = ctx.api.report(flightId);
  mapsCache ??= ctx.api.maps(2000);
  const mapsP = mapsCache;
  mapsP.catch(() => { mapsCache = null; });

  reportP.then((r) => {
    if (disposed) return;
    const mt = r.metrics;
    const kv = (k: string, v: string) => h("div", { class: "metric" }, h("span", { class: "k" }, k), h("span", { class: "v" }, v));
    summary.replaceChildren(h("div", { class: "metrics" },
      kv("flight", r.flight_id), kv("duration", fmtDuration(r.duration_s)), kv("energy", fmtEnergy(mt.energy_j)),
      kv("position error rms / max", `${fmtNum(mt.pos_err_rms_m, 3)} / ${fmtNum(mt.pos_err_max_m, 3)} m`),
      kv(`attitude error rms / max (${mt.attitude_source === "ground_truth" ? "ground truth" : "estimate"})`, `${fmtNum(mt.att_err_rms_deg, 2)} / ${fmtNum(mt.att_err_max_deg, 2)} °`),
      kv("mean η_P / η_f", `${fmtNum(mt.eta_p_mean, 3)} / ${fmtNum(mt.eta_f_mean, 3)}`),
      kv("time near singularity", fmtNum(mt.time_near_singularity_s, 1, "s")),
      kv("link gaps", linkGapsText(r.link_gaps)),
      kv("ended by", r.end_reason ?? "not recorded"),
      h("a", { class: "btn", href: ctx.api.mcapUrl(r.flight_id), download: `${r.flight_id}.mcap` }, "Download MCAP")));
    // start the plots at their final width (two columns), so they draw once, not twice
    setInitialPlotWidth((plotsBox.clientWidth || 1200) / 2 - 12);
    const rp = reportPlots(r);
    plots = rp.plots;
    plotsBox.replaceChildren(rp.el);
  }).catch((e) => { summary.replaceChildren(message("error", errorText(e))); plotsBox.replaceChildren(); });

  Promise.allSettled([reportP, mapsP]).then(([rr, mm]) => {
    if (disposed) return;
    if (mm.status === "rejected") mapsBox.replaceChildren(message("error", errorText(mm.reason)));
    else mapsBox.replaceChildren(reportMaps(mm.value, rr.status === "fulfilled" ? rr.value : null));
    // after the next paint everything above is on screen
    requestAnimationFrame(() => perf.reportDrawn(performance.now()));
  });
  return () => { disposed = true; plots.forEach((p) => p.destroy()); };
};
