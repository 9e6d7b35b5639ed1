// Timing marks read by benchmarks/bench_frontend.py through window.__voliroPerf.

export interface PerfMarks {
  firstTelemetryMs: number | null;  // first telemetry frame rendered (ms since navigation start)
  liveFrames: number;               // live plot redraws
  telemetryFrames: number;          // telemetry frames received
  reportDrawnMs: number | null;     // report page: all plots and maps drawn (ms since navigation start)
}

const marks: PerfMarks = { firstTelemetryMs: null, liveFrames: 0, telemetryFrames: 0, reportDrawnMs: null };
(globalThis as unknown as { __voliroPerf: PerfMarks }).__voliroPerf = marks;

export const perf = {
  marks,
  firstFrame(): void {
    marks.telemetryFrames++;
    if (marks.firstTelemetryMs !== null) return;
    // the first frame is on screen after the next paint
    requestAnimationFrame(() => { if (marks.firstTelemetryMs === null) marks.firstTelemetryMs = performance.now(); });
  },
  liveFrame(): void { marks.liveFrames++; },
  reportDrawn(ms: number): void { marks.reportDrawnMs = ms; },
};
