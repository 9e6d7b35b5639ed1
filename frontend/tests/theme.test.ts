import { describe, expect, it } from "vitest";
import { PLOT_INK, parseChoice, resolveTheme } from "../src/theme";
import { niceStep, niceTicks } from "../src/ticks";

describe("theme", () => {
  it("test_system_choice_follows_the_system_setting", () => {
    expect(resolveTheme("system", true)).toBe("dark");
    expect(resolveTheme("system", false)).toBe("light");
  });
  it("test_explicit_choice_overrides_the_system_setting", () => {
    expect(resolveTheme("light", true)).toBe("light");
    expect(resolveTheme("dark", false)).toBe("dark");
  });
  it("test_unknown_stored_value_means_system", () => {
    expect(parseChoice(null)).toBe("system");
    expect(parseChoice("sepia")).toBe("system");
    expect(parseChoice("dark")).toBe("dark");
  });
  it("test_plot_ink_differs_between_themes", () => {
    expect(PLOT_INK.dark.text).not.toBe(PLOT_INK.light.text);
    expect(PLOT_INK.dark.grid).not.toBe(PLOT_INK.light.grid);
  });
});

describe("axis ticks", () => {
  it("test_nice_steps_are_1_2_5_times_a_power_of_ten", () => {
    expect(niceStep(0, 1, 5)).toBe(0.5);
    expect(niceStep(0, 10, 6)).toBe(2);
    expect(niceStep(-0.03, 0.43, 5)).toBe(0.2);
  });
  it("test_ticks_cover_the_range_without_float_noise", () => {
    expect(niceTicks(-0.03, 0.43, 5)).toEqual([0, 0.2, 0.4]);
    expect(niceTicks(0.1, 0.7, 7)).toEqual([0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7]);
    expect(niceTicks(-2.2, 2.2, 5)).toEqual([-2, 0, 2]);
  });
  it("test_degenerate_range_gives_a_unit_step", () => {
    expect(niceTicks(1.2, 1.2, 5)).toEqual([]);
    expect(niceStep(1.5, 1.5)).toBe(1);
  });
});
