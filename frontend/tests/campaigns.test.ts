import { describe, expect, it } from "vitest";
import { cellText, fmtValue, frontPath, histogramBars, linear, PLOT_BOX, progressText, rhoColor, scatterDots,
  sensitivityGrid, statusText, unfinished } from "../src/campaigns";
import { hrefOf, parseHash } from "../src/router";

const GREY: [number, number, number] = [200, 200, 200];

describe("campaign progress", () => {
  it("test_progress_text_counts_done_of_planned_with_percent", () => {
    expect(progressText({ flights_done: 3, flights_planned: 4, status_counts: {} })).toBe("3 / 4 flights (75 %)");
    expect(progressText({ flights_done: 0, flights_planned: 0, status_counts: {} })).toBe("0 / 0 flights (100 %)");
  });
  it("test_unfinished_until_every_planned_flight_has_a_result", () => {
    expect(unfinished({ flights_done: 3, flights_planned: 4, status_counts: {} })).toBe(true);
    expect(unfinished({ flights_done: 4, flights_planned: 4, status_counts: {} })).toBe(false);
  });
  it("test_status_text_lists_ok_first_then_alphabetically", () => {
    expect(statusText({ worker_died: 1, crashed: 2, ok: 5 })).toBe("ok 5 · crashed 2 · worker_died 1");
    expect(statusText({})).toBe("no flight finished yet");
  });
});

describe("campaign plot geometry", () => {
  it("test_linear_maps_ends_and_a_zero_width_domain_to_the_middle", () => {
    const f = linear(0, 10, 100, 200);
    expect([f(0), f(5), f(10)]).toEqual([100, 150, 200]);
    expect(linear(3, 3, 0, 10)(3)).toBe(5);
  });
  it("test_histogram_bars_span_the_axis_and_scale_to_the_largest_count", () => {
    const bars = histogramBars([0, 1, 2], [2, 4]);
    expect(bars).toHaveLength(2);
    expect(bars[0].x).toBeCloseTo(PLOT_BOX.left);
    expect(bars[1].y).toBeCloseTo(PLOT_BOX.top); // the tallest reaches the top
    expect(bars[0].h).toBeCloseTo(bars[1].h / 2);
    expect(histogramBars([], [])).toEqual([]);
    expect(histogramBars([0, 1], [1, 2])).toEqual([]); // edges and counts disagree
  });
  it("test_scatter_dots_keep_order_and_y_grows_upwards", () => {
    const { dots, xTicks } = scatterDots([{ index: 0, x: 1, y: 10, front: true }, { index: 1, x: 2, y: 5, front: true }]);
    expect(dots.map((d) => d.index)).toEqual([0, 1]);
    expect(dots[0].px).toBeLessThan(dots[1].px);
    expect(dots[0].py).toBeLessThan(dots[1].py); // larger y drawn higher (smaller SVG y)
    expect(xTicks.length).toBeGreaterThan(0);
    expect(scatterDots([]).dots).toEqual([]);
  });
  it("test_front_path_joins_only_front_dots_sorted_by_x", () => {
    const dots = [{ index: 2, x: 3, y: 1, px: 30, py: 10, front: true }, { index: 1, x: 2, y: 2, px: 20, py: 20, front: false },
      { index: 0, x: 1, y: 3, px: 10, py: 30, front: true }];
    expect(frontPath(dots)).toBe("M10.0,30.0 L30.0,10.0");
  });
});

describe("sensitivity heatmap", () => {
  it("test_rho_color_is_diverging_and_missing_is_grey", () => {
    expect(rhoColor(0, GREY)).toBe("rgb(247, 247, 247)");
    expect(rhoColor(1, GREY)).toBe("rgb(178, 24, 43)");
    expect(rhoColor(-1, GREY)).toBe("rgb(33, 102, 172)");
    expect(rhoColor(null, GREY)).toBe("rgb(200, 200, 200)");
    expect(rhoColor(5, GREY)).toBe(rhoColor(1, GREY)); // clamped
  });
  it("test_cell_text_reads_rho_p_and_n_or_the_reason_it_is_missing", () => {
    const ok = cellText({ input: "mass", metric: "energy_J", n: 8, rho: 0.8123, p_value: 0.014 });
    expect(ok.text).toBe("0.81");
    expect(ok.label).toBe("energy_J against mass: Spearman rho 0.812, p = 0.014, n = 8");
    const none = cellText({ input: "wind", metric: "energy_J", n: 8, rho: null, note: "the input is constant" });
    expect(none.text).toBe("–");
    expect(none.label).toContain("the input is constant");
  });
  it("test_sensitivity_grid_is_inputs_by_metrics", () => {
    const cells = [{ input: "a", metric: "y", n: 3, rho: 0.5 }, { input: "b", metric: "x", n: 3, rho: -0.5 }];
    const g = sensitivityGrid(cells, ["a", "b"], ["x", "y"]);
    expect(g[0][1]?.rho).toBe(0.5);
    expect(g[1][0]?.rho).toBe(-0.5);
    expect(g[0][0]).toBeUndefined();
  });
  it("test_fmt_value_uses_exponents_only_for_very_small_or_large", () => {
    expect(fmtValue(0.012345)).toBe("0.01235");
    expect(fmtValue(1.5e-5)).toBe("1.500e-5");
    expect(fmtValue(null)).toBe("n/a");
  });
});

describe("campaign routes", () => {
  it("test_campaign_and_trajectory_routes_round_trip", () => {
    expect(parseHash("#/campaigns")).toEqual({ page: "campaigns" });
    expect(parseHash("#/campaigns/abc")).toEqual({ page: "campaigns", campaignId: "abc" });
    expect(parseHash("#/trajectories/0123456789ab")).toEqual({ page: "trajectories", trajectoryId: "0123456789ab" });
    expect(hrefOf({ page: "campaigns", campaignId: "abc" })).toBe("#/campaigns/abc");
    expect(hrefOf({ page: "trajectories", trajectoryId: "x y" })).toBe("#/trajectories/x%20y");
  });
});

describe("tick labels", () => {
  it("test_tick_label_has_the_decimals_of_its_step", async () => {
    const { tickLabel } = await import("../src/campaigns");
    expect(tickLabel(0.0005, 0.0005)).toBe("0.0005");
    expect(tickLabel(0.001, 0.0005)).toBe("0.0010");
    expect(tickLabel(10000, 5000)).toBe("10000");
    expect(tickLabel(0.2, 0.2)).toBe("0.2");
  });
});
