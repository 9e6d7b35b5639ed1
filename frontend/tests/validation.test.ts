import { describe, expect, it } from "vitest";
import { checkUploadFile, formatIssue, groupIssuesByKind, kindLabel, kindSummary, summarizeIssues } from "../src/validation";
import type { TrajectoryIssue } from "../src/types";

const issue = (index: number | null, field: string, message: string, limit: string | null = null): TrajectoryIssue => ({ index, field, message, limit });

describe("trajectory issue formatting", () => {
  it("test_format_sample_issue_names_sample_field_limit", () => {
    expect(formatIssue(issue(12, "qw", "quaternion norm 1.3 is not 1", "|q| = 1 +- 1e-3")))
      .toBe("Sample 12, qw: quaternion norm 1.3 is not 1 (limit: |q| = 1 +- 1e-3)");
  });
  it("test_format_sample_time_shown_when_known", () => {
    expect(formatIssue({ ...issue(3, "t", "time does not increase"), t_s: 1.5 })).toBe("Sample 3 (t = 1.5 s), t: time does not increase");
  });
  it("test_format_file_issue_without_limit", () => {
    expect(formatIssue(issue(null, "", "no samples"))).toBe("File: no samples");
  });
  it("test_format_time_without_float_noise", () => {
    expect(formatIssue({ ...issue(4, "tilt_rate", "arm 1 ...", "x"), t_s: 2.7560000000000002 })).toBe("Sample 4 (t = 2.756 s), tilt_rate: arm 1 ... (limit: x)");
  });
  it("test_group_by_kind_counts_and_names_the_first_time", () => {
    const lim = "0.9 x tilt_rate_limit_rad_s = 2.7 rad/s";
    const tilt = (index: number, arm: number, t: number): TrajectoryIssue => ({ ...issue(index, "tilt_rate", `arm ${arm} would need ...`, lim), t_s: t });
    const issues = [...[1, 2, 3, 4, 5, 6].map((a) => tilt(2, a, 2.7560000000000002 + a * 0.004)),
      { ...issue(1, "velocity", "speed 9 m/s exceeds 2 m/s", "max_speed_m_s = 2"), t_s: 1.25 }, issue(null, "header", "missing column 'qw'")];
    const kinds = groupIssuesByKind(issues);
    expect(kinds.map((k) => k.field)).toEqual(["header", "velocity", "tilt_rate"]); // file-level, then by first sample
    const t = kinds[2];
    expect(t.count).toBe(6);
    expect(t.lines).toHaveLength(6);
    expect(kindSummary(t)).toBe(`tilt rate exceeded × 6 — first at t = 2.76 s (limit: ${lim})`);
    expect(kindSummary(kinds[1])).toBe("speed exceeded × 1 — first at t = 1.25 s (limit: max_speed_m_s = 2)");
    expect(kindSummary(kinds[0])).toBe("header × 1");
  });
  it("test_group_counts_the_servers_unlisted_problems", () => {
    const lim = "geofence x in [-5, 5] m";
    const kinds = groupIssuesByKind([{ ...issue(3, "position", "x = 6 m is outside", lim), t_s: 3 },
      issue(null, "position", "12 more problems of this kind not listed (13 in total)", lim)]);
    expect(kinds).toHaveLength(1);
    expect(kinds[0].count).toBe(13);
    expect(kinds[0].lines[1]).toBe("…and 12 more of this kind not listed");
    expect(kindSummary(kinds[0])).toMatch(/^outside the geofence × 13 — first at t = 3 s/);
  });
  it("test_kind_without_limit_named_by_field_and_first_sample", () => {
    expect(kindLabel("quat_wxyz", "unit quaternion")).toBe("quaternion");
    expect(kindLabel("angular_velocity", "max_angular_rate_rad_s = 3")).toBe("angular rate exceeded");
    const kinds = groupIssuesByKind([issue(7, "t", "time goes back", "strictly increasing time"), issue(2, "t", "time goes back", "strictly increasing time")]);
    expect(kindSummary(kinds[0])).toBe("time × 2 — first at sample 2 (limit: strictly increasing time)");
    expect(kinds[0].lines[0]).toMatch(/^Sample 2/);
  });
  it("test_summary_counts_problems_and_samples", () => {
    expect(summarizeIssues([issue(1, "x", "a"), issue(1, "y", "b"), issue(4, "x", "c")])).toBe("3 problems in 2 samples");
    expect(summarizeIssues([issue(null, "t", "a")])).toBe("1 problem in the file as a whole");
  });
});

describe("checkUploadFile", () => {
  it("test_upload_check_accepts_known_formats", () => {
    for (const n of ["a.csv", "b.JSON", "c.yaml", "d.yml"]) expect(checkUploadFile(n, 10)).toBeNull();
  });
  it("test_upload_check_rejects_type_size_empty", () => {
    expect(checkUploadFile("a.txt", 10)).toMatch(/unsupported file type ".txt"/);
    expect(checkUploadFile("a.csv", 6 * 1024 * 1024)).toMatch(/over the 5 MB limit/);
    expect(checkUploadFile("a.csv", 0)).toMatch(/empty/);
  });
});
