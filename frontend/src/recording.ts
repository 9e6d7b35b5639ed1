// The header's recording pill from the state's `recording` (docs/api.md RecordingState): "● REC"
// while recording, "REC ERROR" (with the write error and the file) after a recording ended on
// a write error such as a full disk, hidden otherwise.

import type { VehicleState } from "./types";

export type RecordingState = VehicleState["recording"];

export interface RecordingPill {
  hidden: boolean;
  text: string;
  className: string;
  title: string;
}

export function recordingPill(rec: RecordingState | null | undefined): RecordingPill {
  if (rec?.active) {
    return { hidden: false, text: "● REC", className: "pill rec", title: `recording flight ${rec.flight_id ?? ""}` };
  }
  if (rec?.state === "error") {
    const where = rec.path ?? rec.flight_id ?? "the flight file";
    return {
      hidden: false,
      text: "REC ERROR",
      className: "pill bad",
      title: `recording stopped: ${rec.error ?? "write error"} (${where}); what was written is kept`,
    };
  }
  return { hidden: true, text: "● REC", className: "pill rec", title: "" };
}

export type LinkGap = NonNullable<import("./types").FlightReport["link_gaps"]>[number];

/** The report's link gaps in one line: "none", or "2: at 12.3 s for 1.8 s, at 40.0 s for 31.0 s
 * (until the end)". Metrics are not interpolated across them (docs/api.md FlightReport). */
export function linkGapsText(gaps: LinkGap[] | null | undefined): string {
  if (!gaps?.length) return "none";
  const parts = gaps.map((g) => `at ${g.start_s.toFixed(1)} s for ${g.duration_s.toFixed(1)} s${g.until_end ? " (until the end)" : ""}`);
  return `${gaps.length}: ${parts.join(", ")}`;
}
