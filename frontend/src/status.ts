// Honest status: what the header and the Live page say about the vehicle, as pure functions
// of the state (tests/status.test.ts). Flight time from the vehicle's arm time (the ground
// station's, so a reload does not restart it), header values marked stale while the link is
// down, a warning when the vehicle's clock falls behind, human names for missing quantities,
// and action messages scoped to their action and flight.

import { fmtDuration } from "./format";
import type { VehicleState } from "./types";

/** One table of human names for the VehicleState fields named in `not_reported`. */
export const QUANTITY_NAMES: Readonly<Record<string, string>> = {
  mode: "flight mode",
  landed: "landed state",
  position_m: "position",
  velocity_m_s: "velocity",
  quat_wxyz: "attitude",
  angular_velocity_rad_s: "body rates",
  "battery.voltage_v": "battery voltage",
  "battery.current_a": "battery current",
  "battery.remaining": "battery charge",
  "battery.energy_used_j": "battery energy used",
  "rotors.rpm": "rotor speeds",
  "rotors.voltage_v": "rotor voltages",
  "rotors.current_a": "rotor currents",
  "rotors.power_w": "rotor power",
  "arms.tilt_cmd_rad": "commanded tilt angles",
  "arms.tilt_meas_rad": "measured tilt angles",
  total_power_w: "total power",
  setpoint: "setpoint",
  wrench: "desired and achieved wrench",
  "efficiency.eta_p": "power efficiency η_P",
  "efficiency.eta_f": "force efficiency η_f",
  tracking: "tracking error",
};

/** Quantities that exist only in flight (computed while airborne, or tracked setpoints). */
export const IN_FLIGHT_ONLY: ReadonlySet<string> = new Set(["efficiency.eta_p", "efficiency.eta_f", "tracking", "setpoint"]);

export const quantityName = (field: string): string => QUANTITY_NAMES[field] ?? field.replace(/[._]/g, " ");

export function airborne(s: Pick<VehicleState, "armed" | "landed">): boolean {
  return s.armed && s.landed === false;
}

/** The "not reported" line: human names; in-flight quantities left out on the ground. */
export function notReportedLine(s: Pick<VehicleState, "not_reported" | "armed" | "landed">): string {
  const flying = airborne(s);
  const names = (s.not_reported ?? []).filter((f) => flying || !IN_FLIGHT_ONLY.has(f)).map(quantityName);
  const parts: string[] = [];
  if (names.length) parts.push(`Not reported by this vehicle: ${names.join(", ")}.`);
  if (!flying) parts.push("Efficiency and tracking error are computed in flight.");
  return parts.join(" ");
}

/** Header flight time: the vehicle's seconds since it armed; the last flight's once disarmed. */
export function flightTimeText(s: Pick<VehicleState, "armed" | "flight_time_s"> | null): string {
  const t = s?.flight_time_s;
  if (t == null) return "flight time: —";
  return s?.armed ? `flight time: ${fmtDuration(t)}` : `last flight: ${fmtDuration(t)}`;
}

/** How the header's vehicle pills (mode, armed, battery) are marked: stale while the link
 * (or the telemetry) is down, with the age of the last heartbeat. */
export function headerStale(linkOk: boolean, s: Pick<VehicleState, "link"> | null): { stale: boolean; title: string | null } {
  if (linkOk || !s) return { stale: false, title: null };
  const ago = s.link?.last_heartbeat_s;
  return { stale: true, title: `last known value${ago != null ? `, ${ago.toFixed(0)} s ago` : ""}: the link is down` };
}

/** The real-time warning: the vehicle's clock (simulator or link) runs behind the ground
 * station's; "" when it keeps up or is not measured yet. */
export function clockWarning(s: Pick<VehicleState, "clock"> | null): string {
  const c = s?.clock;
  if (!c || !c.behind || c.rate == null) return "";
  return `Vehicle clock at ${c.rate.toFixed(2)}× real time (over ${c.window_s.toFixed(0)} s): the simulator or the link is falling behind; trajectories are refused below 0.75×.`;
}

/** An action's message ("Flying …", "Aborted …") that belongs to that action and to the flight
 * it was shown in: the next action replaces it, a new flight (a new arm time) clears it. */
export class ScopedMessage {
  private flight: number | null | undefined = undefined;
  text: { kind: "ok" | "error" | "info"; text: string } | null = null;

  /** Show a new action's message (the flight it belongs to: the current arm time). */
  show(kind: "ok" | "error" | "info", text: string, armedSince: number | null | undefined): void {
    this.text = { kind, text };
    this.flight = armedSince ?? null;
  }

  clear(): void {
    this.text = null;
    this.flight = undefined;
  }

  /** A new state: true when the message was cleared by it (another flight started). */
  update(s: Pick<VehicleState, "armed_since_unix_s">): boolean {
    if (this.text === null || this.flight === undefined) return false;
    const now = s.armed_since_unix_s ?? null;
    if (now !== null && now !== this.flight) {
      this.clear();
      return true;
    }
    return false;
  }
}
