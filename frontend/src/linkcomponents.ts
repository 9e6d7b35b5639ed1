// "Components on the link": every MAVLink sender the ground station heard, as table rows.
// Only the pinned vehicle drives the state; the others are shown so an operator sees a
// companion computer, a second ground station or a spoofer (docs/operations.md, Security model).

import type { LinkComponents } from "./types";

export interface ComponentRow {
  id: string; // "system/component"
  address: string;
  kind: string; // HEARTBEAT type and autopilot, "—" before one
  lastSeen: string;
  messages: string;
  role: "vehicle" | "other";
}

/** Rows of the panel, the vehicle first, then by most recently heard (the API's order). */
export function componentRows(body: LinkComponents): ComponentRow[] {
  const rows = body.components.map((c): ComponentRow => ({
    id: `${c.system_id}/${c.component_id}`,
    address: c.address,
    kind: c.mav_type == null ? "—" : `${c.mav_type}${c.autopilot && c.autopilot !== "INVALID" ? ` (${c.autopilot})` : ""}`,
    lastSeen: c.last_seen_s < 1 ? "now" : `${c.last_seen_s.toFixed(0)} s ago`,
    messages: String(c.messages),
    role: c.pinned ? "vehicle" : "other",
  }));
  return [...rows.filter((r) => r.role === "vehicle"), ...rows.filter((r) => r.role === "other")];
}

/** One line under the table: signing and what it refused, and senders dropped from the list. */
export function linkTrustSummary(body: LinkComponents): string {
  const parts = [body.signing
    ? `MAVLink signing on: refused ${body.refused_unsigned} unsigned, ${body.refused_bad_signature} wrongly signed`
    : "MAVLink signing off"];
  if (body.vehicle_system_id != null) parts.push(`vehicle system id ${body.vehicle_system_id} only`);
  if (body.forgotten > 0) parts.push(`${body.forgotten} older senders not listed`);
  return `${parts.join("; ")}.`;
}
