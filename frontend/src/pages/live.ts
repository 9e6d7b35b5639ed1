// Live: 3D view, pose and tracking, tilt angles, rotor power, commands, parameters (./params.ts).

import type { AppContext, Page } from "../app";
import { ApiError } from "../api";
import { confirmDialog, h, message, setText } from "../dom";
import { fmtDeg, fmtNum, fmtPower, radToDeg } from "../format";
import { perf } from "../perf";
import { PALETTE, timePlot, type TimePlot } from "../plots";
import { SeriesRing } from "../ringbuffer";
import { FrameThrottle, RateGate } from "../throttle";
import type { VehicleState } from "../types";
import { paramsPanel } from "./params";
import { linkComponentsCard } from "./linkpanel";
import { rejectedLine, staleMark, staleTiles, type LiveTile } from "../stale";
import { notReportedLine } from "../status";
import { messageConsole } from "./console";
import { attitudeIndicator, localMap } from "./instruments";

const WINDOW_S = 30;
const N_ARMS = 6;
const N_ROTORS = 12;
// ring columns: pos xyz, setpoint xyz, pos err, att err, tilt meas x6, tilt cmd x6
const COL = { pos: 0, sp: 3, posErr: 6, attErr: 7, tiltMeas: 8, tiltCmd: 14, n: 20 };

const VIEW3D_KEY = "voliro.view3d";

function view3dWanted(): boolean {
  const q = new URLSearchParams(location.search).get("view3d");
  if (q === "0" || q === "1") return q === "1";
  try { return localStorage.getItem(VIEW3D_KEY) !== "0"; } catch { return true; }
}

/** Grey a value showing its last good reading, with the reason on hover (src/stale.ts). */
function markStale(el: HTMLElement, isStale: boolean): void {
  const m = staleMark(isStale);
  el.classList.toggle("stale", m.stale);
  if (m.title) el.title = m.title;
  else el.removeAttribute("title");
}

function errorText(e: unknown): string {
  return e instanceof ApiError || e instanceof Error ? e.message : String(e);
}

export const livePage: Page = (ctx: AppContext, root: HTMLElement) => {
  const ring = new SeriesRing(Math.ceil(WINDOW_S * ctx.rateHz), COL.n);
  const disposers: (() => void)[] = [];

  // --- 3D view ---
  // The viser view renders WebGL in the page's process; without a GPU (software rendering) it
  // can starve the plots, so it can be hidden (remembered; ?view3d=0 / =1 overrides).
  const viewBox = h("div", { class: "viewer" });
  const viewToggle = h("button", { type: "button", class: "btn", "data-testid": "view3d-toggle" });
  let show3d = view3dWanted();
  function showViewer(): void {
    viewToggle.textContent = show3d ? "Hide 3D view" : "Show 3D view";
    viewToggle.setAttribute("aria-pressed", String(show3d));
    const url = ctx.health?.viser_url;
    if (!show3d) {
      viewBox.replaceChildren(message("info", "3D view hidden. It needs a GPU to render smoothly."));
      return;
    }
    viewBox.replaceChildren(url
      ? h("iframe", { src: url, title: "3D view of the vehicle (viser)", "data-testid": "viser" })
      : message("info", ctx.health ? "The ground station did not report a 3D view URL (viser_url in /api/health)." : "Loading the 3D view..."));
  }
  viewToggle.addEventListener("click", () => {
    show3d = !show3d;
    try { localStorage.setItem(VIEW3D_KEY, show3d ? "1" : "0"); } catch { /* private mode */ }
    showViewer();
  });
  showViewer();
  if (!ctx.health) ctx.api.health().then((hl) => { ctx.health = hl; showViewer(); }).catch((e) => viewBox.replaceChildren(message("error", errorText(e))));

  // --- numbers ---
  const num = (id: string) => h("td", { "data-testid": id }, "—");
  const cells = {
    pos: num("live-position"), sp: num("live-setpoint"), att: num("live-attitude"), vel: num("live-velocity"),
    posErr: num("live-pos-err"), attErr: num("live-att-err"), etaP: num("live-eta-p"), etaF: num("live-eta-f"),
    power: num("live-total-power"), time: num("live-time"), exec: num("live-executor"),
  };
  const row = (label: string, cell: HTMLElement) => h("tr", {}, h("th", { scope: "row" }, label), cell);
  const numbers = h("table", { class: "kv" }, h("tbody", {},
    row("vehicle time", cells.time), row("position (m)", cells.pos), row("setpoint (m)", cells.sp),
    row("velocity (m/s)", cells.vel), row("roll / pitch / yaw", cells.att),
    row("position error", cells.posErr), row("attitude error", cells.attErr),
    row("η_P (power efficiency)", cells.etaP), row("η_f (force efficiency)", cells.etaF),
    row("total power", cells.power), row("trajectory", cells.exec)));
  const cellTiles: [HTMLElement, LiveTile][] = [
    [cells.pos, "position"], [cells.sp, "setpoint"], [cells.vel, "velocity"], [cells.att, "attitude"],
    [cells.posErr, "posErr"], [cells.attErr, "attErr"], [cells.etaP, "etaP"], [cells.etaF, "etaF"], [cells.power, "power"]];
  const notReported = h("p", { class: "note", "data-testid": "live-not-reported" });
  const rejected = h("p", { class: "note rejected", "data-testid": "live-rejected", role: "status", hidden: true });

  // --- plots ---
  const posPlot = timePlot("Position vs setpoint", "m", [
    { label: "x", color: PALETTE[0] }, { label: "y", color: PALETTE[1] }, { label: "z", color: PALETTE[2] },
    { label: "x sp", color: PALETTE[0], dash: [5, 4] }, { label: "y sp", color: PALETTE[1], dash: [5, 4] },
    { label: "z sp", color: PALETTE[2], dash: [5, 4] }], 180);
  const errPlot = timePlot("Tracking error", "pos. (m)", [
    { label: "position error (m)", color: PALETTE[0] }, { label: "attitude error (°)", color: PALETTE[1], scale: "r" }], 180, "att. (°)");
  const tiltPlots: TimePlot[] = Array.from({ length: N_ARMS }, (_, i) => timePlot(`Arm ${i + 1} tilt`, "°", [
    { label: "commanded", color: PALETTE[3], dash: [5, 4] }, { label: "measured", color: PALETTE[0] }], 130));
  disposers.push(() => [posPlot, errPlot, ...tiltPlots].forEach((p) => p.destroy()));

  // --- rotor bars ---
  const bars = Array.from({ length: N_ROTORS }, (_, j) => {
    const fill = h("div", { class: "bar-fill" });
    const value = h("span", { class: "bar-value" }, "—");
    const el = h("div", { class: "bar", role: "meter", "aria-label": `rotor ${j + 1} power`, "aria-valuemin": "0" },
      h("span", { class: "bar-label" }, `rotor ${j + 1}`), h("div", { class: "bar-track" }, fill), value);
    return { el, fill, value };
  });
  let barMaxW = 1; // grows with the largest power seen, so bars stay comparable
  const totalPower = h("p", { class: "big", "data-testid": "live-total-power-big" }, "total —");

  const tiltNums = Array.from({ length: N_ARMS }, (_, i) => h("span", { class: "tilt-num", "data-testid": `tilt-${i + 1}` }, "—"));

  function draw(): void {
    const cols = ring.toColumns();
    const t = cols[0];
    const pick = (start: number, n: number) => cols.slice(1 + start, 1 + start + n);
    posPlot.setData([t, ...pick(COL.pos, 3), ...pick(COL.sp, 3)]);
    errPlot.setData([t, cols[1 + COL.posErr], cols[1 + COL.attErr]]);
    tiltPlots.forEach((p, i) => p.setData([t, cols[1 + COL.tiltCmd + i], cols[1 + COL.tiltMeas + i]]));
    perf.liveFrame();
  }
  const throttle = new FrameThrottle(draw);
  const textGate = new RateGate(100); // numbers at 10 Hz stay readable

  const v3 = (v: number[] | null | undefined, d = 2) => (v ? v.map((x) => fmtNum(x, d)).join(", ") : "n/a");
  function onFrame(s: VehicleState): void {
    const stale = staleTiles(s);
    // a stale value is no new sample: a gap in the plots, not a flat line drawn as measured
    const vals: (number | null)[] = new Array(COL.n).fill(null);
    if (!stale.has("position")) s.position_m?.forEach((v, i) => { vals[COL.pos + i] = v; });
    if (!stale.has("setpoint")) s.setpoint?.position_m?.forEach((v, i) => { vals[COL.sp + i] = v; });
    vals[COL.posErr] = stale.has("posErr") ? null : s.tracking?.pos_err_m ?? null;
    vals[COL.attErr] = stale.has("attErr") ? null : s.tracking?.att_err_deg ?? null;
    for (const a of stale.has("tilts") ? [] : s.arms ?? []) {
      const i = a.index - 1;
      if (i < 0 || i >= N_ARMS) continue;
      vals[COL.tiltMeas + i] = a.tilt_meas_rad == null ? null : radToDeg(a.tilt_meas_rad);
      vals[COL.tiltCmd + i] = a.tilt_cmd_rad == null ? null : radToDeg(a.tilt_cmd_rad);
    }
    ring.push(s.time_s, vals);
    throttle.request();
    if (!textGate.ready()) return;
    setText(cells.time, fmtNum(s.time_s, 2, "s"));
    setText(cells.pos, v3(s.position_m));
    setText(cells.sp, s.setpoint ? v3(s.setpoint.position_m) : "none");
    setText(cells.vel, v3(s.velocity_m_s));
    setText(cells.att, s.euler_deg ? s.euler_deg.map((x) => fmtNum(x, 1, "°")).join(" / ") : "n/a");
    setText(cells.posErr, fmtNum(s.tracking?.pos_err_m, 3, "m"));
    setText(cells.attErr, fmtNum(s.tracking?.att_err_deg, 2, "°"));
    setText(cells.etaP, fmtNum(s.efficiency?.eta_p, 3));
    setText(cells.etaF, fmtNum(s.efficiency?.eta_f, 3));
    setText(cells.power, fmtPower(s.total_power_w));
    const ex = s.executor;
    setText(cells.exec, ex && ex.state !== "idle" ? `${ex.state} ${Math.round(ex.progress * 100)} %` : "none");
    setText(totalPower, `total ${fmtPower(s.total_power_w)}`);
    setText(notReported, notReportedLine(s));
    for (const [cell, tile] of cellTiles) markStale(cell, stale.has(tile));
    markStale(totalPower, stale.has("power"));
    const rejectedText = rejectedLine(s.rejected_messages);
    setText(rejected, rejectedText);
    rejected.hidden = rejectedText === "";
    for (const r of s.rotors ?? []) if (r.power_w != null) barMaxW = Math.max(barMaxW, r.power_w);
    for (const r of s.rotors ?? []) {
      const b = bars[r.index - 1];
      if (!b) continue;
      const w = r.power_w;
      b.fill.style.width = w == null ? "0" : `${Math.max(0, (100 * w) / barMaxW).toFixed(1)}%`;
      b.fill.classList.toggle("missing", w == null);
      setText(b.value, fmtPower(w));
      b.el.setAttribute("aria-valuenow", w == null ? "" : w.toFixed(1));
    }
    for (const b of bars) { markStale(b.el, stale.has("rotors")); b.value.classList.toggle("stale", stale.has("rotors")); }
    tiltNums.forEach((cell, i) => {
      const a = s.arms?.find((x) => x.index === i + 1);
      setText(cell, a ? `${fmtDeg(a.tilt_cmd_rad)} cmd / ${fmtDeg(a.tilt_meas_rad)} meas` : "n/a");
      markStale(cell, stale.has("tilts"));
    });
  }
  disposers.push(ctx.telemetry.onFrame(onFrame));

  // --- instruments: attitude indicator and local map, redrawn at most once per screen frame ---
  const hud = attitudeIndicator();
  const map = localMap();
  let latest: VehicleState | null = null;
  const instrumentThrottle = new FrameThrottle(() => { if (latest) { hud.update(latest); map.update(latest); } });
  disposers.push(ctx.telemetry.onFrame((s) => { latest = s; instrumentThrottle.request(); }));
  if (ctx.telemetry.latest) { onFrame(ctx.telemetry.latest); hud.update(ctx.telemetry.latest); map.update(ctx.telemetry.latest); }

  // --- commands ---
  const cmdMsg = h("div", { class: "cmd-msg", "data-testid": "cmd-msg" });
  const altInput = h("input", { id: "takeoff-alt", type: "number", step: "0.1", min: "0.2", placeholder: "vehicle default", size: 8 });
  const readOnlyNote = h("p", { class: "ro-note" }, "Read-only: without a control token the ground station refuses commands.");
  async function runCommand(name: "arm" | "disarm" | "takeoff" | "land" | "hold", label: string): Promise<void> {
    let alt: number | undefined;
    if (name === "takeoff" && altInput.value.trim() !== "") {
      alt = Number(altInput.value);
      if (!Number.isFinite(alt) || alt <= 0) { cmdMsg.replaceChildren(message("error", "Take-off altitude must be a positive number of metres.")); return; }
    }
    const ok = await confirmDialog(`${label}?`, name === "takeoff" ? `Take off to ${alt ?? "the default"} ${alt ? "m" : "altitude"}.` : `Send ${label.toLowerCase()} to the vehicle.`, label);
    if (!ok) return;
    cmdMsg.replaceChildren(message("info", `${label}: sending...`));
    try {
      const r = await ctx.api.command(name, alt);
      const verdict = r.accepted ? "accepted" : "refused";
      const extra = r.message && r.message.toLowerCase() !== verdict ? ` (${r.message})` : "";
      cmdMsg.replaceChildren(message(r.accepted ? "ok" : "error", `${label}: ${verdict}${extra}.`));
    } catch (e) {
      cmdMsg.replaceChildren(message("error", errorText(e)));
    }
  }
  const cmdButton = (name: Parameters<typeof runCommand>[0], label: string, danger = false) =>
    h("button", { type: "button", class: `btn${danger ? " btn-danger" : ""}`, "data-testid": `cmd-${name}`, "aria-describedby": "ro-note",
      onclick: () => void runCommand(name, label) }, label);
  readOnlyNote.id = "ro-note";
  const commands = h("section", { class: "card", "aria-labelledby": "cmd-h" },
    h("h2", { id: "cmd-h" }, "Commands"), readOnlyNote,
    h("div", { class: "row wrap" }, cmdButton("arm", "Arm"),
      h("span", { class: "group" }, cmdButton("takeoff", "Take off"), h("label", { for: "takeoff-alt" }, "to (m)"), altInput),
      cmdButton("hold", "Hold"), cmdButton("land", "Land"), cmdButton("disarm", "Disarm", true)),
    cmdMsg);

  const paramSection = paramsPanel(ctx).el; // the parameter editor (pages/params.ts)

  const linkCard = linkComponentsCard(ctx);
  disposers.push(linkCard.dispose);
  const messages = messageConsole(ctx);
  disposers.push(messages.dispose);
  root.append(
    h("h1", { class: "sr-only" }, "Live"),
    messages.banner,
    h("div", { class: "live-grid" },
      h("div", { class: "live-left" },
        h("section", { class: "card viewer-card", "aria-label": "3D view", "data-testid": "viewer-card" }, viewBox, h("div", { class: "row" }, viewToggle)),
        h("div", { class: "instruments" }, hud.el, map.el)),
      h("div", {}, h("section", { class: "card", "aria-labelledby": "pose-h" }, h("h2", { id: "pose-h" }, "Pose and tracking"), numbers, notReported, rejected),
        commands),
      messages.el,
      h("section", { class: "card wide", "aria-label": "Position and tracking plots" }, h("div", { class: "two" }, posPlot.el, errPlot.el)),
      h("section", { class: "card", "aria-labelledby": "rotor-h" }, h("h2", { id: "rotor-h" }, "Rotor power"), totalPower,
        h("div", { class: "bars" }, ...bars.map((b) => b.el))),
      h("section", { class: "card", "aria-labelledby": "tilt-h" }, h("h2", { id: "tilt-h" }, "Tilt angles (commanded vs measured)"),
        h("ul", { class: "tilt-list" }, ...tiltNums.map((n, i) => h("li", {}, `arm ${i + 1}: `, n)))),
      h("section", { class: "card wide", "aria-label": "Tilt angle plots" }, h("div", { class: "tilts" }, ...tiltPlots.map((p) => p.el))),
      paramSection,
      linkCard.el));
  return () => disposers.forEach((d) => d());
};
