import { describe, expect, it } from "vitest";
import { azEl, colormap, finiteRange, nearestGrid } from "../src/plots";

describe("az/el map math", () => {
  it("test_azel_axes", () => {
    expect(azEl([1, 0, 0])).toEqual([0, 0]);
    expect(azEl([0, 2, 0])[0]).toBeCloseTo(90);
    expect(azEl([0, 0, -3])[1]).toBeCloseTo(-90);
  });
  it("test_nearest_grid_picks_closest_direction", () => {
    const dirs: [number, number, number][] = [[0, 0, 1], [0, 0, -1], [1, 0, 0], [-1, 0, 0]];
    const g = nearestGrid(dirs, 8, 4);
    expect(g[0]).toBe(0);              // top row: up
    expect(g[3 * 8]).toBe(1);          // bottom row: down
    // middle rows around azimuth 0 (columns 3, 4) face +x
    expect(g[1 * 8 + 4]).toBe(2);
    expect(g[1 * 8 + 0]).toBe(3);      // azimuth -180 faces -x
  });
  it("test_range_ignores_nonfinite_and_clips", () => {
    expect(finiteRange([1, Infinity, null, 5, 1e9], false, 100)).toEqual([1, 100]);
    expect(finiteRange([0, 2, 8], true)).toEqual([2, 8]); // log scale drops <= 0
    expect(finiteRange([], false)).toEqual([0, 1]);
  });
  it("test_colormap_ends_and_clamping", () => {
    expect(colormap(0)).toEqual([68, 1, 84]);
    expect(colormap(1)).toEqual([253, 231, 37]);
    expect(colormap(5)).toEqual(colormap(1));
    expect(colormap(Number.NaN)).toEqual(colormap(0));
  });
});
