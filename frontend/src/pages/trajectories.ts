// Trajectories: upload (drag and drop or file picker), validation issues, preview, execute/abort.

import type { AppContext, Page } from "../app";
import { ApiError } from "../api";
import { confirmDialog, h, message, setText } from "../dom";
import { parseHash } from "../router";
import { fmtDuration, fmtNum } from "../format";
import { column, pathPlot, PALETTE, timePlot } from "../plots";
import type { ExecutorStatus, TrajectorySummary } from "../types";
import { ScopedMessage } from "../status";
import { checkUploadFile, groupIssuesByKind, kindSummary, summarizeIssues } from "../validation";

const errorText = (e: unknown) => (e instanceof Error ? e.message : String(e));

export const trajectoriesPage: Page = (ctx: AppContext, root: HTMLElement) => {
  const disposers: (() => void)[] = [];
  let selected: string | null = null;

  // --- upload ---
  const fileInput = h("input", { id: "traj-file", type: "file", accept: ".csv,.json,.yaml,.yml", class: "sr-only",
    tabindex: "-1", "aria-label": "Trajectory file" });
  const uploadMsg = h("div", { "data-testid": "upload-result", "aria-live": "polite" });
  // the drop zone is a drop target only; the keyboard path is the real button inside it
  const chooseBtn = h("button", { type: "button", class: "btn", "data-testid": "choose-file",
    onclick: () => fileInput.click() }, "Choose a file...");
  const drop = h("div", { class: "drop", "data-testid": "dropzone" },
    h("p", {}, h("strong", {}, "Drop a trajectory file here"), " (CSV t,x,y,z,qw,qx,qy,qz, or JSON / YAML; max 5 MB)"),
    chooseBtn);
  drop.addEventListener("dragover", (e) => { e.preventDefault(); drop.classList.add("over"); });
  drop.addEventListener("dragleave", () => drop.classList.remove("over"));
  drop.addEventListener("drop", (e) => {
    e.preventDefault();
    drop.classList.remove("over");
    const f = e.dataTransfer?.files?.[0];
    if (f) void upload(f);
  });
  fileInput.addEventListener("change", () => {
    const f = fileInput.files?.[0];
    if (f) void upload(f);
    fileInput.value = "";
  });

  async function upload(file: File): Promise<void> {
    const pre = checkUploadFile(file.name, file.size);
    if (pre) { uploadMsg.replaceChildren(message("error", pre)); return; }
    uploadMsg.replaceChildren(message("info", `Uploading ${file.name}...`));
    try {
      const t = await ctx.api.uploadTrajectory(file, file.name);
      uploadMsg.replaceChildren(message("ok", `${file.name} is valid and stored as "${t.name}" (${fmtDuration(t.duration_s ?? null)}).`));
      await loadList();
      void select(t.id);
    } catch (e) {
      if (e instanceof ApiError && e.issues.length) {
        // one expandable line per kind with its count, not one line per sample and arm
        const kinds = groupIssuesByKind(e.issues);
        uploadMsg.replaceChildren(
          message("error", `${file.name} was rejected: ${summarizeIssues(e.issues)}.`),
          h("ul", { class: "issue-kinds", "data-testid": "issues" }, ...kinds.map((k) => h("li", { class: "issue-kind", "data-kind": k.field, "data-count": String(k.count) },
            h("details", { open: kinds.length === 1 && k.lines.length <= 3 },
              h("summary", { "data-testid": "issue-kind" }, kindSummary(k)),
              h("ul", { class: "issues" }, ...k.lines.map((l) => h("li", { "data-testid": "issue-line" }, l))))))));
      } else {
        uploadMsg.replaceChildren(message("error", errorText(e)));
      }
    }
  }

  // --- list ---
  const listBody = h("tbody");
  const listMsg = h("div");
  const actionMsg = h("div", { "data-testid": "traj-action-msg", "aria-live": "polite" });
  let trajectories: TrajectorySummary[] = [];
  function renderList(): void {
    listBody.replaceChildren(...trajectories.map((t) => h("tr", { "data-traj": t.id, class: t.id === selected ? "selected" : "" },
      h("td", { "data-label": "name" }, t.name), h("td", { "data-label": "source" }, t.builtin ? "built-in" : "uploaded"),
      h("td", { "data-label": "duration" }, fmtDuration(t.duration_s ?? null)),
      h("td", { class: "row wrap", "data-label": "actions" },
        h("button", { type: "button", class: "btn", onclick: () => void select(t.id) }, "Preview"),
        h("button", { type: "button", class: "btn btn-primary", "data-testid": `exec-${t.id}`, onclick: () => void execute(t) }, "Fly"),
        t.builtin ? null : h("button", { type: "button", class: "btn btn-danger", onclick: () => void remove(t) }, "Delete")))));
  }
  async function loadList(): Promise<void> {
    try {
      trajectories = await ctx.api.trajectories();
      trajectories.sort((a, b) => Number(b.builtin) - Number(a.builtin) || a.name.localeCompare(b.name));
      listMsg.replaceChildren();
      renderList();
    } catch (e) {
      listMsg.replaceChildren(message("error", errorText(e)));
    }
  }
  async function execute(t: TrajectorySummary): Promise<void> {
    if (!(await confirmDialog(`Fly ${t.name}?`, "The vehicle must be armed and airborne; it will follow the trajectory until the end or Abort.", "Fly"))) return;
    try {
      const st = await ctx.api.execute(t.id);
      showExecutor(st);
      showAction(actionMsg, "ok", `Flying ${t.name}.`);
    } catch (e) {
      showAction(actionMsg, "error", errorText(e));
    }
  }
  async function remove(t: TrajectorySummary): Promise<void> {
    if (!(await confirmDialog(`Delete ${t.name}?`, "The uploaded file is removed from the ground station.", "Delete"))) return;
    try {
      await ctx.api.deleteTrajectory(t.id);
      if (selected === t.id) { selected = null; previewBox.replaceChildren(); }
      actionMsg.replaceChildren(message("ok", `Deleted ${t.name}.`));
      await loadList();
    } catch (e) {
      actionMsg.replaceChildren(message("error", errorText(e)));
    }
  }

  // --- preview ---
  const previewBox = h("div", { class: "preview", "data-testid": "preview" },
    message("info", "Choose Preview on a trajectory to see its position, attitude, speed and path."));
  let previewPlots: { destroy(): void }[] = [];
  async function select(id: string): Promise<void> {
    selected = id;
    // mark the row in place (re-rendering would move keyboard focus off the button)
    for (const tr of listBody.querySelectorAll<HTMLElement>("tr[data-traj]")) tr.classList.toggle("selected", tr.dataset.traj === id);
    previewPlots.forEach((p) => p.destroy());
    previewPlots = [];
    previewBox.replaceChildren(message("info", "Loading the preview..."));
    try {
      const p = await ctx.api.preview(id, 300);
      if (selected !== id) return;
      const t = p.t_s;
      // drawn at the width it gets on a phone (320..520 px), not shrunk: its labels stay legible
      const pathWidth = Math.max(320, Math.min(520, Math.floor(previewBox.clientWidth) || 520));
      const pos = timePlot("Position", "m", [{ label: "x" }, { label: "y" }, { label: "z" }], 180);
      const att = timePlot("Attitude", "°", [{ label: "roll" }, { label: "pitch" }, { label: "yaw" }], 180);
      const spd = timePlot("Speed", "m/s", [{ label: "speed", color: PALETTE[4] }], 180, undefined, { yFromZero: true });
      previewPlots = [pos, att, spd];
      const name = trajectories.find((x) => x.id === id)?.name ?? id;
      const inView = message("info", ctx.api.hasToken ? "Drawing the path in the 3D view..." : "Enter a token to draw the path in the 3D view (Live page).");
      inView.dataset.testid = "preview-3d";
      previewBox.replaceChildren(h("h3", {}, `Preview: ${name}`), h("div", { class: "two" }, pos.el, att.el), h("div", { class: "two" }, spd.el, pathPlot(p.position_m, pathWidth)), inView);
      if (ctx.api.hasToken) {
        const shown = (kind: "ok" | "error", text: string) => {
          const m = message(kind, text);
          m.dataset.testid = "preview-3d";
          inView.replaceWith(m);
        };
        ctx.api.showInView(id).then(
          () => shown("ok", "The planned path is drawn in the 3D view (Live page)."),
          (e: unknown) => shown("error", errorText(e)),
        );
      }
      pos.setData([t, column(p.position_m, 0), column(p.position_m, 1), column(p.position_m, 2)]);
      att.setData([t, column(p.euler_deg, 0), column(p.euler_deg, 1), column(p.euler_deg, 2)]);
      spd.setData([t, p.speed_m_s]);
    } catch (e) {
      previewBox.replaceChildren(message("error", errorText(e)));
    }
  }

  // --- executor ---
  const exState = h("span", { "data-testid": "exec-state" }, "idle");
  const exBar = h("progress", { max: "1", value: "0", "aria-label": "trajectory progress", "data-testid": "exec-progress" });
  const exText = h("span", { "data-testid": "exec-text" });
  const abortMsg = h("div", { "aria-live": "polite" });
  const abortBtn = h("button", { type: "button", class: "btn btn-danger", "data-testid": "exec-abort",
    onclick: async () => {
      try { showExecutor(await ctx.api.abort()); showAction(abortMsg, "ok", "Aborted: the vehicle holds its position."); }
      catch (e) { showAction(abortMsg, "error", errorText(e)); }
    } }, "Abort");
  function showExecutor(s: ExecutorStatus): void {
    const name = trajectories.find((x) => x.id === s.trajectory_id)?.name ?? s.trajectory_id ?? "";
    setText(exState, `${s.state}${name ? `: ${name}` : ""}`);
    exBar.value = s.progress;
    setText(exText, `${Math.round(s.progress * 100)} % (${fmtNum(s.elapsed_s, 1)} of ${fmtNum(s.duration_s, 1)} s)${s.message ? `, ${s.message}` : ""}`);
    abortBtn.disabled = s.state !== "running";
  }
  // "Flying …" / "Aborted …" belong to their action and flight (src/status.ts ScopedMessage):
  // the next fly/abort replaces them, a new arm clears them, and "Flying" ends with the run.
  const flightAction = new ScopedMessage();
  let runSeen = false;
  function showAction(el: HTMLElement, kind: "ok" | "error", text: string): void {
    actionMsg.replaceChildren();
    abortMsg.replaceChildren();
    el.replaceChildren(message(kind, text));
    runSeen = false;
    flightAction.show(kind, text, ctx.telemetry.latest?.armed_since_unix_s);
  }
  function clearAction(): void {
    flightAction.clear();
    actionMsg.replaceChildren();
    abortMsg.replaceChildren();
  }
  disposers.push(ctx.telemetry.onFrame((s) => {
    if (s.executor) showExecutor(s.executor);
    if (flightAction.update(s)) { clearAction(); return; }
    const flying = flightAction.text?.text.startsWith("Flying") ?? false;
    // a frame built before the execute call may still say idle: the run ends after it ran
    if (flying && s.executor?.state === "running") runSeen = true;
    else if (flying && runSeen && s.executor) { clearAction(); runSeen = false; }
  }));
  ctx.api.executor().then(showExecutor).catch(() => { /* shown by the banner */ });
  abortBtn.disabled = true;

  root.append(
    h("h1", {}, "Trajectories"),
    h("div", { class: "grid2" },
      h("section", { class: "card", "aria-labelledby": "up-h" }, h("h2", { id: "up-h" }, "Upload"), drop, fileInput, uploadMsg),
      h("section", { class: "card", "aria-labelledby": "ex-h" }, h("h2", { id: "ex-h" }, "Execution"),
        h("p", {}, "State: ", exState), exBar, h("p", {}, exText), abortBtn, abortMsg)),
    h("section", { class: "card", "aria-labelledby": "list-h" }, h("h2", { id: "list-h" }, "Trajectories on the ground station"),
      listMsg, actionMsg,
      h("table", { class: "list stack" }, h("thead", {}, h("tr", {}, h("th", {}, "name"), h("th", {}, "source"), h("th", {}, "duration"), h("th", {}, "actions"))), listBody)),
    h("section", { class: "card", "aria-label": "Preview" }, previewBox));
  // #/trajectories/<id> (e.g. from the Campaigns page's "Fly in simulator"): that one selected
  const route = parseHash(location.hash);
  const wanted = route.page === "trajectories" ? route.trajectoryId : undefined;
  void loadList().then(() => { if (wanted) void select(wanted); });
  return () => { disposers.forEach((d) => d()); previewPlots.forEach((p) => p.destroy()); };
};
