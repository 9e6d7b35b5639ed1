// The Live page's message console: the vehicle's STATUSTEXT as the ground station reassembled
// it (src/console.ts), newest first, coloured by severity, filtered by severity and text; a
// banner for critical-and-above until dismissed; optional speech for warnings and above.

import type { AppContext } from "../app";
import { h, setText } from "../dom";
import { MessageLog, SEVERITY_FILTERS, messageTime, severityClass } from "../console";
import type { VehicleMessage, VehicleState } from "../types";

const SPEECH_KEY = "voliro.speakMessages";
const DISMISSED_KEY = "voliro.alertsDismissedUpTo";
const SHOWN_MAX = 200; // rows in the list (the log keeps more; the filter searches them all)

function speechWanted(): boolean {
  try { return localStorage.getItem(SPEECH_KEY) === "1"; } catch { return false; }
}

function dismissedUpTo(): number {
  try { return Number(localStorage.getItem(DISMISSED_KEY) ?? 0) || 0; } catch { return 0; }
}

function speak(text: string): void {
  const synth = globalThis.speechSynthesis;
  if (!synth || typeof SpeechSynthesisUtterance === "undefined") return;
  synth.speak(new SpeechSynthesisUtterance(text));
}

export interface MessageConsole { el: HTMLElement; banner: HTMLElement; dispose: () => void }

export function messageConsole(ctx: AppContext): MessageConsole {
  let log: MessageLog | null = null; // created with the history, so old messages are not spoken
  let pendingFrames: VehicleState[] = [];
  let fetching = false;

  const severity = h("select", { id: "msg-severity", "data-testid": "msg-severity" },
    ...SEVERITY_FILTERS.map((f) => h("option", { value: String(f.value) }, f.label)));
  severity.value = "7";
  const search = h("input", { id: "msg-search", type: "search", placeholder: "text", size: 14, "data-testid": "msg-search" });
  const speech = h("input", { id: "msg-speech", type: "checkbox", "data-testid": "msg-speech" });
  speech.checked = speechWanted();
  const speechAvailable = typeof globalThis.speechSynthesis !== "undefined";
  speech.disabled = !speechAvailable;
  const list = h("ol", { class: "msg-list", "data-testid": "msg-list", "aria-live": "polite", reversed: true });
  const empty = h("p", { class: "note", "data-testid": "msg-empty" }, "No messages from the vehicle yet.");
  const bannerText = h("span", { "data-testid": "msg-banner-text" });
  const dismiss = h("button", { type: "button", class: "btn", "data-testid": "msg-banner-dismiss" }, "Dismiss");
  const banner = h("div", { class: "msg-banner", role: "alert", "data-testid": "msg-banner", hidden: true }, bannerText, " ", dismiss);

  function row(m: VehicleMessage): HTMLElement {
    const cls = severityClass(m.severity);
    return h("li", { class: `msg-row sev-${cls}`, "data-seq": String(m.seq), "data-severity": m.severity_name },
      h("time", { class: "msg-time", datetime: new Date(m.time_unix_s * 1000).toISOString() }, messageTime(m)),
      h("span", { class: "msg-sev" }, m.severity_name),
      h("span", { class: "msg-text" }, m.text + (m.incomplete ? " (incomplete)" : "")));
  }

  function render(): void {
    if (!log) return;
    const shown = log.shown(Number(severity.value), search.value).slice(0, SHOWN_MAX);
    list.replaceChildren(...shown.map(row));
    empty.hidden = shown.length > 0;
    if (!shown.length && log.latestSeq > 0) setText(empty, "No message matches the filter.");
    const alerts = log.alerts();
    banner.hidden = alerts.length === 0;
    if (alerts.length) {
      const more = alerts.length > 1 ? ` (+${alerts.length - 1} more)` : "";
      setText(bannerText, `${alerts[0].severity_name.toUpperCase()} ${messageTime(alerts[0])}: ${alerts[0].text}${more}`);
    }
  }

  function announce(): void {
    if (!log) return;
    const due = log.toSpeak();
    if (speech.checked) for (const m of due) speak(`${m.severity_name}: ${m.text}`);
  }

  async function fetchSince(): Promise<void> {
    if (fetching) return;
    fetching = true;
    try {
      const since = log?.latestSeq ?? 0;
      const got = await ctx.api.request<VehicleMessage[]>("GET", `/api/messages?since=${since}`, "Reading the vehicle messages");
      if (!log) log = new MessageLog(got.length ? got[got.length - 1].seq : 0, dismissedUpTo());
      log.add(got);
      const frames = pendingFrames;
      pendingFrames = [];
      for (const s of frames) log.add(s.messages ?? []);
      announce();
      render();
    } catch {
      // the link banner says why; the next frame with news retries
    } finally {
      fetching = false;
    }
  }

  function onFrame(s: VehicleState): void {
    if (!log) { pendingFrames.push(s); void fetchSince(); return; }
    const frame = s.messages ?? [];
    if (s.messages_seq <= log.latestSeq) return;
    if (log.gapBefore(frame, s.messages_seq)) { pendingFrames.push(s); void fetchSince(); return; }
    if (log.add(frame).length) { announce(); render(); }
  }

  dismiss.addEventListener("click", () => {
    if (!log) return;
    const upTo = log.dismissAlerts();
    try { localStorage.setItem(DISMISSED_KEY, String(upTo)); } catch { /* this page only */ }
    render();
  });
  severity.addEventListener("change", render);
  search.addEventListener("input", render);
  speech.addEventListener("change", () => {
    try { localStorage.setItem(SPEECH_KEY, speech.checked ? "1" : "0"); } catch { /* this page only */ }
    if (speech.checked) speak("Speech on: warnings and above will be spoken.");
  });
  const off = ctx.telemetry.onFrame(onFrame);
  void fetchSince();

  const el = h("section", { class: "card wide", "aria-labelledby": "msg-h", "data-testid": "msg-console" },
    h("h2", { id: "msg-h" }, "Vehicle messages"),
    h("div", { class: "row wrap" },
      h("label", { for: "msg-severity" }, "Show"), severity,
      h("label", { for: "msg-search" }, "Filter"), search,
      h("label", { class: "check", title: speechAvailable ? "" : "this browser has no speech synthesis" },
        speech, " Speak warnings and above")),
    empty, h("div", { class: "msg-scroll" }, list));
  return { el, banner, dispose: off };
}
