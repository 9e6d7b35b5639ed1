import { describe, expect, it } from "vitest";
import { rejectedLine, STALE_TITLE, staleMark, staleTiles } from "../src/stale";

describe("staleTiles", () => {
  it("test_stale_nothing_stale_marks_no_tile", () => {
    expect(staleTiles({ stale: [] }).size).toBe(0);
    expect(staleTiles({}).size).toBe(0);
  });
  it("test_stale_attitude_fields_mark_attitude_and_tracking_not_position", () => {
    // what the tracker lists after a rejected ATTITUDE_QUATERNION (decode.STALE_FIELDS)
    const tiles = staleTiles({ stale: ["angular_velocity_rad_s", "euler_deg", "quat_wxyz", "tracking"] });
    expect([...tiles].sort()).toEqual(["attErr", "attitude", "posErr"]);
  });
  it("test_stale_position_marks_position_velocity_and_tracking", () => {
    const tiles = staleTiles({ stale: ["position_m", "tracking", "velocity_m_s"] });
    expect([...tiles].sort()).toEqual(["attErr", "posErr", "position", "velocity"]);
  });
  it("test_stale_esc_status_marks_rotors_power_and_both_efficiencies", () => {
    const tiles = staleTiles({ stale: ["rotors", "total_power_w"] });
    expect([...tiles].sort()).toEqual(["etaF", "etaP", "power", "rotors"]);
  });
  it("test_stale_tilt_array_marks_tilts_and_force_efficiency", () => {
    expect([...staleTiles({ stale: ["arms"] })].sort()).toEqual(["etaF", "tilts"]);
  });
  it("test_stale_setpoint_and_wrench_mark_only_their_tiles", () => {
    expect([...staleTiles({ stale: ["setpoint", "wrench"] })]).toEqual(["setpoint"]);
  });
});

describe("staleMark", () => {
  it("test_mark_stale_has_class_and_explanation", () => {
    expect(staleMark(true)).toEqual({ stale: true, title: STALE_TITLE });
    expect(STALE_TITLE).toBe("last good value; newer messages rejected as implausible");
  });
  it("test_mark_fresh_has_neither", () => {
    expect(staleMark(false)).toEqual({ stale: false, title: null });
  });
});

describe("rejectedLine", () => {
  it("test_rejected_empty_or_absent_map_gives_no_line", () => {
    expect(rejectedLine({})).toBe("");
    expect(rejectedLine(undefined)).toBe("");
  });
  it("test_rejected_counts_listed_by_message_type", () => {
    expect(rejectedLine({ LOCAL_POSITION_NED: 5, ATTITUDE_QUATERNION: 3, ESC_STATUS: 1 }))
      .toBe("Rejected telemetry: ATTITUDE_QUATERNION 3, ESC_STATUS 1, LOCAL_POSITION_NED 5.");
  });
});
