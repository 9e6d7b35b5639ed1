import { describe, expect, it } from "vitest";
import { FpsMeter, FrameThrottle, RateGate } from "../src/throttle";

describe("FrameThrottle", () => {
  it("test_throttle_many_requests_one_draw_per_frame", () => {
    const queued: (() => void)[] = [];
    let draws = 0;
    const t = new FrameThrottle(() => { draws++; }, (cb) => queued.push(cb));
    for (let i = 0; i < 50; i++) t.request(); // 50 telemetry frames within one display frame
    expect(queued).toHaveLength(1);
    queued.shift()!();
    expect(draws).toBe(1);
    t.request();
    expect(queued).toHaveLength(1);
    queued.shift()!();
    expect(draws).toBe(2);
    expect(t.frames).toBe(2);
  });
});

describe("RateGate", () => {
  it("test_gate_opens_once_per_interval", () => {
    let now = 0;
    const g = new RateGate(100, () => now);
    expect(g.ready()).toBe(true);
    now = 50; expect(g.ready()).toBe(false);
    now = 100; expect(g.ready()).toBe(true);
    now = 150; expect(g.ready()).toBe(false);
  });
});

describe("FpsMeter", () => {
  it("test_fps_60hz_stamps_reads_60", () => {
    const m = new FpsMeter(1000);
    for (let i = 0; i <= 120; i++) m.tick(i * (1000 / 60));
    expect(m.fps).toBeCloseTo(60, 5);
  });
  it("test_fps_single_stamp_reads_zero", () => {
    const m = new FpsMeter();
    m.tick(5);
    expect(m.fps).toBe(0);
  });
});
