// The parameter editor (a card of the Live page): the vehicle's parameters with PX4's metadata
// (descriptions, units, ranges, defaults, enum values and bitmasks; from the vehicle's
// component metadata or the bundled definitions), grouped and searchable, a modified marker,
// floats at their float32 precision, the vehicle's refusal shown once as it said it, and
// QGroundControl .params files saved and loaded with a diff before anything is applied.

import type { AppContext } from "../app";
import { ApiError } from "../api";
import { h, message } from "../dom";
import {
  checkParamInput, groupParams, hasBit, isModified, paramMatches, paramValueText, rangeText,
  selectedChanges, withBit, type FileChange,
} from "../params";
import type { Param, ParamMeta, ParamMetadata } from "../types";

const MAX_SHOWN = 400; // rows rendered at once (PX4 has ~1500 parameters); search narrows

/** A refusal as the server (and the vehicle) worded it; other failures with their context. */
function errorText(e: unknown): string {
  if (e instanceof ApiError) return e.status === 422 && e.detail ? e.detail : e.message;
  return e instanceof Error ? e.message : String(e);
}

export interface ParamsPanel { el: HTMLElement }

export function paramsPanel(ctx: AppContext): ParamsPanel {
  const search = h("input", { id: "param-filter", type: "search", placeholder: "name or description, e.g. battery", size: 24 });
  const modifiedOnly = h("input", { id: "param-modified", type: "checkbox" });
  const body = h("div", { class: "param-groups" });
  const status = h("div");
  const source = h("p", { class: "muted", "data-testid": "param-source" });
  const fileInput = h("input", { id: "param-file", type: "file", accept: ".params,text/plain" });
  const fileArea = h("div", { "data-testid": "param-file-area" });
  let params: Param[] = [];
  let meta = new Map<string, ParamMeta>();

  function setResult(cell: HTMLElement, kind: "ok" | "error" | "info", text: string): void {
    cell.replaceChildren(message(kind, text));
  }

  async function setValue(p: Param, value: number, result: HTMLElement): Promise<boolean> {
    setResult(result, "info", "setting...");
    try {
      const r = await ctx.api.setParam(p.name, value);
      p.value = r.value;
      setResult(result, "ok", `set to ${paramValueText(r.value, r.type)}`);
      return true;
    } catch (e) {
      setResult(result, "error", errorText(e));
      return false;
    }
  }

  function editor(p: Param, m: ParamMeta | undefined, id: string, result: HTMLElement, refresh: () => void): HTMLElement {
    const describedBy = `${id}-msg`;
    if (m?.values?.length) {
      const sel = h("select", { id, "aria-describedby": describedBy },
        ...m.values.map((v) => h("option", { value: String(v.value), selected: v.value === p.value }, `${v.description} (${paramValueText(v.value, p.type)})`)));
      if (!m.values.some((v) => v.value === p.value)) sel.prepend(h("option", { value: String(p.value), selected: true }, `${paramValueText(p.value, p.type)} (not listed)`));
      sel.addEventListener("change", () => void setValue(p, Number(sel.value), result).then(refresh));
      return sel;
    }
    if (m?.bitmask?.length && p.type === "int32") {
      return h("fieldset", { class: "bits", id },
        h("legend", { class: "sr-only" }, `${p.name} bits`),
        ...m.bitmask.map((b) => {
          const box = h("input", { type: "checkbox", id: `${id}-b${b.index}`, checked: hasBit(p.value, b.index) });
          box.addEventListener("change", () => void setValue(p, withBit(p.value, b.index, box.checked), result).then(refresh));
          return h("label", { for: `${id}-b${b.index}` }, box, ` ${b.description}`);
        }));
    }
    const input = h("input", { id, type: "text", inputmode: "decimal", value: paramValueText(p.value, p.type), size: 10, "aria-describedby": describedBy });
    const set = async () => {
      const check = checkParamInput(input.value, p.type);
      if (!check.ok) { setResult(result, "error", check.error); input.setAttribute("aria-invalid", "true"); return; }
      input.removeAttribute("aria-invalid");
      await setValue(p, check.value, result);
      refresh();
    };
    input.addEventListener("keydown", (e) => { if (e.key === "Enter") void set(); });
    return h("span", { class: "group" }, input, h("button", { type: "button", class: "btn", onclick: () => void set() }, "Set"));
  }

  function row(p: Param): HTMLElement {
    const m = meta.get(p.name);
    const id = `param-${p.name}`;
    const result = h("td", { id: `${id}-msg`, class: "param-msg", "aria-live": "polite" });
    const tr = h("tr", { "data-param": p.name });
    const fill = () => {
      const modified = isModified(p.value, m);
      tr.classList.toggle("modified", modified);
      const unit = m?.units ? ` ${m.units}` : "";
      tr.replaceChildren(
        h("th", { scope: "row" },
          h("label", { for: id, class: "mono" }, p.name),
          modified ? h("span", { class: "mod-mark", title: `modified: the default is ${paramValueText(m?.default ?? 0, p.type)}`, "data-testid": "modified" }, " ●") : null,
          m?.rebootRequired ? h("span", { class: "muted", title: "takes effect after a reboot" }, " ⟳") : null),
        h("td", {}, m?.shortDesc ?? "", m?.longDesc ? h("details", {}, h("summary", {}, "more"), h("p", { class: "long-desc" }, m.longDesc)) : null),
        h("td", { class: "mono", "data-testid": "value" }, `${paramValueText(p.value, p.type)}${unit}`),
        h("td", { class: "mono" }, rangeText(m, p.type)),
        h("td", { class: "mono" }, m?.default == null ? "" : paramValueText(m.default, p.type)),
        h("td", {}, editor(p, m, id, result, () => { fill(); })),
        result);
    };
    fill();
    return tr;
  }

  function render(): void {
    const q = search.value;
    const shown = params.filter((p) => paramMatches(p.name, meta.get(p.name), q) && (!modifiedOnly.checked || isModified(p.value, meta.get(p.name))));
    const groups = groupParams(shown.slice(0, MAX_SHOWN), meta);
    body.replaceChildren(...groups.map(([g, list]) =>
      h("details", { class: "param-group", open: !!q || modifiedOnly.checked || groups.length <= 3, "data-group": g },
        h("summary", {}, `${g} (${list.length})`),
        h("div", { class: "scroll" }, h("table", { class: "params" },
          h("thead", {}, h("tr", {}, ...["name", "description", "value", "range", "default", "new value", "result"].map((c) => h("th", { scope: "col" }, c)))),
          h("tbody", {}, ...list.map(row)))))));
    if (params.length && !shown.length) body.replaceChildren(message("info", `No parameter matches "${q}".`));
    else if (shown.length > MAX_SHOWN) body.append(message("info", `Showing ${MAX_SHOWN} of ${shown.length}: search to narrow.`));
  }
  search.addEventListener("input", render);
  modifiedOnly.addEventListener("change", render);

  function showSource(md: ParamMetadata): void {
    source.textContent = md.source === "vehicle"
      ? `Descriptions from the vehicle (${md.uri ?? "component metadata"}).`
      : `Descriptions from the bundled PX4 definitions (${md.fallback_reason ?? "the vehicle offers none"}).`;
  }

  async function load(): Promise<void> {
    status.replaceChildren(message("info", "Reading the parameters from the vehicle..."));
    try {
      const [list, md] = await Promise.all([ctx.api.params(), ctx.api.paramMetadata()]);
      params = list;
      meta = new Map(md.parameters.map((m) => [m.name, m]));
      showSource(md);
      status.replaceChildren();
      render();
    } catch (e) {
      status.replaceChildren(message("error", errorText(e)), h("button", { type: "button", class: "btn", onclick: () => void load() }, "Retry"));
    }
  }

  // --- .params files ---
  async function loadFile(): Promise<void> {
    const file = fileInput.files?.[0];
    if (!file) return;
    fileArea.replaceChildren(message("info", `Comparing ${file.name} with the vehicle...`));
    try {
      const diff = await ctx.api.paramsFileDiff(file, file.name);
      showDiff(file.name, diff.changes, diff.unchanged, diff.unknown, diff.other_vehicle ?? null);
    } catch (e) {
      fileArea.replaceChildren(message("error", errorText(e)));
    } finally {
      fileInput.value = "";
    }
  }

  function showDiff(fileName: string, changes: FileChange[], unchanged: number, unknown: string[], other: number | null): void {
    const ticked = new Set(changes.map((c) => c.name));
    const results = new Map<string, HTMLElement>();
    const notes = [
      `${changes.length} differ from the vehicle, ${unchanged} already equal.`,
      unknown.length ? ` Not on this vehicle (skipped): ${unknown.join(", ")}.` : "",
      other !== null ? ` The file was saved from vehicle ${other}.` : "",
    ].join("");
    const apply = h("button", { type: "button", class: "btn", "data-testid": "param-apply", disabled: !changes.length }, "Apply selected");
    const rows = changes.map((c) => {
      const box = h("input", { type: "checkbox", checked: true, id: `diff-${c.name}`, "aria-label": `apply ${c.name}` });
      box.addEventListener("change", () => { if (box.checked) ticked.add(c.name); else ticked.delete(c.name); apply.disabled = !ticked.size; });
      const result = h("td", { class: "param-msg", "aria-live": "polite" });
      results.set(c.name, result);
      return h("tr", { "data-diff": c.name },
        h("td", {}, box), h("th", { scope: "row", class: "mono" }, h("label", { for: `diff-${c.name}` }, c.name)),
        h("td", { class: "mono" }, paramValueText(c.current, c.type)), h("td", { class: "mono" }, paramValueText(c.file_value, c.type)), result);
    });
    apply.addEventListener("click", () => void (async () => {
      apply.disabled = true;
      for (const c of selectedChanges(changes, ticked)) {
        const p = params.find((q) => q.name === c.name) ?? { name: c.name, value: c.current, type: c.type };
        const result = results.get(c.name);
        if (result) await setValue(p, c.file_value, result);
      }
      render();
    })());
    fileArea.replaceChildren(
      h("h3", {}, `Changes in ${fileName}`), h("p", {}, notes),
      ...(changes.length ? [h("div", { class: "scroll" }, h("table", { class: "params", "data-testid": "param-diff" },
        h("thead", {}, h("tr", {}, ...["apply", "name", "current", "file value", "result"].map((c) => h("th", { scope: "col" }, c)))),
        h("tbody", {}, ...rows)))] : []),
      h("div", { class: "row" }, apply, h("button", { type: "button", class: "btn", onclick: () => fileArea.replaceChildren() }, "Close")));
  }
  fileInput.addEventListener("change", () => void loadFile());

  void load();
  const el = h("section", { class: "card wide", "aria-labelledby": "param-h" },
    h("h2", { id: "param-h" }, "Parameters"),
    h("p", {}, "Values are applied by the vehicle at once; it refuses out-of-range values with its reason."),
    source,
    h("div", { class: "row wrap" }, h("label", { for: "param-filter" }, "Search"), search,
      h("label", { for: "param-modified" }, modifiedOnly, " modified only"),
      h("button", { type: "button", class: "btn", onclick: () => void load() }, "Reload"),
      h("a", { class: "btn", href: ctx.api.url("/api/params/file"), download: "vehicle.params", "data-testid": "param-save" }, "Save .params"),
      h("label", { for: "param-file", class: "btn" }, "Load .params"), fileInput),
    status, fileArea, body);
  return { el };
}
