// Stale values on the Live page. The ground station rejects a vehicle message whose numbers
// cannot be measurements (NaN, inf, out of range); what it would have set keeps its last good
// value and the VehicleState field is named in `stale` (backend/voliro_gcs/state/decode.py,
// STALE_FIELDS). Such a value is shown marked, never as fresh.

import type { VehicleState } from "./types";

export const STALE_TITLE = "last good value; newer messages rejected as implausible";

/** The Live page's tiles that can show a stale value. */
export type LiveTile =
  | "position" | "setpoint" | "velocity" | "attitude" | "posErr" | "attErr"
  | "etaP" | "etaF" | "power" | "rotors" | "tilts";

/** The VehicleState fields each tile is computed from: stale when any of them is. η_P is
 * computed from the total power, η_f from the rotor speeds and the tilt angles. */
export const TILE_FIELDS: Readonly<Record<LiveTile, readonly string[]>> = {
  position: ["position_m"],
  setpoint: ["setpoint"],
  velocity: ["velocity_m_s"],
  attitude: ["euler_deg"],
  posErr: ["tracking"],
  attErr: ["tracking"],
  etaP: ["total_power_w"],
  etaF: ["rotors", "arms"],
  power: ["total_power_w"],
  rotors: ["rotors"],
  tilts: ["arms"],
};

/** The tiles showing a last good value in this state. */
export function staleTiles(s: Pick<VehicleState, "stale">): Set<LiveTile> {
  const stale = new Set(s.stale ?? []);
  const tiles = Object.keys(TILE_FIELDS) as LiveTile[];
  return new Set(tiles.filter((t) => TILE_FIELDS[t].some((f) => stale.has(f))));
}

/** How a value is marked: the "stale" class and its explanation, or neither. */
export function staleMark(isStale: boolean): { stale: boolean; title: string | null } {
  return isStale ? { stale: true, title: STALE_TITLE } : { stale: false, title: null };
}

/** "Rejected telemetry: ATTITUDE_QUATERNION 3, LOCAL_POSITION_NED 5." by message type, or ""
 * when nothing was rejected (the line is then hidden). */
export function rejectedLine(rejected: VehicleState["rejected_messages"]): string {
  const parts = Object.entries(rejected ?? {})
    .filter(([, n]) => n > 0)
    .sort(([a], [b]) => a.localeCompare(b))
    .map(([type, n]) => `${type} ${n}`);
  return parts.length ? `Rejected telemetry: ${parts.join(", ")}.` : "";
}
