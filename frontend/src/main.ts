// App shell: header (navigation, vehicle status, token), lost-link banner, routed page.

import "./style.css";
import "./theme.css";
import "./responsive.css";
import { ApiClient } from "./api";
import { AppContext, type Page } from "./app";
import { clear, h, setText } from "./dom";
import { fmtNum, fmtPercent } from "./format";
import { parseHash, type Route } from "./router";
import { linkVerdict } from "./telemetry";
import { livePage } from "./pages/live";
import { trajectoriesPage } from "./pages/trajectories";
import { flightsPage } from "./pages/flights";
import { reportPage } from "./pages/report";
import { campaignsPage } from "./pages/campaigns";
import { perf } from "./perf";
import { recordingPill } from "./recording";
import { clockWarning, flightTimeText, headerStale } from "./status";
import { initTheme, themeControl } from "./theme";

initTheme(); // before anything is drawn: plots take the theme's ink

const params = new URLSearchParams(location.search);
const rateHz = Math.min(100, Math.max(1, Number(params.get("rate_hz") ?? 20) || 20));
const ctx = new AppContext(new ApiClient(), rateHz);

// --- header ---------------------------------------------------------------------------------
const navLinks = {
  live: h("a", { href: "#/live" }, "Live"),
  trajectories: h("a", { href: "#/trajectories" }, "Trajectories"),
  flights: h("a", { href: "#/flights" }, "Flights"),
  campaigns: h("a", { href: "#/campaigns" }, "Campaigns"),
};
const st = {
  link: h("span", { class: "pill", "data-testid": "hdr-link" }, "link: ..."),
  mode: h("span", { class: "pill", "data-testid": "hdr-mode" }, "mode: ..."),
  armed: h("span", { class: "pill", "data-testid": "hdr-armed" }, "disarmed"),
  battery: h("span", { class: "pill", "data-testid": "hdr-battery" }, "battery: ..."),
  flight: h("span", { class: "pill", "data-testid": "hdr-flight-time" }, "flight time: ..."),
  rec: h("span", { class: "pill rec", "data-testid": "hdr-recording", hidden: true }, "● REC"),
};

const tokenInput = h("input", { id: "token", type: "password", autocomplete: "off", placeholder: "control token", size: 14 });
const tokenMsg = h("span", { class: "token-msg", role: "status", "data-testid": "token-status" });
const tokenSave = h("button", { type: "submit", class: "btn" }, "Use token");
const tokenClear = h("button", { type: "button", class: "btn" }, "Forget");

async function saveToken(): Promise<void> {
  const token = tokenInput.value.trim();
  if (!token) { setText(tokenMsg, "Enter a token first."); return; }
  try {
    const valid = await ctx.api.checkToken(token);
    if (!valid) { setText(tokenMsg, "Token rejected: it does not match the ground station's."); tokenMsg.className = "token-msg bad"; return; }
    ctx.setToken(token);
    tokenInput.value = "";
  } catch (e) {
    setText(tokenMsg, e instanceof Error ? e.message : String(e));
    tokenMsg.className = "token-msg bad";
  }
}
tokenClear.addEventListener("click", () => ctx.setToken(null));

function showTokenState(has: boolean): void {
  tokenMsg.className = has ? "token-msg ok" : "token-msg bad";
  setText(tokenMsg, has ? "Control enabled" : "Read-only: no control token");
  tokenClear.hidden = !has;
  document.body.classList.toggle("read-only", !has);
}

const banner = h("div", { class: "banner", role: "alert", "data-testid": "link-banner", hidden: true });
const clockBanner = h("p", { class: "clock-warn", role: "status", "data-testid": "clock-warning", hidden: true });
const header = h("header", { class: "top" },
  h("div", { class: "brand" }, "VoliroX GCS"),
  h("nav", { "aria-label": "Pages" }, navLinks.live, navLinks.trajectories, navLinks.flights, navLinks.campaigns),
  h("div", { class: "status", "aria-live": "off" }, st.link, st.mode, st.armed, st.battery, st.flight, st.rec),
  h("form", { class: "token", onsubmit: (e: Event) => { e.preventDefault(); void saveToken(); } },
    h("input", { type: "text", name: "username", autocomplete: "username", value: "operator", hidden: true }),
    h("label", { for: "token" }, "Token"), tokenInput, tokenSave, tokenClear, tokenMsg),
  themeControl(),
);
const main = h("main", { id: "page", tabindex: "-1" });
document.body.append(header, banner, clockBanner, main);

// --- status updates -------------------------------------------------------------------------
const startedAtMs = performance.now();
function refreshStatus(): void {
  const s = ctx.telemetry.latest;
  const verdict = linkVerdict(ctx.streamState, s, performance.now() - startedAtMs);
  banner.hidden = verdict.ok;
  if (!verdict.ok) setText(banner, verdict.reason);
  document.body.classList.toggle("link-lost", !verdict.ok);
  if (!s) {
    setText(st.link, ctx.streamState === "open" ? "link: waiting" : "link: no ground station");
    st.link.className = "pill bad";
    return;
  }
  const linkOk = verdict.ok;
  setText(st.link, `link: ${ctx.streamState === "open" ? (s.link?.state ?? "waiting") : "no ground station"}`);
  st.link.className = `pill ${linkOk ? "good" : "bad"}`;
  setText(st.mode, `mode: ${s.mode ?? "n/a"}`);
  setText(st.armed, s.armed ? "ARMED" : "disarmed");
  st.armed.className = `pill ${s.armed ? "warn" : ""}`;
  const b = s.battery;
  setText(st.battery, `battery: ${fmtNum(b?.voltage_v, 1, "V")} ${fmtPercent(b?.remaining)}`);
  st.battery.className = `pill ${b?.remaining != null && b.remaining < 0.2 ? "bad" : ""}`;
  setText(st.flight, flightTimeText(s));
  // the vehicle's values are the last ones heard while the link is down: marked so
  const stale = headerStale(linkOk, s);
  for (const pill of [st.mode, st.armed, st.battery]) {
    pill.classList.toggle("stale", stale.stale);
    if (stale.title) pill.title = stale.title;
    else pill.removeAttribute("title");
  }
  const slow = clockWarning(s);
  clockBanner.hidden = slow === "";
  setText(clockBanner, slow);
  const rec = recordingPill(s.recording);
  st.rec.hidden = rec.hidden;
  setText(st.rec, rec.text);
  st.rec.className = rec.className;
  st.rec.title = rec.title;
}
let statusPending = false;
ctx.telemetry.onFrame(() => {
  perf.firstFrame();
  if (statusPending) return;
  statusPending = true;
  requestAnimationFrame(() => { statusPending = false; refreshStatus(); });
});
ctx.telemetry.onState(refreshStatus);
ctx.onToken(showTokenState);
setInterval(refreshStatus, 1000);

// --- routing --------------------------------------------------------------------------------
const pages: Record<Exclude<Route["page"], "notfound">, Page> = {
  live: livePage,
  trajectories: trajectoriesPage,
  flights: flightsPage,
  report: reportPage,
  campaigns: campaignsPage,
};
let cleanup: (() => void) | null = null;

function route(): void {
  const r = parseHash(location.hash);
  cleanup?.();
  cleanup = null;
  clear(main);
  const active = r.page === "report" ? "flights" : r.page;
  for (const [name, a] of Object.entries(navLinks)) {
    if (name === active) a.setAttribute("aria-current", "page");
    else a.removeAttribute("aria-current");
  }
  if (r.page === "notfound") {
    main.append(h("h1", {}, "Page not found"), h("p", {}, `There is no page ${r.path}. `, h("a", { href: "#/live" }, "Go to Live")));
    return;
  }
  document.title = `VoliroX GCS: ${r.page}`;
  cleanup = pages[r.page](ctx, main);
}
window.addEventListener("hashchange", route);

showTokenState(ctx.api.hasToken);
ctx.api.health().then((hl) => { ctx.health = hl; }).catch(() => { /* the banner already says so */ });
ctx.telemetry.start();
route();
refreshStatus();
