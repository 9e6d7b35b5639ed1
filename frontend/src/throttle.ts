// Telemetry arrives at up to 100 Hz; the screen redraws at most once per animation frame and
// text at a readable rate. Schedulers and clocks are injected so this is testable.

export type Scheduler = (cb: () => void) => unknown;

/** Coalesces many `request()` calls into one `draw()` per scheduled frame. */
export class FrameThrottle {
  private pending = false;
  frames = 0;
  constructor(private readonly draw: () => void, private readonly schedule: Scheduler = defaultScheduler) {}

  request(): void {
    if (this.pending) return;
    this.pending = true;
    this.schedule(() => {
      this.pending = false;
      this.frames++;
      this.draw();
    });
  }
}

function defaultScheduler(cb: () => void): unknown {
  return typeof requestAnimationFrame === "function" ? requestAnimationFrame(() => cb()) : setTimeout(cb, 16);
}

/** True at most once per `intervalMs` (clock in ms). */
export class RateGate {
  private last = -Infinity;
  constructor(private readonly intervalMs: number, private readonly now: () => number = () => performance.now()) {}
  ready(): boolean {
    const t = this.now();
    if (t - this.last < this.intervalMs) return false;
    this.last = t;
    return true;
  }
}

/** Frames per second over a sliding window of frame timestamps (ms). */
export class FpsMeter {
  private readonly stamps: number[] = [];
  constructor(private readonly windowMs = 2000) {}
  tick(tMs: number): void {
    this.stamps.push(tMs);
    while (this.stamps.length > 1 && tMs - this.stamps[0] > this.windowMs) this.stamps.shift();
  }
  get fps(): number {
    const n = this.stamps.length;
    if (n < 2) return 0;
    const span = this.stamps[n - 1] - this.stamps[0];
    return span > 0 ? ((n - 1) * 1000) / span : 0;
  }
}
