// Trajectory validation issues (422 from POST /api/trajectories) as lines a person reads,
// grouped by kind (the field and the limit broken, as the server's IssueCollector counts them)
// with a count and where the kind first occurs; times without float noise.

import { fmtTrim } from "./format";
import type { TrajectoryIssue } from "./types";

export function formatIssue(issue: TrajectoryIssue): string {
  const at = issue.t_s != null && Number.isFinite(issue.t_s) ? ` (t = ${fmtTrim(issue.t_s)} s)` : "";
  const where = issue.index == null ? "File" : `Sample ${issue.index}${at}`;
  const field = issue.field ? `, ${issue.field}` : "";
  const limit = issue.limit ? ` (limit: ${issue.limit})` : "";
  return `${where}${field}: ${issue.message}${limit}`;
}

/** Names of the limit kinds the validation checks (core/voliro_core/trajectory/validation.py);
 * other kinds are named by their field. */
const EXCEEDED: Record<string, string> = {
  tilt_rate: "tilt rate exceeded",
  velocity: "speed exceeded",
  acceleration: "acceleration exceeded",
  angular_velocity: "angular rate exceeded",
  wrench: "force/torque envelope exceeded",
  position: "outside the geofence",
  samples: "samples not finite",
};
const FIELD_NAMES: Record<string, string> = { t: "time", quat_wxyz: "quaternion", euler_deg: "Euler angles" };

// the server's summary of a capped kind (voliro_core.trajectory.issues.IssueCollector.issues)
const OVERFLOW = /^(\d+) more problems of this kind not listed \((\d+) in total\)$/;

export interface IssueKind {
  field: string;
  limit: string | null;
  label: string;
  /** Problems of this kind, including those the server counted but did not list. */
  count: number;
  /** The earliest sample's time and index (null when only file-level). */
  firstT: number | null;
  firstIndex: number | null;
  /** One line per listed problem, by sample; the server's overflow note last. */
  lines: string[];
}

export function kindLabel(field: string, limit: string | null): string {
  if (limit != null && field in EXCEEDED) return EXCEEDED[field];
  return FIELD_NAMES[field] ?? (field ? field.replace(/_/g, " ") : "file");
}

/** Issues grouped by kind (field + limit), in the order each kind first appears by sample
 * (file-level first). */
export function groupIssuesByKind(issues: TrajectoryIssue[]): IssueKind[] {
  const kinds = new Map<string, { kind: IssueKind; listed: TrajectoryIssue[]; overflow: string | null }>();
  for (const issue of issues) {
    const key = JSON.stringify([issue.field, issue.limit]);
    let k = kinds.get(key);
    if (!k) {
      k = { kind: { field: issue.field, limit: issue.limit, label: kindLabel(issue.field, issue.limit), count: 0,
        firstT: null, firstIndex: null, lines: [] }, listed: [], overflow: null };
      kinds.set(key, k);
    }
    const m = issue.index == null ? OVERFLOW.exec(issue.message) : null;
    if (m) { k.overflow = `…and ${m[1]} more of this kind not listed`; k.kind.count = Number(m[2]); continue; }
    k.listed.push(issue);
  }
  const order = (i: TrajectoryIssue) => (i.index == null ? -1 : i.index);
  const out = [...kinds.values()].map(({ kind, listed, overflow }) => {
    listed.sort((a, b) => order(a) - order(b) || (a.t_s ?? 0) - (b.t_s ?? 0));
    const first = listed.find((i) => i.index != null);
    kind.firstIndex = first?.index ?? null;
    const timed = listed.filter((i) => i.t_s != null && Number.isFinite(i.t_s)).map((i) => i.t_s as number);
    kind.firstT = timed.length ? Math.min(...timed) : null;
    kind.count = Math.max(kind.count, listed.length);
    kind.lines = [...listed.map(formatIssue), ...(overflow ? [overflow] : [])];
    return kind;
  });
  const rank = (k: IssueKind) => (k.firstIndex == null ? -1 : k.firstIndex);
  return out.sort((a, b) => rank(a) - rank(b));
}

/** The heading of a kind: "tilt rate exceeded × 6 — first at t = 2.756 s (limit: ...)". */
export function kindSummary(k: IssueKind): string {
  const where = k.firstT != null ? ` — first at t = ${fmtTrim(k.firstT)} s`
    : k.firstIndex != null ? ` — first at sample ${k.firstIndex}` : "";
  const limit = k.limit ? ` (limit: ${k.limit})` : "";
  return `${k.label} × ${k.count}${where}${limit}`;
}

/** A one-line summary: "3 problems in 2 samples". */
export function summarizeIssues(issues: TrajectoryIssue[]): string {
  const samples = new Set(issues.filter((i) => i.index != null).map((i) => i.index)).size;
  const fileLevel = issues.some((i) => i.index == null);
  const n = issues.length;
  const parts = [`${n} problem${n === 1 ? "" : "s"}`];
  if (samples > 0) parts.push(`in ${samples} sample${samples === 1 ? "" : "s"}`);
  if (fileLevel) parts.push(samples > 0 ? "and the file as a whole" : "in the file as a whole");
  return parts.join(" ");
}

const FORMATS: Record<string, "csv" | "json" | "yaml"> = { csv: "csv", json: "json", yaml: "yaml", yml: "yaml" };
export const MAX_UPLOAD_BYTES = 5 * 1024 * 1024;

/** Client-side check before upload: the server re-checks everything; this only saves a round trip. */
export function checkUploadFile(name: string, sizeBytes: number): string | null {
  const ext = name.includes(".") ? name.split(".").pop()!.toLowerCase() : "";
  if (!(ext in FORMATS)) return `${name}: unsupported file type ".${ext}"; use .csv, .json, .yaml or .yml.`;
  if (sizeBytes > MAX_UPLOAD_BYTES) return `${name}: ${(sizeBytes / 1048576).toFixed(1)} MB is over the 5 MB limit.`;
  if (sizeBytes === 0) return `${name}: the file is empty.`;
  return null;
}
