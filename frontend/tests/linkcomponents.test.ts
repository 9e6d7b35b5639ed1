import { describe, expect, it } from "vitest";
import { componentRows, linkTrustSummary } from "../src/linkcomponents";
import type { LinkComponents } from "../src/types";

function body(over: Partial<LinkComponents> = {}): LinkComponents {
  return {
    url: "udpin://127.0.0.1:14550", vehicle_system_id: null, signing: false,
    refused_unsigned: 0, refused_bad_signature: 0, forgotten: 0,
    components: [
      { system_id: 1, component_id: 191, address: "127.0.0.1:40001", mav_type: "ONBOARD_CONTROLLER", autopilot: "INVALID", last_seen_s: 0.2, messages: 12, pinned: false },
      { system_id: 1, component_id: 1, address: "127.0.0.1:18570", mav_type: "DODECAROTOR", autopilot: "PX4", last_seen_s: 0.01, messages: 5000, pinned: true },
      { system_id: 7, component_id: 1, address: "10.0.0.9:5000", mav_type: null, autopilot: null, last_seen_s: 12.4, messages: 1, pinned: false },
    ],
    ...over,
  };
}

describe("componentRows", () => {
  it("test_rows_vehicle_first_then_others_marked_not_pinned", () => {
    const rows = componentRows(body());
    expect(rows.map((r) => [r.id, r.role])).toEqual([["1/1", "vehicle"], ["1/191", "other"], ["7/1", "other"]]);
  });
  it("test_rows_type_with_autopilot_unless_invalid_and_dash_before_a_heartbeat", () => {
    const rows = componentRows(body());
    expect(rows.map((r) => r.kind)).toEqual(["DODECAROTOR (PX4)", "ONBOARD_CONTROLLER", "—"]);
  });
  it("test_rows_last_seen_now_under_a_second_else_seconds_ago", () => {
    expect(componentRows(body()).map((r) => r.lastSeen)).toEqual(["now", "now", "12 s ago"]);
  });
  it("test_rows_empty_list_gives_no_rows", () => {
    expect(componentRows(body({ components: [] }))).toEqual([]);
  });
});

describe("linkTrustSummary", () => {
  it("test_summary_signing_off", () => {
    expect(linkTrustSummary(body())).toBe("MAVLink signing off.");
  });
  it("test_summary_signing_on_counts_refusals_system_id_and_forgotten", () => {
    const text = linkTrustSummary(body({ signing: true, refused_unsigned: 3, refused_bad_signature: 2, vehicle_system_id: 1, forgotten: 2936 }));
    expect(text).toBe("MAVLink signing on: refused 3 unsigned, 2 wrongly signed; vehicle system id 1 only; 2936 older senders not listed.");
  });
});
