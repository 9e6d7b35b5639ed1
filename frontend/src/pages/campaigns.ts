// Campaigns: simulation campaigns registered in the catalog (`voliro-sim campaign` results
// directories). #/campaigns lists them with their progress and registers one by path;
// #/campaigns/<id> shows one: progress (polled while it runs), a histogram per metric, the
// sensitivity matrix and the Pareto front; clicking a point shows that flight and flies its
// configuration in the connected simulator (then the Trajectories page with its trajectory).

import "../campaigns.css";
import type { AppContext, Page } from "../app";
import { h, message } from "../dom";
import { fmtDate } from "../format";
import { fmtValue, progressText, statusText, unfinished } from "../campaigns";
import { histogramFigure, paretoFigure, sensitivityTable } from "../campaignplots";
import { hrefOf, parseHash } from "../router";
import type { CampaignAnalysis, CampaignDetail, CampaignFlight, CampaignSummary } from "../types";

const errorText = (e: unknown) => (e instanceof Error ? e.message : String(e));
const POLL_RUNNING_MS = 2000; // a running campaign finishes a short flight every second or so
const POLL_IDLE_MS = 10000;

function progressBar(c: CampaignSummary): HTMLElement {
  return h("div", { class: "cmp-progress" },
    h("progress", { max: String(Math.max(c.flights_planned, 1)), value: String(c.flights_done),
      "aria-label": `${c.name}: ${progressText(c)}`, "data-testid": `progress-${c.id}` }),
    h("span", { "data-testid": "progress-text" }, progressText(c)),
    h("span", { class: "note", "data-testid": "status-counts" }, statusText(c.status_counts)));
}

export const campaignsPage: Page = (ctx: AppContext, root: HTMLElement) => {
  const route = parseHash(location.hash);
  const id = route.page === "campaigns" ? route.campaignId : undefined;
  return id ? detailView(ctx, root, id) : listView(ctx, root);
};

function listView(ctx: AppContext, root: HTMLElement): () => void {
  let timer: ReturnType<typeof setTimeout> | undefined;
  let stopped = false;
  const body = h("tbody");
  const listMsg = h("div", { "aria-live": "polite", "data-testid": "campaigns-msg" });
  const pathInput = h("input", { id: "cmp-path", type: "text", size: 50, placeholder: "/path/to/campaigns/NAME",
    "data-testid": "campaign-path", required: true }) as HTMLInputElement;
  const formMsg = h("div", { "aria-live": "polite", "data-testid": "register-msg" });
  let shown = "";

  function render(list: CampaignSummary[]): void {
    if (!list.length) {
      body.replaceChildren(h("tr", {}, h("td", { colspan: "5" }, "No campaign registered yet: run `voliro-sim campaign SPEC.yaml --out DIR` and register DIR below.")));
      return;
    }
    body.replaceChildren(...list.map((c) => h("tr", { "data-campaign": c.id },
      h("td", { "data-label": "campaign" }, h("a", { href: hrefOf({ page: "campaigns", campaignId: c.id }) }, c.name)),
      h("td", { "data-label": "progress" }, progressBar(c)),
      h("td", { "data-label": "objectives" }, c.objectives.join(", ") || "tracking RMS, energy"),
      h("td", { "data-label": "registered" }, fmtDate(c.registered_at)),
      h("td", { "data-label": "directory", class: "mono cmp-path" }, c.path))));
  }
  async function load(): Promise<void> {
    let list: CampaignSummary[] = [];
    try {
      list = await ctx.api.campaigns();
      listMsg.replaceChildren();
      const key = JSON.stringify(list);
      if (key !== shown) { shown = key; render(list); }
    } catch (e) {
      listMsg.replaceChildren(message("error", errorText(e)));
    }
    if (!stopped) timer = setTimeout(() => void load(), list.some(unfinished) ? POLL_RUNNING_MS : POLL_IDLE_MS);
  }
  async function register(): Promise<void> {
    const path = pathInput.value.trim();
    if (!path) { formMsg.replaceChildren(message("error", "Enter the campaign's results directory first.")); return; }
    formMsg.replaceChildren(message("info", `Reading ${path}...`));
    try {
      const c = await ctx.api.registerCampaign(path);
      formMsg.replaceChildren(message("ok", `Registered "${c.name}": ${progressText(c)}. `),
        h("a", { href: hrefOf({ page: "campaigns", campaignId: c.id }), "data-testid": "registered-link" }, "open it"));
      pathInput.value = "";
      shown = "";
      clearTimeout(timer);
      await load();
    } catch (e) {
      formMsg.replaceChildren(message("error", errorText(e)));
    }
  }

  root.append(h("h1", {}, "Campaigns"),
    h("section", { class: "card", "aria-labelledby": "cmp-list-h" }, h("h2", { id: "cmp-list-h" }, "Registered campaigns"), listMsg,
      h("div", { class: "scroll" }, h("table", { class: "list stack", "data-testid": "campaigns" },
        h("thead", {}, h("tr", {}, ...["campaign", "progress", "objectives", "registered", "directory"].map((c) => h("th", { scope: "col" }, c)))), body))),
    h("section", { class: "card", "aria-labelledby": "cmp-reg-h" }, h("h2", { id: "cmp-reg-h" }, "Register a campaign"),
      h("form", { class: "row wrap", onsubmit: (e: Event) => { e.preventDefault(); void register(); } },
        h("label", { for: "cmp-path" }, "Results directory (on the ground station's machine)"), pathInput,
        h("button", { type: "submit", class: "btn btn-primary", "data-testid": "register-campaign" }, "Register"),
        h("span", { class: "ro-note" }, "needs the control token")), formMsg));
  void load();
  return () => { stopped = true; clearTimeout(timer); };
}

function valuesTable(title: string, values: Record<string, number | null>, testid: string): HTMLElement {
  return h("table", { class: "list cmp-values", "data-testid": testid },
    h("caption", {}, title),
    h("tbody", {}, ...Object.entries(values).map(([k, v]) => h("tr", {}, h("th", { scope: "row" }, k), h("td", { "data-key": k }, fmtValue(v))))));
}

function detailView(ctx: AppContext, root: HTMLElement, id: string): () => void {
  let timer: ReturnType<typeof setTimeout> | undefined;
  let stopped = false;
  let detail: CampaignDetail | null = null;
  let analysis: CampaignAnalysis | null = null;
  let selected: number | null = null;
  let analysedAt = -1; // flights_done of the analysis shown
  const title = h("h1", {}, "Campaign");
  const msg = h("div", { "aria-live": "polite", "data-testid": "campaign-msg" });
  const progress = h("div", { "data-testid": "campaign-progress" });
  const hists = h("div", { class: "cmp-hists", "data-testid": "histograms" });
  const heat = h("div", {});
  const pareto = h("div", {});
  const flightBox = h("div", { "data-testid": "flight-detail" }, h("p", { class: "note" }, "Click a point of the Pareto front to see that flight here."));
  const refreshBtn = h("button", { type: "button", class: "btn", "data-testid": "campaign-refresh", onclick: () => void refreshNow() }, "Re-read directory");

  function drawAnalysis(): void {
    if (!analysis) return;
    hists.replaceChildren(...analysis.histograms.map(histogramFigure));
    heat.replaceChildren(analysis.inputs.length
      ? sensitivityTable(analysis.sensitivity, analysis.inputs, analysis.metrics)
      : h("p", {}, "The campaign varies no input."));
    drawPareto();
  }
  function drawPareto(): void {
    if (analysis) pareto.replaceChildren(paretoFigure(analysis.pareto, selected, pick));
  }
  function pick(index: number): void {
    selected = index;
    drawPareto();
    const f = detail?.flights.find((x) => x.index === index);
    if (f) showFlight(f);
    pareto.querySelector<SVGElement>(`circle[data-index="${index}"]`)?.focus();
  }
  function showFlight(f: CampaignFlight): void {
    const flyMsg = h("div", { "aria-live": "polite", "data-testid": "fly-msg" });
    const flyBtn = h("button", { type: "button", class: "btn btn-primary", "data-testid": "fly-flight" }, "Fly in simulator");
    flyBtn.addEventListener("click", async () => {
      flyBtn.disabled = true;
      flyMsg.replaceChildren(message("info", `Setting the simulator to flight ${f.index}'s configuration...`));
      try {
        const r = await ctx.api.flyCampaignFlight(id, f.index);
        flyMsg.replaceChildren(message("ok", `Set ${r.params.length} parameters; trajectory "${r.trajectory_name}" is ready to fly.`));
        location.hash = hrefOf({ page: "trajectories", trajectoryId: r.trajectory_id });
      } catch (e) {
        flyMsg.replaceChildren(message("error", errorText(e)));
        flyBtn.disabled = false;
      }
    });
    flightBox.replaceChildren(
      h("h3", {}, `Flight ${f.index}`),
      h("p", {}, `trajectory ${f.trajectory} · seed ${f.seed} · status ${f.status}`, f.failure ? ` (${f.failure})` : ""),
      h("div", { class: "two" }, valuesTable("inputs", f.inputs, "flight-inputs"), valuesTable("metrics", f.metrics, "flight-metrics")),
      h("div", { class: "row wrap" }, flyBtn, h("span", { class: "ro-note" }, "needs the control token"),
        h("span", { class: "note" }, "sets the connected simulator's SIM_ world and flight-software parameters, then opens its trajectory")),
      flyMsg);
  }
  async function load(): Promise<void> {
    try {
      detail = await ctx.api.campaign(id);
      title.textContent = `Campaign ${detail.name}`;
      document.title = `VoliroX GCS: campaign ${detail.name}`;
      progress.replaceChildren(progressBar(detail));
      if (detail.flights_done !== analysedAt) {
        analysis = await ctx.api.campaignAnalysis(id);
        analysedAt = analysis.flights_done;
        drawAnalysis();
      }
      msg.replaceChildren();
    } catch (e) {
      msg.replaceChildren(message("error", errorText(e)));
    }
    if (!stopped && (!detail || unfinished(detail))) timer = setTimeout(() => void load(), POLL_RUNNING_MS);
  }
  async function refreshNow(): Promise<void> {
    try {
      await ctx.api.refreshCampaign(id);
      clearTimeout(timer);
      await load();
    } catch (e) {
      msg.replaceChildren(message("error", errorText(e)));
    }
  }

  root.append(h("p", {}, h("a", { href: hrefOf({ page: "campaigns" }) }, "← all campaigns")), title, msg,
    h("section", { class: "card", "aria-labelledby": "cmp-prog-h" }, h("h2", { id: "cmp-prog-h" }, "Progress"), progress, refreshBtn),
    h("section", { class: "card", "aria-labelledby": "cmp-dist-h" }, h("h2", { id: "cmp-dist-h" }, "Distributions"), hists),
    h("section", { class: "card", "aria-labelledby": "cmp-sens-h" }, h("h2", { id: "cmp-sens-h" }, "Sensitivity"), heat),
    h("section", { class: "card", "aria-labelledby": "cmp-par-h" }, h("h2", { id: "cmp-par-h" }, "Pareto front"),
      h("div", { class: "cmp-pareto-row" }, pareto, flightBox)));
  void load();
  return () => { stopped = true; clearTimeout(timer); };
}
