import { describe, expect, it } from "vitest";
import { SeriesRing } from "../src/ringbuffer";

describe("SeriesRing", () => {
  it("test_ring_under_capacity_returns_in_order", () => {
    const r = new SeriesRing(4, 1);
    r.push(0, [10]); r.push(1, [11]);
    expect(r.toColumns()).toEqual([[0, 1], [10, 11]]);
  });
  it("test_ring_over_capacity_drops_oldest", () => {
    const r = new SeriesRing(3, 2);
    for (let i = 0; i < 5; i++) r.push(i, [i, -i]);
    expect(r.length).toBe(3);
    expect(r.toColumns()).toEqual([[2, 3, 4], [2, 3, 4], [-2, -3, -4]]);
  });
  it("test_ring_missing_values_read_as_null", () => {
    const r = new SeriesRing(2, 2);
    r.push(0, [null, Number.NaN]);
    expect(r.toColumns()).toEqual([[0], [null], [null]]);
  });
  it("test_ring_time_going_back_restarts", () => {
    const r = new SeriesRing(5, 1);
    r.push(5, [1]); r.push(6, [2]); r.push(0.1, [3]);
    expect(r.toColumns()).toEqual([[0.1], [3]]);
  });
  it("test_ring_same_time_replaces_last", () => {
    const r = new SeriesRing(4, 1);
    r.push(1, [1]); r.push(2, [2]); r.push(2, [3]); r.push(2, [4]);
    expect(r.toColumns()).toEqual([[1, 2], [1, 4]]);
  });
  it("test_ring_same_time_at_wraparound_keeps_order", () => {
    const r = new SeriesRing(2, 1);
    r.push(1, [1]); r.push(2, [2]); r.push(3, [3]); r.push(3, [30]);
    expect(r.toColumns()).toEqual([[2, 3], [2, 30]]);
  });
  it("test_ring_wrong_width_throws", () => {
    expect(() => new SeriesRing(3, 2).push(0, [1])).toThrow(/expected 2 values/);
    expect(() => new SeriesRing(0, 1)).toThrow(/capacity/);
  });
});
