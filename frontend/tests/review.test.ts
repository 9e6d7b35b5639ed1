import { describe, expect, it } from "vitest";
import { ApiClient, type TokenStore } from "../src/api";
import { evenIndices, eventMarks, explain, modeBands, modeColor, plotSlug, project, quantileRange, severityClass, triad } from "../src/review";
import { hrefOf, parseHash } from "../src/router";
import type { FlightReport, FlightReview } from "../src/types";

const modes: FlightReview["modes"] = [
  { start_s: 0, end_s: 15, mode: "HOLD", armed: false },
  { start_s: 15, end_s: 21, mode: "TAKEOFF", armed: true },
  { start_s: 21, end_s: 22, mode: "HOLD", armed: true },
  { start_s: 22, end_s: 22, mode: "RTL", armed: true },
];

describe("review", () => {
  it("test_mode_bands_only_armed_nonempty_intervals_in_mode_colours", () => {
    expect(modeBands(modes)).toEqual([
      { start: 15, end: 21, color: modeColor("TAKEOFF"), label: "TAKEOFF" },
      { start: 21, end: 22, color: modeColor("HOLD"), label: "HOLD" },
    ]);
    expect(modeColor("TAKEOFF")).not.toBe(modeColor("HOLD"));
    expect(modeColor("SOMETHING_NEW")).toBe("#aaaaaa");
  });
  it("test_event_marks_label_kind_and_text", () => {
    const m = eventMarks([{ t_s: 3, kind: "failsafe", text: "Failsafe activated" }]);
    expect(m).toEqual([{ t: 3, color: "#e4002b", label: "failsafe: Failsafe activated" }]);
  });
  it("test_severity_class_known_and_unknown", () => {
    expect(severityClass("error")).toBe("sev-error");
    expect(severityClass("bogus")).toBe("sev-unknown");
  });
  it("test_plot_slug_is_url_safe_and_stable", () => {
    expect(plotSlug("Position: actual vs setpoint")).toBe("position-actual-vs-setpoint");
    expect(plotSlug("Angular rate FFT")).toBe("angular-rate-fft");
    expect(plotSlug("η")).toBe("plot");
  });
  it("test_explain_prefers_the_reports_own_explanations", () => {
    expect(explain("eta_p")).toMatch(/η_P/);
    const r = { explanations: { eta_p: "from the server" } } as unknown as FlightReport;
    expect(explain("eta_p", r)).toBe("from the server");
    expect(explain("nothing")).toBe("");
  });
  it("test_explain_eta_p_fallback_is_issue_14s_metric_not_the_hover_ratio", () => {
    // a report cached before the server explained it: eta_P = P_ideal(|F_b|) / p (issue 14)
    expect(explain("eta_p", { explanations: {} } as unknown as FlightReport)).toMatch(/^η_P = P_ideal\(\|F_b\|\) \/ p:/);
    expect(explain("eta_p")).not.toMatch(/hover power of the ideal vehicle/);
  });
  it("test_triad_of_yaw_90_turns_body_x_to_world_y", () => {
    const h = Math.SQRT1_2;
    const [x, y, z] = triad([h, 0, 0, h]);
    expect(x[0]).toBeCloseTo(0); expect(x[1]).toBeCloseTo(1);
    expect(y[0]).toBeCloseTo(-1); expect(z[2]).toBeCloseTo(1);
  });
  it("test_project_top_down_and_level_views", () => {
    // elevation 0, azimuth 0: screen right = x, up = z
    expect(project([1, 2, 3], 0, 0).slice(0, 2)).toEqual([1, 3]);
    // looking straight down: up on screen is north (y)
    const [r, u] = project([1, 2, 3], 0, Math.PI / 2);
    expect(r).toBeCloseTo(1); expect(u).toBeCloseTo(2);
  });
  it("test_even_indices_cover_both_ends", () => {
    expect(evenIndices(10, 3)).toEqual([0, 5, 9]);
    expect(evenIndices(2, 5)).toEqual([0, 1]);
    expect(evenIndices(0, 5)).toEqual([]);
  });
  it("test_quantile_range_ignores_a_few_extremes", () => {
    const v = [...Array.from({ length: 98 }, (_, i) => 1 + i / 100), 1e6, -1e6, null];
    const [lo, hi] = quantileRange(v);
    expect(lo).toBeGreaterThanOrEqual(1);
    expect(hi).toBeLessThan(2);
    expect(quantileRange([5, 5])).toEqual([5, 5.005]);
    expect(quantileRange([0, -1, 10, 100], 0, 1, true)).toEqual([10, 100]);
  });
  it("test_route_report_plot_roundtrip", () => {
    expect(parseHash("#/flights/abc/angular-rate-fft")).toEqual({ page: "report", flightId: "abc", plot: "angular-rate-fft" });
    const r = { page: "report", flightId: "a b", plot: "xy-path" } as const;
    expect(parseHash(hrefOf(r))).toEqual(r);
  });
});

class FakeXhr {
  static last: FakeXhr;
  headers: Record<string, string> = {};
  method = ""; url = ""; status = 0; responseText = "";
  body: unknown = null;
  upload: { onprogress: ((e: { lengthComputable: boolean; loaded: number; total: number }) => void) | null } = { onprogress: null };
  onload: (() => void) | null = null;
  onerror: (() => void) | null = null;
  constructor() { FakeXhr.last = this; }
  open(method: string, url: string) { this.method = method; this.url = url; }
  setRequestHeader(k: string, v: string) { this.headers[k] = v; }
  send(body: unknown) { this.body = body; }
}

const tokens = (t: string | null): TokenStore => ({ get: () => t, set: () => {} });

describe("importFlight", () => {
  it("test_import_reports_upload_progress_and_resolves_with_the_flight", async () => {
    const api = new ApiClient("http://gcs", tokens("tok"));
    const seen: [number, number][] = [];
    const p = api.importFlight(new Blob(["ULog"]), "a.ulg", (s, t) => seen.push([s, t]), () => new FakeXhr() as unknown as XMLHttpRequest);
    const x = FakeXhr.last;
    expect([x.method, x.url, x.headers.Authorization]).toEqual(["POST", "http://gcs/api/flights/import", "Bearer tok"]);
    expect((x.body as FormData).get("file")).toBeInstanceOf(Blob);
    x.upload.onprogress?.({ lengthComputable: true, loaded: 2, total: 4 });
    x.upload.onprogress?.({ lengthComputable: true, loaded: 4, total: 4 });
    x.status = 201; x.responseText = JSON.stringify({ id: "F1" });
    x.onload?.();
    await expect(p).resolves.toEqual({ id: "F1" });
    expect(seen).toEqual([[2, 4], [4, 4]]);
  });
  it("test_import_rejects_with_the_servers_4xx_detail", async () => {
    const api = new ApiClient("", tokens("tok"));
    const p = api.importFlight(new Blob(["x"]), "n.ulg", undefined, () => new FakeXhr() as unknown as XMLHttpRequest);
    const x = FakeXhr.last;
    x.status = 422; x.responseText = JSON.stringify({ detail: "n.ulg: not a ULog file" });
    x.onload?.();
    await expect(p).rejects.toThrow("Importing n.ulg was rejected: n.ulg: not a ULog file.");
  });
  it("test_import_413_names_the_servers_limit_not_the_trajectory_one", async () => {
    const api = new ApiClient("", tokens(null));
    const p = api.importFlight(new Blob(["x"]), "big.ulg", undefined, () => new FakeXhr() as unknown as XMLHttpRequest);
    const x = FakeXhr.last;
    expect(x.headers.Authorization).toBeUndefined();
    x.status = 413; x.responseText = JSON.stringify({ detail: "file is larger than the import limit of 10 bytes" });
    x.onload?.();
    await expect(p).rejects.toThrow("Importing big.ulg failed: file is larger than the import limit of 10 bytes.");
  });
  it("test_import_network_failure_says_unreachable", async () => {
    const api = new ApiClient("", tokens(null));
    const p = api.importFlight(new Blob(["x"]), "a.ulg", undefined, () => new FakeXhr() as unknown as XMLHttpRequest);
    FakeXhr.last.onerror?.();
    await expect(p).rejects.toThrow(/cannot be reached/);
  });
});

describe("plainText", () => {
  it("test_plain_text_drops_px4_ansi_colour_codes", async () => {
    const { plainText } = await import("../src/reviewplots");
    expect(plainText("[commander] \u001b[32mReady for takeoff!\u001b[0m")).toBe("[commander] Ready for takeoff!");
    expect(plainText("no codes")).toBe("no codes");
  });
});
