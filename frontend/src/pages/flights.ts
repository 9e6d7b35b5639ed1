// Flights: recorded flights (MCAP) with metrics, downloads, delete; onboard logs from the vehicle.

import type { AppContext, Page } from "../app";
import { confirmDialog, h, message, setText } from "../dom";
import { fmtBytes, fmtDate, fmtDuration, fmtEnergy, fmtNum } from "../format";
import { hrefOf } from "../router";
import type { FlightSummary, OnboardLog } from "../types";

const errorText = (e: unknown) => (e instanceof Error ? e.message : String(e));
const POLL_MS = 500;
const COLUMNS = ["date", "duration", "trajectory", "energy", "max pos. error", "max att. error", "mean η_P / η_f", "size", "status", "actions"];

/** Each cell names its column (data-label), shown when a phone stacks the rows (style). */
function labelCells(row: HTMLElement): HTMLElement {
  row.querySelectorAll(":scope > td").forEach((td, i) => { if (COLUMNS[i]) td.setAttribute("data-label", COLUMNS[i]); });
  return row;
}

export const flightsPage: Page = (ctx: AppContext, root: HTMLElement) => {
  const timers = new Set<ReturnType<typeof setTimeout>>();
  const body = h("tbody");
  const listMsg = h("div", { "aria-live": "polite", "data-testid": "flights-msg" });
  let flights: FlightSummary[] = [];

  function render(): void {
    if (!flights.length) {
      body.replaceChildren(h("tr", {}, h("td", { colspan: "10" }, "No flights recorded yet: a flight is recorded from arming to disarming.")));
      return;
    }
    body.replaceChildren(...flights.map((f) => labelCells(h("tr", { "data-flight": f.id },
      h("td", {}, h("a", { href: hrefOf({ page: "report", flightId: f.id }) }, fmtDate(f.started_at))),
      h("td", {}, fmtDuration(f.duration_s)),
      h("td", {}, f.trajectory ?? "manual"),
      h("td", {}, fmtEnergy(f.energy_j)),
      h("td", {}, fmtNum(f.pos_err_max_m, 3, "m")),
      h("td", {}, fmtNum(f.att_err_max_deg, 2, "°")),
      h("td", {}, `${fmtNum(f.eta_p_mean, 3)} / ${fmtNum(f.eta_f_mean, 3)}`),
      h("td", {}, fmtBytes(f.size_bytes)),
      h("td", {}, f.status),
      h("td", { class: "row wrap" },
        h("a", { class: "btn", href: hrefOf({ page: "report", flightId: f.id }) }, "Report"),
        h("a", { class: "btn", href: ctx.api.mcapUrl(f.id), download: `${f.id}.mcap`, "data-testid": `mcap-${f.id}` }, "MCAP"),
        h("button", { type: "button", class: "btn btn-danger", disabled: f.status === "recording",
          onclick: () => void remove(f) }, "Delete"))))));
  }
  let shown = "";
  async function load(): Promise<void> {
    try {
      flights = (await ctx.api.flights()).sort((a, b) => b.started_at.localeCompare(a.started_at));
      // re-render only on change, so the periodic refresh never steals keyboard focus
      const key = JSON.stringify(flights);
      if (key === shown) return;
      shown = key;
      render();
    } catch (e) {
      listMsg.replaceChildren(message("error", errorText(e)));
    }
  }
  async function remove(f: FlightSummary): Promise<void> {
    if (!(await confirmDialog("Delete this flight?", `The recording of ${fmtDate(f.started_at)} (${fmtBytes(f.size_bytes)}) is deleted for good.`, "Delete"))) return;
    try {
      await ctx.api.deleteFlight(f.id);
      listMsg.replaceChildren(message("ok", `Deleted the flight of ${fmtDate(f.started_at)}.`));
      await load();
    } catch (e) {
      listMsg.replaceChildren(message("error", errorText(e)));
    }
  }

  // --- ULog import ---
  const fileInput = h("input", { type: "file", accept: ".ulg", class: "sr-only", "aria-label": "ULog file to import",
    "data-testid": "import-file" }) as HTMLInputElement;
  const importBtn = h("button", { type: "button", class: "btn", "data-testid": "import-btn", onclick: () => fileInput.click() }, "Import ULog…");
  const importBar = h("progress", { max: "1", value: "0", hidden: true, "aria-label": "ULog upload progress", "data-testid": "import-progress" }) as HTMLProgressElement;
  const importMsg = h("div", { "aria-live": "polite", "data-testid": "import-msg" });
  fileInput.addEventListener("change", () => {
    const file = fileInput.files?.[0];
    fileInput.value = "";
    if (file) void importFile(file);
  });
  async function importFile(file: File): Promise<void> {
    importBtn.disabled = true;
    importBar.hidden = false;
    importBar.max = Math.max(file.size, 1);
    importBar.value = 0;
    importMsg.replaceChildren(message("info", `Uploading ${file.name} (${fmtBytes(file.size)})...`));
    try {
      const f = await ctx.api.importFlight(file, file.name, (sent, total) => {
        importBar.max = Math.max(total, 1);
        importBar.value = sent;
        if (sent >= total) importMsg.replaceChildren(message("info", `Uploaded ${file.name}; converting it and computing its report...`));
      });
      importMsg.replaceChildren(message("ok", `Imported ${file.name}: `),
        h("a", { href: hrefOf({ page: "report", flightId: f.id }), "data-testid": "import-report" }, "open its report"));
      await load();
    } catch (e) {
      importMsg.replaceChildren(message("error", errorText(e)));
    } finally {
      importBtn.disabled = false;
      importBar.hidden = true;
    }
  }

  // --- onboard logs ---
  const logBody = h("tbody");
  const logMsg = h("div", { "aria-live": "polite" });
  async function listLogs(): Promise<void> {
    logMsg.replaceChildren(message("info", "Asking the vehicle for its log list..."));
    try {
      const logs = await ctx.api.vehicleLogs();
      logMsg.replaceChildren(logs.length ? "" : message("info", "The vehicle has no onboard logs."));
      logBody.replaceChildren(...logs.map(logRow));
    } catch (e) {
      logMsg.replaceChildren(message("error", errorText(e)));
    }
  }
  function logRow(l: OnboardLog): HTMLElement {
    const bar = h("progress", { max: String(Math.max(l.size_bytes, 1)), value: "0", "aria-label": `log ${l.id} download progress` });
    const status = h("span", { "aria-live": "polite" });
    const btn = h("button", { type: "button", class: "btn" }, "Download");
    const poll = async () => {
      try {
        const p = await ctx.api.logDownload(l.id);
        bar.max = Math.max(p.size_bytes, 1);
        bar.value = p.received_bytes;
        setText(status, `${fmtBytes(p.received_bytes)} of ${fmtBytes(p.size_bytes)}`);
        if (p.state === "running") { const t = setTimeout(() => { timers.delete(t); void poll(); }, POLL_MS); timers.add(t); return; }
        btn.disabled = false;
        if (p.state === "done") status.replaceChildren("done: ", h("a", { href: ctx.api.logFileUrl(l.id), download: `log_${l.id}.ulg` }, "save .ulg"));
        else status.replaceChildren(message("error", `Download failed${p.message ? `: ${p.message}` : ""}.`));
      } catch (e) {
        btn.disabled = false;
        status.replaceChildren(message("error", errorText(e)));
      }
    };
    btn.addEventListener("click", async () => {
      btn.disabled = true;
      try {
        await ctx.api.startLogDownload(l.id);
        void poll();
      } catch (e) {
        btn.disabled = false;
        status.replaceChildren(message("error", errorText(e)));
      }
    });
    return h("tr", {}, h("td", {}, String(l.id)), h("td", {}, fmtDate(l.time_utc)), h("td", {}, fmtBytes(l.size_bytes)),
      h("td", {}, btn), h("td", {}, bar, " ", status));
  }

  root.append(
    h("h1", {}, "Flights"),
    h("section", { class: "card", "aria-labelledby": "fl-h" }, h("h2", { id: "fl-h" }, "Recorded flights"),
      h("div", { class: "import-row" }, importBtn, fileInput, importBar,
        h("span", {}, "a PX4 flight log (.ulg) becomes a flight with its report")), importMsg, listMsg,
      h("div", { class: "scroll" }, h("table", { class: "list stack", "data-testid": "flights" },
        h("thead", {}, h("tr", {}, ...COLUMNS.map((c) => h("th", { scope: "col" }, c)))), body))),
    h("section", { class: "card", "aria-labelledby": "ol-h" }, h("h2", { id: "ol-h" }, "Onboard logs (ULog, from the vehicle)"),
      h("p", {}, "Fetched over the MAVLink log protocol; slow links take a while."),
      h("button", { type: "button", class: "btn", onclick: () => void listLogs() }, "List onboard logs"), logMsg,
      h("table", { class: "list" }, h("thead", {}, h("tr", {}, ...["id", "time (UTC)", "size", "", "progress"].map((c) => h("th", { scope: "col" }, c)))), logBody)));
  logBody.dataset.testid = "onboard-logs";
  void load();
  const refresh = setInterval(() => void load(), 5000);
  return () => { clearInterval(refresh); timers.forEach(clearTimeout); };
};
