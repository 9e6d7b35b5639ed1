// Shared application context: API client, telemetry stream, token state, flight clock.

import { ApiClient } from "./api";
import { TelemetryStream, type StreamState } from "./telemetry";
import type { Health, VehicleState } from "./types";

/** Time since arming from the ground station's record of the arm (VehicleState.flight_time_s:
 * the vehicle's clock since the HEARTBEAT showed it armed), so a page reload does not restart
 * it; null while disarmed (the header then shows the last flight's, src/status.ts). */
export class FlightClock {
  update(s: Pick<VehicleState, "armed" | "flight_time_s">): number | null {
    return s.armed ? (s.flight_time_s ?? null) : null;
  }
}

export class AppContext {
  readonly api: ApiClient;
  readonly telemetry: TelemetryStream;
  readonly clock = new FlightClock();
  health: Health | null = null;
  flightTimeS: number | null = null;
  private readonly tokenListeners = new Set<(has: boolean) => void>();

  readonly rateHz: number;

  constructor(api: ApiClient, rateHz: number) {
    this.api = api;
    this.rateHz = rateHz;
    this.telemetry = new TelemetryStream({ url: api.wsUrl(`/api/ws/telemetry?rate_hz=${rateHz}`) });
    this.telemetry.onFrame((s) => { this.flightTimeS = this.clock.update(s); });
  }

  get streamState(): StreamState {
    return this.telemetry.state;
  }

  onToken(cb: (has: boolean) => void): () => void {
    this.tokenListeners.add(cb);
    return () => this.tokenListeners.delete(cb);
  }

  setToken(token: string | null): void {
    this.api.tokens.set(token);
    for (const cb of this.tokenListeners) cb(!!token);
  }
}

/** A page: mount into `root`, return the cleanup. */
export type Page = (ctx: AppContext, root: HTMLElement) => () => void;
