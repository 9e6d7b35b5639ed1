// Live page instruments drawn from the telemetry frames: the attitude indicator (HUD) with the
// attitude setpoint, and the local map of a GPS flight (metres east/north of home). SVG with an
// accessible name, and the numbers as text beside each picture. Maths: ../attitude, ../localmap.
// Colours are CSS variables (style.css, "HUD and local map") so a theme can restyle them.

import { h, setText } from "../dom";
import { fmtNum } from "../format";
import { headingDiff, headingLabel, headingTicks, horizonTransform, hudAngles, hudAnglesOfQuat, type HudAngles } from "../attitude";
import { fmtMetres, mapView, niceLength, toPx, Track, type EN } from "../localmap";
import type { VehicleState } from "../types";

const SVG_NS = "http://www.w3.org/2000/svg";
const R = 90; // instrument radius, SVG units
const PX_PER_DEG = 1.5; // pitch ladder: 60° from the centre to the rim
const TAPE_HALF_DEG = 60; // heading tape: ±60° shown
const TAPE_PX_PER_DEG = R / TAPE_HALF_DEG;

function s<K extends keyof SVGElementTagNameMap>(tag: K, attrs: Record<string, string | number> = {}, ...children: (SVGElement | string)[]): SVGElementTagNameMap[K] {
  const el = document.createElementNS(SVG_NS, tag);
  for (const [k, v] of Object.entries(attrs)) el.setAttribute(k, String(v));
  for (const c of children) el.append(c);
  return el;
}

const deg = (v: number | null | undefined, d = 1) => fmtNum(v, d, "°");

export interface Instrument { el: HTMLElement; update(s: VehicleState): void }

// ------------------------------------------------------------------ attitude indicator
function pitchLadder(): SVGGElement {
  const g = s("g", { class: "hud-ladder" });
  for (let p = -90; p <= 90; p += 10) {
    if (p === 0) continue;
    const y = -p * PX_PER_DEG;
    const w = p % 30 === 0 ? 30 : 16;
    g.append(s("line", { x1: -w, y1: y, x2: w, y2: y }));
    if (p % 30 === 0) g.append(s("text", { x: w + 4, y: y + 4 }, String(p)));
  }
  return g;
}

export function attitudeIndicator(): Instrument {
  const horizon = s("g", { class: "hud-world" },
    s("rect", { class: "hud-sky", x: -400, y: -400, width: 800, height: 400 }),
    s("rect", { class: "hud-ground", x: -400, y: 0, width: 800, height: 400 }),
    s("line", { class: "hud-horizon", x1: -400, y1: 0, x2: 400, y2: 0 }),
    pitchLadder());
  // the horizon as it would be at the setpoint attitude (drawn in the vehicle's frame)
  const spHorizon = s("g", { class: "hud-sp", visibility: "hidden" },
    s("line", { x1: -R, y1: 0, x2: R, y2: 0 }));
  const aircraft = s("g", { class: "hud-aircraft" },
    s("path", { d: "M -50 0 H -18 L -9 9 L 0 0 L 9 9 L 18 0 H 50" }), s("circle", { cx: 0, cy: 0, r: 2 }));
  const rollPointer = s("path", { class: "hud-roll-pointer", d: `M 0 ${-R + 2} l -6 10 h 12 z` });
  const rollScale = s("g", { class: "hud-roll-scale" }, ...[-60, -45, -30, -20, -10, 0, 10, 20, 30, 45, 60].map((a) =>
    s("line", { x1: 0, y1: -R, x2: 0, y2: -R + (a % 30 === 0 ? 10 : 6), transform: `rotate(${a})` })));
  const tape = s("g", { class: "hud-tape-ticks" });
  const spBug = s("path", { class: "hud-sp-bug", d: "M -6 -112 h 12 l -6 8 z", visibility: "hidden" });
  const svg = s("svg", { viewBox: "-100 -132 200 228", class: "hud", role: "img", "aria-label": "Attitude indicator: no attitude yet", "data-testid": "hud" },
    s("defs", {}, s("clipPath", { id: "hud-clip" }, s("circle", { cx: 0, cy: 0, r: R })),
      s("clipPath", { id: "hud-tape-clip" }, s("rect", { x: -R, y: -132, width: 2 * R, height: 30 }))),
    s("g", { "clip-path": "url(#hud-clip)" }, s("circle", { class: "hud-none", cx: 0, cy: 0, r: R }), horizon, spHorizon),
    s("circle", { class: "hud-rim", cx: 0, cy: 0, r: R }), rollScale, rollPointer, aircraft,
    s("rect", { class: "hud-tape", x: -R, y: -132, width: 2 * R, height: 30 }),
    s("g", { "clip-path": "url(#hud-tape-clip)" }, tape, spBug),
    s("path", { class: "hud-tape-index", d: "M 0 -102 l -5 -7 h 10 z" }));

  const cell = (id: string) => h("td", { "data-testid": id }, "—");
  const c = { roll: cell("hud-roll"), pitch: cell("hud-pitch"), heading: cell("hud-heading"),
    spRoll: cell("hud-sp-roll"), spPitch: cell("hud-sp-pitch"), spHeading: cell("hud-sp-heading") };
  const numbers = h("table", { class: "kv hud-numbers" },
    h("thead", {}, h("tr", {}, h("th", {}, ""), h("th", { scope: "col" }, "roll"), h("th", { scope: "col" }, "pitch"), h("th", { scope: "col" }, "heading"))),
    h("tbody", {},
      h("tr", {}, h("th", { scope: "row" }, "vehicle"), c.roll, c.pitch, c.heading),
      h("tr", {}, h("th", { scope: "row" }, h("span", { class: "hud-key-sp" }), "setpoint"), c.spRoll, c.spPitch, c.spHeading)));
  const note = h("p", { class: "note" }, "Roll right wing down +, pitch nose up +, heading clockwise from north (the numbers above the plots are ENU angles). Dashed line and ▾ bug: the attitude setpoint.");
  const el = h("section", { class: "card instrument-card", "aria-labelledby": "hud-h" },
    h("h2", { id: "hud-h" }, "Attitude"), h("div", { class: "hud-wrap" }, svg), numbers, note);

  let lastTape = NaN;
  function drawTape(heading: number): void {
    const key = Math.round(heading * 2) / 2;
    if (key === lastTape) return;
    lastTape = key;
    tape.replaceChildren(...headingTicks(heading, TAPE_HALF_DEG + 10, 10, TAPE_PX_PER_DEG).flatMap((t) => {
      const major = Math.round(t.deg) % 30 === 0;
      const out: SVGElement[] = [s("line", { x1: t.x, y1: -106, x2: t.x, y2: major ? -114 : -110 })];
      if (major) out.push(s("text", { x: t.x, y: -118, "text-anchor": "middle" }, headingLabel(t.deg)));
      return out;
    }));
  }

  function update(st: VehicleState): void {
    const a: HudAngles | null = st.euler_deg ? hudAngles(st.euler_deg) : null;
    const sp: HudAngles | null = st.setpoint?.quat_wxyz ? hudAnglesOfQuat(st.setpoint.quat_wxyz) : null;
    const stale = (st.stale ?? []).includes("euler_deg");
    svg.classList.toggle("stale", stale);
    if (!a) {
      horizon.setAttribute("visibility", "hidden");
      spHorizon.setAttribute("visibility", "hidden");
      svg.setAttribute("aria-label", "Attitude indicator: the vehicle reports no attitude");
    } else {
      horizon.setAttribute("visibility", "visible");
      horizon.setAttribute("transform", horizonTransform(a, PX_PER_DEG));
      rollPointer.setAttribute("transform", `rotate(${(-a.rollDeg).toFixed(2)})`);
      drawTape(a.headingDeg);
      let label = `Attitude indicator: roll ${deg(a.rollDeg)}, pitch ${deg(a.pitchDeg)}, heading ${deg(a.headingDeg)}`;
      if (sp) {
        // where the horizon would be at the setpoint attitude: on the real one when tracked
        spHorizon.setAttribute("transform", horizonTransform(sp, PX_PER_DEG));
        spHorizon.setAttribute("visibility", "visible");
        const dx = Math.max(-R + 6, Math.min(R - 6, headingDiff(a.headingDeg, sp.headingDeg) * TAPE_PX_PER_DEG));
        spBug.setAttribute("transform", `translate(${dx.toFixed(2)} 0)`);
        spBug.setAttribute("visibility", "visible");
        label += `; setpoint roll ${deg(sp.rollDeg)}, pitch ${deg(sp.pitchDeg)}, heading ${deg(sp.headingDeg)}`;
      } else {
        spHorizon.setAttribute("visibility", "hidden");
        spBug.setAttribute("visibility", "hidden");
      }
      svg.setAttribute("aria-label", label + (stale ? " (stale)" : ""));
    }
    setText(c.roll, a ? deg(a.rollDeg) : "n/a");
    setText(c.pitch, a ? deg(a.pitchDeg) : "n/a");
    setText(c.heading, a ? deg(a.headingDeg) : "n/a");
    setText(c.spRoll, sp ? deg(sp.rollDeg) : "none");
    setText(c.spPitch, sp ? deg(sp.pitchDeg) : "none");
    setText(c.spHeading, sp ? deg(sp.headingDeg) : "none");
  }
  return { el, update };
}

// ------------------------------------------------------------------ local map
const MAP_PX = 240;

export function localMap(): Instrument {
  const track = new Track();
  const trackLine = s("polyline", { class: "map-track", points: "" });
  const home = s("g", { class: "map-home" }, s("path", { d: "M -6 4 L 0 -6 L 6 4 Z" }));
  const vehicle = s("g", { class: "map-vehicle" }, s("circle", { r: 5 }), s("path", { class: "map-heading", d: "M 0 -5 L 0 -14" }));
  const scaleBar = s("line", { class: "map-scale", x1: 10, y1: MAP_PX - 12, x2: 60, y2: MAP_PX - 12 });
  const scaleText = s("text", { class: "map-label", x: 10, y: MAP_PX - 17 }, "");
  const north = s("g", { class: "map-north", transform: `translate(${MAP_PX - 18} 26)` },
    s("path", { d: "M 0 -14 L 6 4 L 0 0 L -6 4 Z" }), s("text", { x: 0, y: 16, "text-anchor": "middle" }, "N"));
  const svg = s("svg", { viewBox: `0 0 ${MAP_PX} ${MAP_PX}`, class: "localmap", role: "img", "aria-label": "Local map", "data-testid": "map" },
    s("rect", { class: "map-bg", x: 0, y: 0, width: MAP_PX, height: MAP_PX }), trackLine, home, vehicle, scaleBar, scaleText, north);
  const pos = h("td", { "data-testid": "map-position" }, "—");
  const dist = h("td", { "data-testid": "map-distance" }, "—");
  const gps = h("td", { "data-testid": "map-global" }, "—");
  const numbers = h("table", { class: "kv" }, h("tbody", {},
    h("tr", {}, h("th", { scope: "row" }, "from home (east, north)"), pos),
    h("tr", {}, h("th", { scope: "row" }, "distance from home"), dist),
    h("tr", {}, h("th", { scope: "row" }, "latitude, longitude, altitude"), gps)));
  const none = h("p", { class: "note", "data-testid": "map-none" },
    "No map: the vehicle reports no global position (GLOBAL_POSITION_INT), as indoors or without GPS; the 3D view shows its local position.");
  const body = h("div", { class: "map-body", hidden: true }, h("div", { class: "map-wrap" }, svg), numbers,
    h("p", { class: "note" }, "Home ▲, the vehicle ● with its heading, its track since this page opened; north up. No map tiles (offline)."));
  const el = h("section", { class: "card instrument-card", "aria-labelledby": "map-h" }, h("h2", { id: "map-h" }, "Local map (GPS)"), none, body);

  function update(st: VehicleState): void {
    const gp = st.global_position;
    const here: EN | null = gp && gp.east_m != null && gp.north_m != null ? { e: gp.east_m, n: gp.north_m } : null;
    if (!gp) {
      none.hidden = false; body.hidden = true;
      setText(none, "No map: the vehicle reports no global position (GLOBAL_POSITION_INT), as indoors or without GPS; the 3D view shows its local position.");
      return;
    }
    if (!here) {
      none.hidden = false; body.hidden = true;
      setText(none, "No map yet: the vehicle reports a global position but no home (HOME_POSITION).");
      return;
    }
    none.hidden = true; body.hidden = false;
    const stale = (st.stale ?? []).includes("global_position"); // last good position shown
    svg.classList.toggle("stale", stale);
    track.push(here);
    const view = mapView([...track.points, here]);
    trackLine.setAttribute("points", track.points.map((p) => { const q = toPx(p, view, MAP_PX); return `${q.x.toFixed(1)},${q.y.toFixed(1)}`; }).join(" "));
    const hp = toPx({ e: 0, n: 0 }, view, MAP_PX);
    home.setAttribute("transform", `translate(${hp.x.toFixed(1)} ${hp.y.toFixed(1)})`);
    const vp = toPx(here, view, MAP_PX);
    const heading = st.euler_deg ? hudAngles(st.euler_deg).headingDeg : null;
    vehicle.setAttribute("transform", `translate(${vp.x.toFixed(1)} ${vp.y.toFixed(1)})${heading == null ? "" : ` rotate(${heading.toFixed(1)})`}`);
    const pxPerM = MAP_PX / (2 * view.halfSpanM);
    const bar = niceLength((MAP_PX * 0.4) / pxPerM);
    scaleBar.setAttribute("x2", (10 + bar * pxPerM).toFixed(1));
    setText(scaleText, fmtMetres(bar));
    const d = Math.hypot(here.e, here.n);
    setText(pos, `${fmtNum(here.e, 1)} m E, ${fmtNum(here.n, 1)} m N`);
    setText(dist, fmtNum(d, 1, "m"));
    setText(gps, `${gp.lat_deg.toFixed(7)}°, ${gp.lon_deg.toFixed(7)}°, ${fmtNum(gp.alt_amsl_m, 1, "m AMSL")}`);
    svg.setAttribute("aria-label", `Local map: vehicle ${fmtNum(here.e, 1)} m east, ${fmtNum(here.n, 1)} m north of home, ${fmtNum(d, 1)} m away; scale bar ${fmtMetres(bar)}${stale ? " (stale)" : ""}`);
  }
  return { el, update };
}
