import { describe, expect, it } from "vitest";
import {
  float32Text, groupParams, hasBit, isModified, paramMatches, paramValueText, rangeText,
  selectedChanges, withBit, type FileChange,
} from "../src/params";

describe("float32Text", () => {
  it("test_float32_shortest_decimal_that_round_trips", () => {
    // What a float32 0.07 is as a double (PARAM_VALUE carries float32): shown as 0.07.
    expect(float32Text(Math.fround(0.07))).toBe("0.07");
    expect(float32Text(0.07000000029802322)).toBe("0.07");
    expect(float32Text(Math.fround(0.1))).toBe("0.1");
    expect(float32Text(Math.fround(4.05))).toBe("4.05");
    expect(float32Text(Math.fround(-1e-4))).toBe("-0.0001");
    expect(float32Text(49)).toBe("49");
  });
  it("test_float32_text_reads_back_as_the_same_float32_for_many_values", () => {
    let bad = 0;
    let seed = 12345;
    for (let i = 0; i < 5000; i++) {
      seed = (seed * 1103515245 + 12345) % 2 ** 31;
      const v = Math.fround((seed / 2 ** 31 - 0.5) * 10 ** ((i % 12) - 6));
      if (Math.fround(Number(float32Text(v))) !== v) bad++;
    }
    expect(bad).toBe(0);
  });
  it("test_param_value_text_int_and_float", () => {
    expect(paramValueText(3, "int32")).toBe("3");
    expect(paramValueText(Math.fround(0.3), "float")).toBe("0.3");
  });
});

describe("metadata display", () => {
  const meta = { name: "BAT_LOW_THR", shortDesc: "Low threshold", longDesc: "Sets the threshold when the battery will be reported as low.", units: "norm", min: 0.12, max: 0.5, default: 0.15, group: "Battery Calibration" };
  it("test_modified_compares_at_float32", () => {
    expect(isModified(Math.fround(0.15), meta)).toBe(false);
    expect(isModified(0.2, meta)).toBe(true);
    expect(isModified(1, undefined)).toBe(false);
  });
  it("test_range_text_at_float32", () => {
    expect(rangeText(meta, "float")).toBe("0.12 … 0.5");
    expect(rangeText(undefined, "float")).toBe("");
  });
  it("test_search_by_name_and_description_every_word", () => {
    expect(paramMatches("BAT_LOW_THR", meta, "battery low")).toBe(true);
    expect(paramMatches("BAT_LOW_THR", meta, "bat_low")).toBe(true);
    expect(paramMatches("BAT_LOW_THR", meta, "battery gain")).toBe(false);
    expect(paramMatches("BAT_LOW_THR", meta, "  ")).toBe(true);
  });
  it("test_group_params_sorted_unknown_in_other", () => {
    const m = new Map([["B", { name: "B", group: "Zeta" }], ["A", { name: "A", group: "Alpha" }]]);
    const groups = groupParams([{ name: "B" }, { name: "C" }, { name: "A" }], m);
    expect(groups.map(([g, l]) => [g, l.map((p) => p.name)])).toEqual([["Alpha", ["A"]], ["Other", ["C"]], ["Zeta", ["B"]]]);
  });
  it("test_bitmask_set_and_clear", () => {
    expect(withBit(0, 2, true)).toBe(4);
    expect(withBit(5, 0, false)).toBe(4);
    expect(withBit(5, 2, true)).toBe(5);
    expect(hasBit(5, 2)).toBe(true);
    expect(hasBit(5, 1)).toBe(false);
  });
});

describe("a loaded file's diff", () => {
  it("test_selected_changes_only_ticked_in_file_order", () => {
    const changes: FileChange[] = [
      { line: 12, name: "VX_KP", type: "float", current: 49, file_value: 60 },
      { line: 9, name: "VX_TRAJ", type: "int32", current: 2, file_value: 3 },
      { line: 20, name: "COM_OF_LOSS_T", type: "float", current: 1, file_value: 2 },
    ];
    expect(selectedChanges(changes, new Set(["VX_KP", "VX_TRAJ"])).map((c) => c.name)).toEqual(["VX_TRAJ", "VX_KP"]);
    expect(selectedChanges(changes, new Set())).toEqual([]);
  });
});
