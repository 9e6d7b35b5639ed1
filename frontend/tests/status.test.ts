import { describe, expect, it } from "vitest";
import { QUANTITY_NAMES, ScopedMessage, clockWarning, flightTimeText, headerStale, notReportedLine } from "../src/status";

describe("status", () => {
  it("test_not_reported_uses_human_names_and_hides_in_flight_quantities_on_the_ground", () => {
    const missing = ["wrench", "efficiency.eta_p", "efficiency.eta_f", "tracking", "battery.energy_used_j"];
    const ground = notReportedLine({ not_reported: missing, armed: false, landed: true });
    expect(ground).toContain("desired and achieved wrench, battery energy used");
    expect(ground).not.toMatch(/eta_p|efficiency\.|η_P|tracking error,/);
    expect(ground).toContain("computed in flight");
    const flying = notReportedLine({ not_reported: missing, armed: true, landed: false });
    expect(flying).toContain("power efficiency η_P, force efficiency η_f, tracking error");
    expect(flying).not.toMatch(/[a-z][._][a-z]/);
  });

  it("test_every_name_in_the_table_reads_without_field_syntax", () => {
    for (const name of Object.values(QUANTITY_NAMES)) expect(name).not.toMatch(/[a-z][._][a-z]/);
  });

  it("test_flight_time_from_the_ground_station_and_last_flight_after_disarm", () => {
    expect(flightTimeText({ armed: true, flight_time_s: 75 })).toBe("flight time: 1:15");
    expect(flightTimeText({ armed: false, flight_time_s: 75 })).toBe("last flight: 1:15");
    expect(flightTimeText({ armed: false, flight_time_s: null })).toBe("flight time: —");
    expect(flightTimeText(null)).toBe("flight time: —");
  });

  it("test_header_values_stale_only_while_the_link_is_down", () => {
    const s = { link: { state: "lost" as const, url: "u", last_heartbeat_s: 12.4 } };
    expect(headerStale(true, s)).toEqual({ stale: false, title: null });
    expect(headerStale(false, s)).toEqual({ stale: true, title: "last known value, 12 s ago: the link is down" });
  });

  it("test_clock_warning_only_when_behind", () => {
    expect(clockWarning({ clock: { rate: 0.98, window_s: 10, behind: false } })).toBe("");
    expect(clockWarning({ clock: { rate: null, window_s: 1, behind: false } })).toBe("");
    expect(clockWarning({ clock: { rate: 0.5, window_s: 10, behind: true } })).toMatch(/0\.50× real time.*falling behind/);
  });

  it("test_action_message_cleared_by_a_new_flight_kept_within_its_own", () => {
    const m = new ScopedMessage();
    m.show("ok", "Aborted: the vehicle holds its position.", 100);
    expect(m.update({ armed_since_unix_s: 100 })).toBe(false);
    expect(m.update({ armed_since_unix_s: null })).toBe(false); // landed and disarmed: still this flight's
    expect(m.text?.text).toMatch(/Aborted/);
    expect(m.update({ armed_since_unix_s: 200 })).toBe(true); // armed again: a new flight
    expect(m.text).toBeNull();
    m.show("ok", "Flying hover.", null);
    expect(m.update({ armed_since_unix_s: 300 })).toBe(true);
  });
});
