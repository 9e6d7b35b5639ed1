import { describe, expect, it } from "vitest";
import { eulerZyxDeg, headingDiff, headingLabel, headingTicks, horizonTransform, hudAngles, hudAnglesOfQuat, wrap360 } from "../src/attitude";

// Generated with the project's own Python (voliro_core): q_enu = frames.quat_ned_frd_to_enu_flu(
// so3.quat_from_euler_zyx(roll, pitch, yaw) in NED/FRD), euler_enu = so3.quat_to_euler_zyx(q_enu)
// in degrees (what VehicleState.euler_deg carries). The HUD must read back the NED/FRD angles
// (MAVLink ATTITUDE's, a pilot's): roll right wing down, pitch nose up, heading from north.
const CASES = [
  { ned: [10, 5, 30], q: [0.860007948, 0.097133949, 0.005904645, 0.500915622], enu: [10, -5, 60] },
  { ned: [-20, 15, 200], q: [0.541463443, -0.204044837, 0.067297986, -0.812806266], enu: [-20, -15, -110] },
  { ned: [0, -40, 359], q: [0.658639264, -0.243946021, 0.239725087, 0.670236184], enu: [0, 40, 91] },
  { ned: [45, 0, 90], q: [0.923879533, 0.382683432, 0, 0], enu: [45, 0, 0] },
  { ned: [5, -8, 190], q: [0.63828064, 0.081355402, 0.011462927, -0.765406901], enu: [5, 8, -100] },
];

describe("attitude maths", () => {
  it("test_euler_zyx_matches_voliro_core_quat_to_euler_zyx", () => {
    for (const c of CASES) {
      const e = eulerZyxDeg(c.q);
      e.forEach((v, i) => expect(v).toBeCloseTo(c.enu[i], 5));
    }
  });
  it("test_hud_angles_of_enu_euler_are_the_ned_frd_roll_pitch_heading", () => {
    for (const c of CASES) {
      const a = hudAngles(c.enu);
      expect(a.rollDeg).toBeCloseTo(c.ned[0], 6);
      expect(a.pitchDeg).toBeCloseTo(c.ned[1], 6);
      expect(a.headingDeg).toBeCloseTo(c.ned[2], 6);
      const b = hudAnglesOfQuat(c.q); // the setpoint's path: from its quaternion
      expect(b.headingDeg).toBeCloseTo(c.ned[2], 4);
      expect(b.pitchDeg).toBeCloseTo(c.ned[1], 4);
    }
  });
  it("test_heading_wraps_to_0_360_and_differences_take_the_short_way", () => {
    expect(wrap360(-10)).toBe(350);
    expect(wrap360(360)).toBe(0);
    expect(Object.is(wrap360(-0), -0)).toBe(false);
    expect(headingDiff(350, 10)).toBe(20);
    expect(headingDiff(10, 350)).toBe(-20);
    expect(headingDiff(0, 180)).toBe(180);
  });
  it("test_horizon_turns_against_roll_and_drops_as_nose_rises", () => {
    expect(horizonTransform({ rollDeg: 20, pitchDeg: 10, headingDeg: 0 }, 1.5)).toBe("rotate(-20.00) translate(0 15.00)");
    expect(horizonTransform({ rollDeg: 0, pitchDeg: 0, headingDeg: 0 }, 1.5)).toBe("rotate(0.00) translate(0 0.00)");
  });
  it("test_heading_tape_ticks_centred_on_heading_with_compass_names", () => {
    const ticks = headingTicks(355, 20, 10, 2);
    expect(ticks.map((t) => t.deg)).toEqual([340, 350, 0, 10]);
    expect(ticks.map((t) => t.x)).toEqual([-30, -10, 10, 30]);
    expect(headingLabel(0)).toBe("N");
    expect(headingLabel(270)).toBe("W");
    expect(headingLabel(120)).toBe("120");
  });
});
