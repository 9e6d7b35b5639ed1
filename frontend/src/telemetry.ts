// Telemetry over /api/ws/telemetry: one VehicleState JSON per frame. Reconnects with backoff;
// reports whether the ground station is reachable and whether frames are still arriving.

import type { VehicleState } from "./types";

export type StreamState = "connecting" | "open" | "stale" | "closed";

export interface TelemetryOptions {
  url: string;
  /** No frame for this long while open = stale (the backend stopped sending). */
  staleAfterMs?: number;
  maxBackoffMs?: number;
  socketFactory?: (url: string) => WebSocket;
  now?: () => number;
}

type Listener = (s: VehicleState) => void;
type StateListener = (s: StreamState) => void;

/** Backoff delays 0.5 s, 1 s, 2 s ... capped. */
export function backoffMs(attempt: number, maxMs = 5000): number {
  return Math.min(500 * 2 ** Math.max(attempt, 0), maxMs);
}

export class TelemetryStream {
  private ws: WebSocket | null = null;
  private attempt = 0;
  private stopped = true;
  private retryTimer: ReturnType<typeof setTimeout> | null = null;
  private staleTimer: ReturnType<typeof setInterval> | null = null;
  private readonly listeners = new Set<Listener>();
  private readonly stateListeners = new Set<StateListener>();
  state: StreamState = "closed";
  latest: VehicleState | null = null;
  lastFrameMs = -Infinity;
  frames = 0;
  lastError: string | null = null;

  constructor(private readonly opts: TelemetryOptions) {}

  onState(cb: StateListener): () => void {
    this.stateListeners.add(cb);
    return () => this.stateListeners.delete(cb);
  }

  onFrame(cb: Listener): () => void {
    this.listeners.add(cb);
    return () => this.listeners.delete(cb);
  }

  private now(): number {
    return (this.opts.now ?? (() => performance.now()))();
  }

  private setState(s: StreamState): void {
    if (s === this.state) return;
    this.state = s;
    for (const cb of this.stateListeners) cb(s);
  }

  start(): void {
    if (!this.stopped) return;
    this.stopped = false;
    this.connect();
    const stale = this.opts.staleAfterMs ?? 2000;
    this.staleTimer = setInterval(() => this.checkStale(stale), Math.min(stale / 2, 500));
  }

  stop(): void {
    this.stopped = true;
    if (this.retryTimer) clearTimeout(this.retryTimer);
    if (this.staleTimer) clearInterval(this.staleTimer);
    this.retryTimer = this.staleTimer = null;
    this.ws?.close();
    this.ws = null;
    this.setState("closed");
  }

  checkStale(staleAfterMs: number): void {
    if (this.state === "open" && this.now() - this.lastFrameMs > staleAfterMs) this.setState("stale");
  }

  /** Parse and dispatch one frame (public for tests and the benchmark). */
  handleFrame(text: string): void {
    let s: VehicleState;
    try {
      s = JSON.parse(text) as VehicleState;
    } catch {
      this.lastError = "telemetry frame is not JSON";
      return;
    }
    this.latest = s;
    this.frames++;
    this.lastFrameMs = this.now();
    if (this.state === "stale") this.setState("open");
    for (const cb of this.listeners) cb(s);
  }

  private connect(): void {
    // after a failure stay "closed" while retrying, so the banner does not flicker
    if (this.attempt === 0) this.setState("connecting");
    let ws: WebSocket;
    try {
      ws = (this.opts.socketFactory ?? ((u) => new WebSocket(u)))(this.opts.url);
    } catch (e) {
      this.lastError = e instanceof Error ? e.message : String(e);
      this.scheduleRetry();
      return;
    }
    this.ws = ws;
    ws.onopen = () => {
      this.attempt = 0;
      this.lastFrameMs = this.now();
      this.setState("open");
    };
    ws.onmessage = (ev: MessageEvent) => {
      if (typeof ev.data === "string") this.handleFrame(ev.data);
    };
    ws.onclose = () => {
      if (this.ws !== ws) return;
      this.ws = null;
      this.setState("closed");
      if (!this.stopped) this.scheduleRetry();
    };
    ws.onerror = () => {
      this.lastError = "telemetry connection failed";
    };
  }

  private scheduleRetry(): void {
    const delay = backoffMs(this.attempt++, this.opts.maxBackoffMs);
    this.retryTimer = setTimeout(() => {
      this.retryTimer = null;
      if (!this.stopped) this.connect();
    }, delay);
  }
}

export type LinkVerdict = { ok: true } | { ok: false; reason: string };

/** The first connection gets this long before the banner calls the ground station unreachable. */
export const CONNECT_GRACE_MS = 3000;

/** Is there a live link to the vehicle? Combines the ground-station socket and the MAVLink link.
 * `sinceStartMs`: time since the page started the stream (no banner flash while connecting). */
export function linkVerdict(stream: StreamState, latest: VehicleState | null, sinceStartMs = Infinity): LinkVerdict {
  const starting = sinceStartMs < CONNECT_GRACE_MS;
  if (starting && !latest && (stream === "connecting" || stream === "open")) return { ok: true };
  if (stream === "closed" || stream === "connecting") {
    return { ok: false, reason: "Ground station unreachable: no telemetry connection (retrying)." };
  }
  if (stream === "stale") return { ok: false, reason: "Telemetry stopped: no data from the ground station for over 2 s." };
  if (!latest) return { ok: false, reason: "Waiting for the first telemetry frame." };
  const link = latest.link;
  if (!link) return { ok: false, reason: "Waiting for the vehicle." }; // the server always sends it
  if (link.state === "lost") {
    const ago = link.last_heartbeat_s;
    return { ok: false, reason: `Vehicle link lost${ago != null ? `: last heartbeat ${ago.toFixed(1)} s ago` : ""} (${link.url}).` };
  }
  if (link.state === "waiting") return { ok: false, reason: `Waiting for the vehicle on ${link.url}.` };
  return { ok: true };
}
