// The vehicle's messages (STATUSTEXT, reassembled by the ground station: GET /api/messages and
// the latest ones in every telemetry frame): kept in order by the ground station's seq, bounded,
// filtered by severity and text; critical-and-above raise a banner until dismissed; warnings
// and above may be spoken. Pure logic (tests/console.test.ts); the card is pages/console.ts.

import type { VehicleMessage } from "./types";

export const MAX_KEPT = 500; // as many as the ground station keeps
export const BANNER_MAX_SEVERITY = 2; // MAV_SEVERITY_CRITICAL and above (0 emergency)
export const SPEAK_MAX_SEVERITY = 4; // MAV_SEVERITY_WARNING and above

/** MAV_SEVERITY -> the class that colours it (style.css .sev-*). */
export function severityClass(severity: number): "emergency" | "error" | "warning" | "notice" | "info" | "debug" {
  if (severity <= 2) return "emergency";
  if (severity === 3) return "error";
  if (severity === 4) return "warning";
  if (severity === 5) return "notice";
  if (severity === 6) return "info";
  return "debug";
}

/** Severity filter choices: show this severity and the more severe ones. */
export const SEVERITY_FILTERS: readonly { value: number; label: string }[] = [
  { value: 7, label: "all (debug and up)" },
  { value: 6, label: "info and up" },
  { value: 4, label: "warnings and up" },
  { value: 3, label: "errors and up" },
  { value: 2, label: "critical only" },
];

export function matches(m: VehicleMessage, maxSeverity: number, text: string): boolean {
  const q = text.trim().toLowerCase();
  return m.severity <= maxSeverity && (!q || m.text.toLowerCase().includes(q));
}

/** Local wall-clock time of a message, HH:MM:SS. */
export function messageTime(m: Pick<VehicleMessage, "time_unix_s">): string {
  const d = new Date(m.time_unix_s * 1000);
  const pad = (n: number) => String(n).padStart(2, "0");
  return `${pad(d.getHours())}:${pad(d.getMinutes())}:${pad(d.getSeconds())}`;
}

export class MessageLog {
  private readonly byOrder: VehicleMessage[] = [];
  private spokenUpTo: number;
  /** Alerts up to this time (the ground station's clock, time_unix_s) were dismissed: a time,
   * not a seq, so it survives a reload and a ground-station restart (seq starts again). */
  dismissedUpTo: number;

  /** ``spokenUpTo``: messages up to this seq were there before the page (never spoken). */
  constructor(spokenUpTo = 0, dismissedUpTo = 0) {
    this.spokenUpTo = spokenUpTo;
    this.dismissedUpTo = dismissedUpTo;
  }

  get latestSeq(): number {
    return this.byOrder.length ? this.byOrder[this.byOrder.length - 1].seq : 0;
  }

  /** Merge messages (any order, duplicates ignored); returns the new ones, oldest first. */
  add(msgs: readonly VehicleMessage[]): VehicleMessage[] {
    const known = new Set(this.byOrder.map((m) => m.seq));
    const fresh = msgs.filter((m) => !known.has(m.seq)).sort((a, b) => a.seq - b.seq);
    if (!fresh.length) return [];
    this.byOrder.push(...fresh);
    this.byOrder.sort((a, b) => a.seq - b.seq);
    if (this.byOrder.length > MAX_KEPT) this.byOrder.splice(0, this.byOrder.length - MAX_KEPT);
    return fresh;
  }

  /** Whether messages before ``frame`` are missing: the frame's oldest is past what we have. */
  gapBefore(frame: readonly VehicleMessage[], frameSeq: number): boolean {
    if (frameSeq <= this.latestSeq) return false;
    const oldest = frame.length ? Math.min(...frame.map((m) => m.seq)) : frameSeq + 1;
    return oldest > this.latestSeq + 1;
  }

  /** Newest first, as the console lists them. */
  shown(maxSeverity: number, text: string): VehicleMessage[] {
    return this.byOrder.filter((m) => matches(m, maxSeverity, text)).reverse();
  }

  /** The critical-and-above messages not dismissed, newest first (the banner shows them). */
  alerts(): VehicleMessage[] {
    return this.byOrder.filter((m) => m.severity <= BANNER_MAX_SEVERITY && m.time_unix_s > this.dismissedUpTo).reverse();
  }

  /** Dismiss the alerts shown; returns the new ``dismissedUpTo`` (to keep across reloads). */
  dismissAlerts(): number {
    for (const m of this.alerts()) this.dismissedUpTo = Math.max(this.dismissedUpTo, m.time_unix_s);
    return this.dismissedUpTo;
  }

  /** The messages to speak now (warnings and above, each once, none from before the page). */
  toSpeak(): VehicleMessage[] {
    const out = this.byOrder.filter((m) => m.seq > this.spokenUpTo && m.severity <= SPEAK_MAX_SEVERITY);
    this.spokenUpTo = Math.max(this.spokenUpTo, this.latestSeq);
    return out;
  }
}
