import { describe, expect, it } from "vitest";
import { lttbIndices, pick, strideIndices } from "../src/downsample";

describe("lttbIndices", () => {
  it("test_lttb_short_series_kept_whole", () => {
    expect(lttbIndices([0, 1, 2], [1, 2, 3], 10)).toEqual([0, 1, 2]);
  });
  it("test_lttb_keeps_ends_count_and_spike", () => {
    const n = 10_000;
    const x = Array.from({ length: n }, (_, i) => i);
    const y = x.map((i) => (i === 4321 ? 100 : Math.sin(i / 500)));
    const idx = lttbIndices(x, y, 500);
    expect(idx).toHaveLength(500);
    expect(idx[0]).toBe(0);
    expect(idx[idx.length - 1]).toBe(n - 1);
    expect(idx).toContain(4321); // the spike survives
    for (let i = 1; i < idx.length; i++) expect(idx[i]).toBeGreaterThan(idx[i - 1]);
  });
  it("test_lttb_nulls_do_not_break_choice", () => {
    const x = Array.from({ length: 100 }, (_, i) => i);
    const y = x.map((i) => (i % 3 ? null : i));
    expect(lttbIndices(x, y, 20)).toHaveLength(20);
  });
});

describe("strideIndices / pick", () => {
  it("test_stride_includes_first_and_last", () => {
    expect(strideIndices(11, 3)).toEqual([0, 5, 10]);
    expect(strideIndices(2, 5)).toEqual([0, 1]);
  });
  it("test_pick_selects_rows", () => {
    expect(pick(["a", "b", "c"], [0, 2])).toEqual(["a", "c"]);
  });
});
