import { describe, expect, it } from "vitest";
import { MAX_KEPT, MessageLog, matches, severityClass } from "../src/console";
import type { VehicleMessage } from "../src/types";

const NAMES = ["emergency", "alert", "critical", "error", "warning", "notice", "info", "debug"];
const msg = (seq: number, severity: number, text = `m${seq}`): VehicleMessage => ({
  seq, time_unix_s: 1_700_000_000 + seq, boot_time_ms: seq * 100, severity, severity_name: NAMES[severity],
  text, component: 1, incomplete: false,
});

describe("MessageLog", () => {
  it("test_log_merges_by_seq_without_duplicates_newest_first", () => {
    const log = new MessageLog();
    expect(log.add([msg(2, 6), msg(1, 6)]).map((m) => m.seq)).toEqual([1, 2]);
    expect(log.add([msg(2, 6), msg(3, 4)]).map((m) => m.seq)).toEqual([3]);
    expect(log.shown(7, "").map((m) => m.seq)).toEqual([3, 2, 1]);
    expect(log.latestSeq).toBe(3);
  });

  it("test_log_is_bounded_to_the_ground_stations_ring", () => {
    const log = new MessageLog();
    log.add(Array.from({ length: MAX_KEPT + 20 }, (_, k) => msg(k + 1, 6)));
    const shown = log.shown(7, "");
    expect(shown.length).toBe(MAX_KEPT);
    expect(shown[shown.length - 1].seq).toBe(21);
  });

  it("test_filter_by_severity_and_text_case_insensitive", () => {
    const log = new MessageLog();
    log.add([msg(1, 6, "Takeoff"), msg(2, 4, "Low battery: 15% remaining"), msg(3, 2, "Critical battery: landing")]);
    expect(log.shown(4, "").map((m) => m.seq)).toEqual([3, 2]);
    expect(log.shown(7, "BATTERY").map((m) => m.seq)).toEqual([3, 2]);
    expect(log.shown(2, "battery").map((m) => m.seq)).toEqual([3]);
    expect(matches(msg(4, 7, "x"), 6, "")).toBe(false);
  });

  it("test_critical_and_above_alert_until_dismissed_new_ones_alert_again", () => {
    const log = new MessageLog();
    log.add([msg(1, 4), msg(2, 2, "Critical battery: landing"), msg(3, 0, "Emergency")]);
    expect(log.alerts().map((m) => m.seq)).toEqual([3, 2]); // warning is no alert
    log.dismissAlerts();
    expect(log.alerts()).toEqual([]);
    log.add([msg(4, 1, "Alert")]);
    expect(log.alerts().map((m) => m.seq)).toEqual([4]);
  });

  it("test_dismissal_kept_by_time_survives_a_reload_and_a_restarted_seq", () => {
    const first = new MessageLog();
    first.add([msg(1, 2), msg(2, 2)]);
    const upTo = first.dismissAlerts();
    const reloaded = new MessageLog(0, upTo);
    reloaded.add([msg(1, 2), msg(2, 2)]);
    expect(reloaded.alerts()).toEqual([]);
    // the ground station restarted: seq 1 again, but a later time
    const restarted = new MessageLog(0, upTo);
    restarted.add([{ ...msg(1, 0, "Emergency"), time_unix_s: msg(2, 2).time_unix_s + 60 }]);
    expect(restarted.alerts().map((m) => m.text)).toEqual(["Emergency"]);
  });

  it("test_speech_warnings_and_above_once_never_the_history", () => {
    const log = new MessageLog(2); // seq 1..2 were there when the page opened
    log.add([msg(1, 2), msg(2, 4)]);
    expect(log.toSpeak()).toEqual([]);
    log.add([msg(3, 6), msg(4, 4, "Low battery"), msg(5, 2, "Critical battery")]);
    expect(log.toSpeak().map((m) => m.seq)).toEqual([4, 5]);
    expect(log.toSpeak()).toEqual([]);
  });

  it("test_gap_detected_when_the_frame_starts_past_what_we_have", () => {
    const log = new MessageLog();
    log.add([msg(1, 6)]);
    expect(log.gapBefore([msg(2, 6)], 2)).toBe(false);
    expect(log.gapBefore([msg(5, 6), msg(6, 6)], 6)).toBe(true); // 2..4 only via the API
    expect(log.gapBefore([], 1)).toBe(false);
  });

  it("test_severity_colours_follow_mav_severity", () => {
    expect([0, 1, 2, 3, 4, 5, 6, 7].map(severityClass)).toEqual(
      ["emergency", "emergency", "emergency", "error", "warning", "notice", "info", "debug"]);
  });
});
