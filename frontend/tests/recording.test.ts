import { describe, expect, it } from "vitest";
import { linkGapsText, recordingPill } from "../src/recording";

describe("recording pill", () => {
  it("test_recording_pill_active_shows_rec_with_flight", () => {
    const pill = recordingPill({ active: true, state: "recording", flight_id: "20261217T120000Z-abcdef", error: null, path: null });
    expect(pill).toEqual({ hidden: false, text: "● REC", className: "pill rec", title: "recording flight 20261217T120000Z-abcdef" });
  });
  it("test_recording_pill_error_shows_the_write_error_and_file", () => {
    const pill = recordingPill({
      active: false, state: "error", flight_id: "20261217T120000Z-abcdef",
      error: "No space left on device (errno 28)", path: "data/flights/20261217T120000Z-abcdef.mcap",
    });
    expect(pill.hidden).toBe(false);
    expect(pill.text).toBe("REC ERROR");
    expect(pill.className).toBe("pill bad");
    expect(pill.title).toContain("No space left on device (errno 28)");
    expect(pill.title).toContain("data/flights/20261217T120000Z-abcdef.mcap");
  });
  it("test_recording_pill_idle_or_missing_is_hidden", () => {
    expect(recordingPill({ active: false, state: "idle", flight_id: null, error: null, path: null }).hidden).toBe(true);
    expect(recordingPill(undefined).hidden).toBe(true);
  });
});



describe("report link gaps", () => {
  it("test_link_gaps_text_lists_start_and_duration", () => {
    expect(linkGapsText([])).toBe("none");
    expect(linkGapsText(undefined)).toBe("none");
    expect(linkGapsText([
      { start_s: 12.34, duration_s: 1.8, until_end: false },
      { start_s: 40, duration_s: 31, until_end: true },
    ])).toBe("2: at 12.3 s for 1.8 s, at 40.0 s for 31.0 s (until the end)");
  });
});
