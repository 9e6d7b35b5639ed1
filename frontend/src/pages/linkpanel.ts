// The live page's "Components on the link" card, polled every 2 s from /api/link/components.

import type { AppContext } from "../app";
import { h, message, setText } from "../dom";
import { componentRows, linkTrustSummary } from "../linkcomponents";

const POLL_MS = 2000;

export function linkComponentsCard(ctx: AppContext): { el: HTMLElement; dispose: () => void } {
  const body = h("tbody", { "data-testid": "link-components" });
  const summary = h("p", { class: "note", "data-testid": "link-trust" });
  const status = h("div", {});
  async function refresh(): Promise<void> {
    try {
      const data = await ctx.api.linkComponents();
      status.replaceChildren();
      setText(summary, linkTrustSummary(data));
      const rows = componentRows(data);
      body.replaceChildren(...(rows.length ? rows.map((r) => h("tr", { class: r.role === "vehicle" ? "pinned" : "" },
        h("td", {}, r.id), h("td", {}, r.address), h("td", {}, r.kind), h("td", {}, r.lastSeen),
        h("td", {}, r.messages), h("td", {}, r.role === "vehicle" ? "vehicle" : "—")))
        : [h("tr", {}, h("td", { colspan: "6" }, "No MAVLink sender heard yet."))]));
    } catch (e) {
      status.replaceChildren(message("error", e instanceof Error ? e.message : String(e)));
    }
  }
  void refresh();
  const timer = setInterval(() => void refresh(), POLL_MS);
  const el = h("section", { class: "card wide", "aria-labelledby": "link-components-h" },
    h("h2", { id: "link-components-h" }, "Components on the link"),
    status,
    h("div", { class: "scroll" }, h("table", { class: "params" },
      h("thead", {}, h("tr", {}, h("th", {}, "system/component"), h("th", {}, "address"), h("th", {}, "type"),
        h("th", {}, "last seen"), h("th", {}, "messages"), h("th", {}, "pinned"))),
      body)),
    summary);
  return { el, dispose: () => clearInterval(timer) };
}
