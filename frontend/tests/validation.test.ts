import { describe, expect, it } from "vitest";
import { checkUploadFile, formatIssue, groupIssues, summarizeIssues } from "../src/validation";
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
  it("test_group_file_first_then_ascending_samples", () => {
    const g = groupIssues([issue(7, "x", "a"), issue(null, "t", "b"), issue(2, "vx", "c"), issue(7, "y", "d")]);
    expect(g.map((x) => x.index)).toEqual([null, 2, 7]);
    expect(g[2].lines).toEqual(["Sample 7, x: a", "Sample 7, y: d"]);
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
