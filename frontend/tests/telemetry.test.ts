import { describe, expect, it } from "vitest";
import { FlightClock } from "../src/app";
import { backoffMs, linkVerdict, TelemetryStream } from "../src/telemetry";
import type { VehicleState } from "../src/types";

const state = (over: Partial<VehicleState> = {}): VehicleState => ({
  time_s: 1, boot_time_ms: 1000, link: { state: "connected", url: "udpin://127.0.0.1:1", last_heartbeat_s: 0.1, autopilot: "PX4" },
  mode: "HOLD", armed: false, landed: true, position_m: [0, 0, 0], velocity_m_s: [0, 0, 0], quat_wxyz: [1, 0, 0, 0],
  euler_deg: [0, 0, 0], angular_velocity_rad_s: [0, 0, 0], battery: {}, rotors: [], arms: [], total_power_w: null,
  setpoint: null, wrench: null, efficiency: null, tracking: null, recording: { active: false, state: "idle" },
  executor: { state: "idle", progress: 0, elapsed_s: 0, duration_s: 0, message: "" }, not_reported: [], messages_seq: 0, ...over,
});

describe("linkVerdict", () => {
  it("test_verdict_socket_closed_is_unreachable", () => {
    expect(linkVerdict("closed", state())).toMatchObject({ ok: false, reason: expect.stringMatching(/unreachable/) });
  });
  it("test_verdict_stale_stream_reported", () => {
    expect(linkVerdict("stale", state())).toMatchObject({ ok: false, reason: expect.stringMatching(/Telemetry stopped/) });
  });
  it("test_verdict_vehicle_link_lost_names_heartbeat", () => {
    const s = state({ link: { state: "lost", url: "udpin://x", last_heartbeat_s: 4.26, autopilot: null } });
    expect(linkVerdict("open", s)).toEqual({ ok: false, reason: "Vehicle link lost: last heartbeat 4.3 s ago (udpin://x)." });
  });
  it("test_verdict_first_connect_grace_then_unreachable", () => {
    expect(linkVerdict("connecting", null, 500)).toEqual({ ok: true });
    expect(linkVerdict("open", null, 500)).toEqual({ ok: true });
    expect(linkVerdict("closed", null, 500)).toMatchObject({ ok: false }); // refused at once: say so
    expect(linkVerdict("connecting", null, 5000)).toMatchObject({ ok: false, reason: expect.stringMatching(/unreachable/) });
    expect(linkVerdict("open", null, 5000)).toMatchObject({ ok: false, reason: expect.stringMatching(/first telemetry/) });
  });
  it("test_verdict_connected_ok", () => {
    expect(linkVerdict("open", state())).toEqual({ ok: true });
  });
});

describe("TelemetryStream", () => {
  it("test_stream_frames_dispatched_and_bad_json_ignored", () => {
    let now = 0;
    const ts = new TelemetryStream({ url: "ws://x", now: () => now });
    const got: number[] = [];
    ts.onFrame((s) => got.push(s.time_s));
    ts.handleFrame(JSON.stringify(state({ time_s: 3 })));
    ts.handleFrame("{not json");
    expect(got).toEqual([3]);
    expect(ts.frames).toBe(1);
    expect(ts.lastError).toMatch(/not JSON/);
  });
  it("test_stream_goes_stale_then_recovers", () => {
    let now = 0;
    const ts = new TelemetryStream({ url: "ws://x", now: () => now });
    const states: string[] = [];
    ts.onState((s) => states.push(s));
    (ts as unknown as { state: string }).state = "open";
    ts.handleFrame(JSON.stringify(state()));
    now = 2500;
    ts.checkStale(2000);
    expect(ts.state).toBe("stale");
    ts.handleFrame(JSON.stringify(state()));
    expect(states).toEqual(["stale", "open"]);
  });
  it("test_backoff_doubles_and_caps", () => {
    expect([0, 1, 2, 3, 10].map((a) => backoffMs(a, 5000))).toEqual([500, 1000, 2000, 4000, 5000]);
  });
});

describe("FlightClock", () => {
  it("test_clock_is_the_ground_stations_flight_time_null_when_disarmed", () => {
    const c = new FlightClock();
    expect(c.update({ armed: false, flight_time_s: 5 })).toBeNull();
    expect(c.update({ armed: true, flight_time_s: 62.5 })).toBe(62.5);
    // a reloaded page gets the same figure at once: nothing is counted in the browser
    expect(new FlightClock().update({ armed: true, flight_time_s: 62.5 })).toBe(62.5);
    expect(c.update({ armed: true, flight_time_s: null })).toBeNull();
  });
});
