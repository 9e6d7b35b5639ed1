import { describe, expect, it } from "vitest";
import { fmtBytes, fmtDeg, fmtDuration, fmtEnergy, fmtNum, fmtPercent, fmtPower, fmtTrim, NOT_REPORTED } from "../src/format";
import { checkParamInput } from "../src/params";

describe("units formatting", () => {
  it("test_num_null_is_not_reported", () => {
    expect(fmtNum(null)).toBe(NOT_REPORTED);
    expect(fmtNum(Number.NaN)).toBe(NOT_REPORTED);
    expect(fmtNum(1.234, 1, "m")).toBe("1.2 m");
  });
  it("test_trim_drops_float_noise_and_trailing_zeros", () => {
    expect(fmtTrim(2.7560000000000002)).toBe("2.756");
    expect(fmtTrim(1.5)).toBe("1.5");
    expect(fmtTrim(10)).toBe("10");
    expect(fmtTrim(0.1 + 0.2)).toBe("0.3");
    expect(fmtTrim(-0.0001)).toBe("0");
    expect(fmtTrim(1.23456, 2)).toBe("1.23");
    expect(fmtTrim(null)).toBe(NOT_REPORTED);
  });
  it("test_num_negative_zero_has_no_sign", () => {
    expect(fmtNum(-0.0001, 2)).toBe("0.00");
  });
  it("test_deg_converts_radians", () => {
    expect(fmtDeg(Math.PI / 2)).toBe("90.0 °");
  });
  it("test_power_switches_to_kw", () => {
    expect(fmtPower(36)).toBe("36.0 W");
    expect(fmtPower(1520)).toBe("1.52 kW");
  });
  it("test_energy_shows_kj_and_wh", () => {
    expect(fmtEnergy(36000)).toBe("36.0 kJ (10.0 Wh)");
    expect(fmtEnergy(360)).toBe("360 J (0.10 Wh)");
  });
  it("test_duration_minutes_and_hours", () => {
    expect(fmtDuration(65.9)).toBe("1:05");
    expect(fmtDuration(3725)).toBe("1:02:05");
    expect(fmtDuration(null)).toBe(NOT_REPORTED);
  });
  it("test_bytes_binary_units", () => {
    expect(fmtBytes(512)).toBe("512 B");
    expect(fmtBytes(1536)).toBe("1.5 KiB");
    expect(fmtBytes(50 * 1024 * 1024)).toBe("50 MiB");
  });
  it("test_percent_of_fraction", () => {
    expect(fmtPercent(0.934)).toBe("93 %");
  });
});

describe("checkParamInput", () => {
  it("test_param_float_accepts_scientific", () => {
    expect(checkParamInput(" 1.5e-3 ", "float")).toEqual({ ok: true, value: 0.0015 });
  });
  it("test_param_int_rejects_fraction_and_range", () => {
    expect(checkParamInput("2.5", "int32")).toMatchObject({ ok: false, error: expect.stringMatching(/integer/) });
    expect(checkParamInput("3000000000", "int32")).toMatchObject({ ok: false, error: expect.stringMatching(/int32 range/) });
  });
  it("test_param_garbage_and_empty_rejected", () => {
    expect(checkParamInput("abc", "float")).toMatchObject({ ok: false, error: '"abc" is not a number.' });
    expect(checkParamInput("", "float")).toMatchObject({ ok: false });
    expect(checkParamInput("1e400", "float")).toMatchObject({ ok: false });
  });
});
