// Trajectory validation issues (422 from POST /api/trajectories) as lines a person reads:
// one line per issue, grouped by sample, file-level issues first, the broken limit named.

import type { TrajectoryIssue } from "./types";

export function formatIssue(issue: TrajectoryIssue): string {
  const at = issue.t_s != null && Number.isFinite(issue.t_s) ? ` (t = ${issue.t_s} s)` : "";
  const where = issue.index == null ? "File" : `Sample ${issue.index}${at}`;
  const field = issue.field ? `, ${issue.field}` : "";
  const limit = issue.limit ? ` (limit: ${issue.limit})` : "";
  return `${where}${field}: ${issue.message}${limit}`;
}

export interface IssueGroup {
  index: number | null;
  lines: string[];
}

/** Issues grouped by sample index (file-level first, then ascending), each group's lines formatted. */
export function groupIssues(issues: TrajectoryIssue[]): IssueGroup[] {
  const groups = new Map<number | null, string[]>();
  for (const issue of issues) {
    const lines = groups.get(issue.index) ?? [];
    lines.push(formatIssue(issue));
    groups.set(issue.index, lines);
  }
  return [...groups.entries()]
    .sort(([a], [b]) => (a == null ? -1 : b == null ? 1 : a - b))
    .map(([index, lines]) => ({ index, lines }));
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
