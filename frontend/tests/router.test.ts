import { describe, expect, it } from "vitest";
import { hrefOf, parseHash } from "../src/router";

describe("router", () => {
  it("test_route_empty_hash_is_live", () => {
    expect(parseHash("")).toEqual({ page: "live" });
    expect(parseHash("#/")).toEqual({ page: "live" });
    expect(parseHash("#/live/")).toEqual({ page: "live" });
  });
  it("test_route_pages_and_report_id", () => {
    expect(parseHash("#/trajectories")).toEqual({ page: "trajectories" });
    expect(parseHash("#/flights")).toEqual({ page: "flights" });
    expect(parseHash("#/flights/2026-12-13T08%3A00")).toEqual({ page: "report", flightId: "2026-12-13T08:00" });
  });
  it("test_route_unknown_is_notfound", () => {
    expect(parseHash("#/nope/x/y")).toEqual({ page: "notfound", path: "/nope/x/y" });
  });
  it("test_route_href_roundtrip", () => {
    for (const r of [{ page: "live" }, { page: "flights" }, { page: "report", flightId: "a b:c" }] as const) {
      expect(parseHash(hrefOf(r))).toEqual(r);
    }
  });
});
