// Flight report: setpoint vs actual, tilt, rotor power, battery, efficiency over time; the
// efficiency map with this flight's hover points; force envelope and condition-number maps.

import type { AppContext, Page } from "../app";
import { h, message } from "../dom";
import { lttbIndices, pick } from "../downsample";
import { fmtDuration, fmtEnergy, fmtNum } from "../format";
import { perf } from "../perf";
import { column, nearestGrid, PALETTE, pathPlot, setInitialPlotWidth, sphereMap, timePlot, type TimePlot } from "../plots";
import type { AnalysisMaps, FlightReport, FlightReview } from "../types";
import { linkGapsText } from "../recording";
import { eventMarks, explain, modeBands, plotSlug, quantileRange } from "../review";
import { eventsTable, messagesTable, modeLegend, paramsTable, path3d, shadingPlugin } from "../reviewplots";
import { hrefOf, parseHash } from "../router";

const errorText = (e: unknown) => (e instanceof Error ? e.message : String(e));
const MAX_POINTS = 1500; // more than a laptop plot has pixels
const GRID_W = 120;
const GRID_H = 60;
const RAD2DEG = 180 / Math.PI;

/** Condition numbers are unbounded at singularities; colour them up to this (log scale). */
const COND_CLIP = 1e3;

let mapsCache: Promise<AnalysisMaps> | null = null;

/** A shareable link to one plot (#/flights/<id>/<plot>): copies itself into the address bar
 * without reloading the page, and survives a reload (the page scrolls to the plot). */
export function anchorPlot(fig: HTMLElement, flightId: string, title: string, explanation = ""): HTMLElement {
  const slug = plotSlug(title);
  fig.id = `plot-${slug}`;
  fig.dataset.plot = slug;
  if (explanation) fig.title = explanation;
  const href = hrefOf({ page: "report", flightId, plot: slug });
  const link = h("a", { class: "plot-link", href, "aria-label": `Link to the ${title} plot`, title: "Link to this plot" }, "#");
  link.addEventListener("click", (e) => {
    e.preventDefault();
    history.replaceState(null, "", href);
    fig.scrollIntoView({ block: "start" });
  });
  fig.prepend(link);
  return fig;
}

/** The uPlot plugins of every time plot: the review's mode bands and event lines. */
function shading(review: FlightReview | null) {
  return review ? { plugins: [shadingPlugin(modeBands(review.modes), eventMarks(review.events))] } : {};
}

export function reportPlots(r: FlightReport, review: FlightReview | null = null): { el: HTMLElement; plots: TimePlot[] } {
  const s = r.series;
  // one index set for all plots, chosen on the position error (where the interesting things are)
  const idx = lttbIndices(s.t_s, s.pos_err_m.length ? s.pos_err_m : s.t_s, MAX_POINTS);
  const t = pick(s.t_s, idx);
  const rows = <T,>(a: T[]) => pick(a, idx);
  const plots: TimePlot[] = [];
  const add = (p: TimePlot, cols: (number | null)[][], key = "") => {
    plots.push(p); p.setData([t, ...cols]);
    if (review) p.el.dataset.modeBands = String(modeBands(review.modes).length);
    return anchorPlot(p.el, r.flight_id, p.plot.root.querySelector(".u-title")?.textContent ?? "plot", explain(key, r));
  };
  const x = shading(review);
  const pos = rows(s.position_m), spPos = rows(s.setpoint_position_m);
  const eul = rows(s.euler_deg), spEul = rows(s.setpoint_euler_deg);
  const tm = rows(s.tilt_meas_rad), tc = rows(s.tilt_cmd_rad), rp = rows(s.rotor_power_w);
  const dashed = [5, 4];
  const xyz = ["x", "y", "z"], rpy = ["roll", "pitch", "yaw"];
  const el = h("div", { class: "report-plots" },
    add(timePlot("Position: actual vs setpoint", "m", [...xyz.map((n, i) => ({ label: n, color: PALETTE[i] })),
      ...xyz.map((n, i) => ({ label: `${n} setpoint`, color: PALETTE[i], dash: dashed }))], 200, undefined, x),
    [0, 1, 2].map((c) => column(pos, c)).concat([0, 1, 2].map((c) => column(spPos, c)))),
    add(timePlot("Attitude: actual vs setpoint", "°", [...rpy.map((n, i) => ({ label: n, color: PALETTE[i] })),
      ...rpy.map((n, i) => ({ label: `${n} setpoint`, color: PALETTE[i], dash: dashed }))], 200, undefined, x),
    [0, 1, 2].map((c) => column(eul, c)).concat([0, 1, 2].map((c) => column(spEul, c)))),
    add(timePlot("Tracking error", "pos. error (m)", [{ label: "position (m)" }, { label: "attitude (°)", scale: "r" }], 200, "att. error (°)", x),
      [rows(s.pos_err_m), rows(s.att_err_deg)], "pos_err"),
    add(timePlot("Tilt angles: measured (solid) vs commanded (dashed)", "°", [
      ...Array.from({ length: 6 }, (_, i) => ({ label: `arm ${i + 1}`, color: PALETTE[i] })),
      ...Array.from({ length: 6 }, (_, i) => ({ label: `arm ${i + 1} cmd`, color: PALETTE[i], dash: dashed }))], 200, undefined, x),
    [...Array.from({ length: 6 }, (_, i) => column(tm, i, RAD2DEG)), ...Array.from({ length: 6 }, (_, i) => column(tc, i, RAD2DEG))]),
    add(timePlot("Rotor power", "W", Array.from({ length: 12 }, (_, j) => ({ label: `rotor ${j + 1}`, color: PALETTE[j], dash: j >= 6 ? dashed : undefined })), 200, undefined, x),
      Array.from({ length: 12 }, (_, j) => column(rp, j))),
    add(timePlot("Battery", "voltage (V)", [{ label: "voltage (V)" }, { label: "remaining (%)", scale: "r" }], 200, "remaining (%)", x),
      [rows(s.battery_voltage_v), rows(s.battery_remaining).map((v) => (v == null ? null : v * 100))], "energy_j"),
    add(timePlot("Efficiency", "η", [{ label: "η_P" }, { label: "η_f" }], 180, undefined, x), [rows(s.eta_p), rows(s.eta_f)], "eta_p"));
  return { el, plots };
}

/** Vibration, rate spectrum, XY and 3D path of the review; each plot with its anchor. */
export function reviewPlots(review: FlightReview, r: FlightReport | null): { el: HTMLElement; plots: TimePlot[] } {
  const plots: TimePlot[] = [];
  const id = review.flight_id;
  const figs: HTMLElement[] = [];
  const vib = review.vibration;
  if (vib.t_s.length) {
    const p = timePlot("Vibration", vib.unit, ["x", "y", "z"].map((n, i) => ({ label: n, color: PALETTE[i] })), 200, undefined, shading(review));
    p.setData([vib.t_s, ...[0, 1, 2].map((c) => column(vib.values, c))]);
    p.el.dataset.modeBands = String(modeBands(review.modes).length);
    plots.push(p);
    figs.push(anchorPlot(p.el, id, "Vibration", `${explain("vibration", r)} Source: ${vib.source}.`));
  } else figs.push(h("p", {}, `Vibration: not available, because ${review.unavailable.vibration ?? "no acceleration was logged"}.`));
  const fft = review.rates_fft;
  if (fft.freq_hz.length) {
    const mean = fft.mean_above_hz;
    const labels = ["x", "y", "z"].map((n, i) => (mean ? `${n} (mean above ${fft.mean_start_hz} Hz: ${(mean[i] * 1000).toFixed(3)} mrad/s)` : n));
    const title = "Angular rate FFT";
    // in mrad/s: the amplitudes are a few thousandths of a rad/s, which the axis would round away
    const p = timePlot(title, "amplitude (mrad/s)", labels.map((label, i) => ({ label, color: PALETTE[i] })), 220, undefined, { xLabel: "frequency (Hz)" });
    p.setData([fft.freq_hz, ...fft.amplitude_rad_s.map((a) => a.map((v) => v * 1000))]);
    plots.push(p);
    figs.push(anchorPlot(p.el, id, title, `${explain("rates_fft", r)} Source: ${fft.source}, sampled at ${fft.sample_rate_hz.toFixed(1)} Hz.`));
  } else figs.push(h("p", {}, `Angular rate FFT: not available, because ${review.unavailable.rates_fft ?? "no body rates were logged"}.`));
  const pathBox = h("div", { class: "paths" });
  if (review.path.position_m.length) {
    pathBox.append(
      anchorPlot(h("figure", { class: "plot", "aria-label": "XY path plot" }, pathPlot(review.path.position_m, 520, 260),
        h("figcaption", {}, "XY path (top view, x east / y north) and side view; start green, end red.")), id, "XY path"),
      anchorPlot(h("figure", { class: "plot", "aria-label": "3D path plot" }, path3d(review.path),
        h("figcaption", {}, "3D path with the vehicle's body axes along it (x red, y green, z blue); drag to turn.")), id, "3D path"));
  } else pathBox.append(h("p", {}, `Path: not available, because ${review.unavailable.path ?? "no pose was recorded"}.`));
  return { el: h("div", {}, h("div", { class: "report-plots" }, ...figs), pathBox), plots };
}

export function reportMaps(m: AnalysisMaps, r: FlightReport | null): HTMLElement {
  const nearest = nearestGrid(m.directions, GRID_W, GRID_H);
  const pts = r?.hover_points.force_dir_b;
  type Extra = { log?: boolean; clipMax?: number; points?: boolean; range?: [number, number] };
  const key = (title: string) => (title.startsWith("Hover") ? "hover_power" : title.startsWith("η_P") ? "eta_p"
    : title.startsWith("η_f") ? "eta_f" : title.startsWith("Force") ? "force_envelope" : "condition_number");
  const map = (title: string, unit: string, values: (number | null)[], extra: Extra = {}) => {
    const fig = sphereMap({ title, unit, values, log: extra.log, clipMax: extra.clipMax, range: extra.range,
      points: extra.points ? pts : undefined }, nearest, GRID_W, GRID_H);
    fig.title = explain(key(title), r);
    return fig;
  };
  // pairs share one colour scale so they can be compared by eye;
  // colour ranges from the 2nd to the 98th percentile: a few extreme directions (a singular
  // one) would otherwise take the whole scale and leave the rest of the map one colour
  const envRange = quantileRange([...m.force_envelope_n, ...m.force_envelope_physical_n]);
  const condRange = quantileRange([...m.cond_plain, ...m.cond_handled].map((v) => (v < 0 ? COND_CLIP : Math.min(v, COND_CLIP))), 0.02, 0.98, true);
  return h("div", { class: "maps" },
    map("Hover power", "W", m.hover_power_w, { points: true, range: quantileRange(m.hover_power_w) }),
    map("η_P (power efficiency)", "", m.eta_p, { points: true, range: quantileRange(m.eta_p) }),
    map("η_f (force efficiency)", "", m.eta_f, { points: true, range: quantileRange(m.eta_f) }),
    map("Force envelope (allocator)", "N", m.force_envelope_n, { range: envRange }),
    map("Force envelope (physical)", "N", m.force_envelope_physical_n, { range: envRange }),
    map("Condition number, plain pseudo-inverse", "", m.cond_plain, { log: true, clipMax: COND_CLIP, range: condRange }),
    map("Condition number, singularity handling", "", m.cond_handled, { log: true, clipMax: COND_CLIP, range: condRange }));
}

export const reportPage: Page = (ctx: AppContext, root: HTMLElement) => {
  const route = parseHash(location.hash);
  const flightId = route.page === "report" ? route.flightId : "";
  const summary = h("div", { "data-testid": "report-metrics" }, message("info", "Loading the report..."));
  const plotsBox = h("div", { "data-testid": "report-plots" });
  const mapsBox = h("div", { "data-testid": "report-maps" }, message("info", "Computing the maps..."));
  const modesBox = h("div", { "data-testid": "review-modes" }, message("info", "Loading the flight review..."));
  const logBox = h("div", { "data-testid": "review-messages" });
  const paramsBox = h("div", { "data-testid": "review-params" });
  const reviewBox = h("div", { "data-testid": "review-plots" });
  let plots: TimePlot[] = [];
  let disposed = false;
  const card = (label: string, title: string, ...kids: (HTMLElement | string)[]) =>
    h("section", { class: "card", "aria-label": label }, h("h2", {}, title), ...kids);
  root.append(
    h("p", {}, h("a", { href: "#/flights" }, "← Flights")),
    h("h1", {}, `Flight report`),
    h("section", { class: "card", "aria-label": "Metrics" }, summary),
    card("Flight modes and events", "Flight modes and events", modesBox),
    card("Time series", "Over time", plotsBox),
    card("Path, vibration and rate spectrum", "Path, vibration and rate spectrum", reviewBox),
    card("Message log", "Message log", logBox),
    card("Changed parameters", "Changed parameters", paramsBox),
    card("Maps", "Efficiency, envelope and conditioning over force directions",
      h("p", {}, "Each map shows one quantity for hovering with the desired body force pointing in a direction (azimuth, elevation in the body frame). Colour scales run from the 2nd to the 98th percentile of the map (the labelled ticks), so its structure shows. Red dots: where this flight hovered."), mapsBox));

  // a progress bar while the ground station computes the report (cached afterwards)
  const progressBar = h("progress", { max: "1", value: "0", "aria-label": "Report computation progress", "data-testid": "report-progress" });
  summary.append(progressBar);
  const reportP = ctx.api.reportWithProgress(flightId, (f) => { progressBar.value = f; });
  const reviewP = ctx.api.review(flightId);
  mapsCache ??= ctx.api.maps(2000);
  const mapsP = mapsCache;
  mapsP.catch(() => { mapsCache = null; });

  reportP.then((r) => {
    if (disposed) return;
    const mt = r.metrics;
    const kv = (k: string, v: string, key = "") => h("div", { class: "metric", title: explain(key, r) }, h("span", { class: "k" }, k), h("span", { class: "v" }, v));
    summary.replaceChildren(h("div", { class: "metrics" },
      kv("flight", r.flight_id), kv("duration", fmtDuration(r.duration_s)), kv("energy", fmtEnergy(mt.energy_j), "energy_j"),
      kv("position error rms / max", `${fmtNum(mt.pos_err_rms_m, 3)} / ${fmtNum(mt.pos_err_max_m, 3)} m`, "pos_err"),
      kv(`attitude error rms / max (${mt.attitude_source === "ground_truth" ? "ground truth" : "estimate"})`, `${fmtNum(mt.att_err_rms_deg, 2)} / ${fmtNum(mt.att_err_max_deg, 2)} °`, "att_err"),
      kv("mean η_P / η_f", `${fmtNum(mt.eta_p_mean, 3)} / ${fmtNum(mt.eta_f_mean, 3)}`, "eta_p"),
      kv("time near singularity", fmtNum(mt.time_near_singularity_s, 1, "s"), "time_near_singularity_s"),
      kv("link gaps", linkGapsText(r.link_gaps), "link_gaps"),
      kv("ended by", r.end_reason ?? "not recorded"),
      h("a", { class: "btn", href: ctx.api.mcapUrl(r.flight_id), download: `${r.flight_id}.mcap` }, "Download MCAP")));
  }).catch((e) => { summary.replaceChildren(message("error", errorText(e))); plotsBox.replaceChildren(); });

  // the time plots wait for the review too: they are drawn once, with their mode shading
  const drawn = Promise.allSettled([reportP, reviewP]).then(([rr, vv]) => {
    if (disposed) return;
    const r = rr.status === "fulfilled" ? rr.value : null;
    const review = vv.status === "fulfilled" ? vv.value : null;
    // start the plots at their final width (two columns), so they draw once, not twice
    setInitialPlotWidth((plotsBox.clientWidth || 1200) / 2 - 12);
    if (r) {
      const rp = reportPlots(r, review);
      plots = rp.plots;
      plotsBox.replaceChildren(rp.el);
    }
    if (!review) {
      const why = vv.status === "rejected" ? errorText(vv.reason) : "";
      modesBox.replaceChildren(message("error", why));
      return;
    }
    modesBox.replaceChildren(modeLegend(review), eventsTable(review));
    logBox.replaceChildren(messagesTable(review));
    paramsBox.replaceChildren(paramsTable(review));
    const vp = reviewPlots(review, r);
    plots.push(...vp.plots);
    reviewBox.replaceChildren(vp.el);
  });

  Promise.allSettled([reportP, mapsP, drawn]).then(([rr, mm]) => {
    if (disposed) return;
    if (mm.status === "rejected") mapsBox.replaceChildren(message("error", errorText(mm.reason)));
    else mapsBox.replaceChildren(anchorPlot(reportMaps(mm.value, rr.status === "fulfilled" ? rr.value : null), flightId, "Maps"));
    // after the next paint everything above is on screen; then go to the plot the URL names
    requestAnimationFrame(() => {
      perf.reportDrawn(performance.now());
      if (route.page === "report" && route.plot) document.getElementById(`plot-${route.plot}`)?.scrollIntoView({ block: "start" });
    });
  });
  return () => { disposed = true; plots.forEach((p) => p.destroy()); };
};
