import { describe, expect, it } from "vitest";
import { fmtMetres, MARGIN, MIN_HALF_SPAN_M, mapView, niceLength, toPx, Track } from "../src/localmap";

describe("local map maths", () => {
  it("test_map_view_shows_home_and_the_vehicle_with_a_minimum_span", () => {
    const v = mapView([{ e: 1, n: 1 }]);
    expect(v.halfSpanM).toBe(MIN_HALF_SPAN_M);
    expect(v.ce).toBe(0.5);
    const far = mapView([{ e: 40, n: -10 }]);
    expect(far.halfSpanM).toBeCloseTo((MARGIN * 40) / 2, 9);
    expect(far.ce).toBe(20);
    expect(far.cn).toBe(-5);
  });
  it("test_to_px_puts_north_up_and_east_right", () => {
    const v = { ce: 0, cn: 0, halfSpanM: 10 };
    expect(toPx({ e: 0, n: 0 }, v, 200)).toEqual({ x: 100, y: 100 });
    expect(toPx({ e: 10, n: 0 }, v, 200)).toEqual({ x: 200, y: 100 });
    expect(toPx({ e: 0, n: 10 }, v, 200)).toEqual({ x: 100, y: 0 });
  });
  it("test_every_point_lands_inside_the_picture", () => {
    const pts = [{ e: -3, n: 7 }, { e: 12, n: -4 }, { e: 0.5, n: 0.5 }];
    const v = mapView(pts);
    for (const p of [...pts, { e: 0, n: 0 }]) {
      const q = toPx(p, v, 240);
      expect(q.x).toBeGreaterThanOrEqual(0); expect(q.x).toBeLessThanOrEqual(240);
      expect(q.y).toBeGreaterThanOrEqual(0); expect(q.y).toBeLessThanOrEqual(240);
    }
  });
  it("test_scale_bar_is_the_longest_1_2_5_length_that_fits", () => {
    expect(niceLength(4.2)).toBe(2);
    expect(niceLength(5)).toBe(5);
    expect(niceLength(9.99)).toBe(5);
    expect(niceLength(130)).toBe(100);
    expect(niceLength(0.3)).toBeCloseTo(0.2, 12);
    expect(niceLength(0)).toBe(0);
    expect(fmtMetres(2)).toBe("2 m");
    expect(fmtMetres(2000)).toBe("2 km");
    expect(fmtMetres(0.5)).toBe("50 cm");
  });
  it("test_track_keeps_points_a_step_apart_and_the_last_n", () => {
    const t = new Track(0.5, 3);
    expect(t.push({ e: 0, n: 0 })).toBe(true);
    expect(t.push({ e: 0.1, n: 0 })).toBe(false);
    for (let k = 1; k <= 4; k++) t.push({ e: k, n: 0 });
    expect(t.points.map((p) => p.e)).toEqual([2, 3, 4]);
  });
});
