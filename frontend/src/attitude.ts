// Attitude-indicator (HUD) maths: pure functions, no DOM (tests/attitude.test.ts).
//
// The state's quaternions are wxyz body FLU -> world ENU and its euler_deg are their z-y'-x''
// Tait-Bryan angles (voliro_core.so3.quat_to_euler_zyx, the project's one Euler formula; the same
// formula below for the setpoint, whose state has a quaternion only). A pilot's instrument reads
// aviation angles, those of the same attitude in NED/FRD (MAVLink ATTITUDE): roll right wing
// down positive (equal in both), pitch nose up positive (the FLU pitch negated) and heading
// clockwise from north (90° minus the ENU yaw, counter-clockwise from east).

export interface HudAngles {
  /** right wing down positive, degrees */
  rollDeg: number;
  /** nose up positive, degrees */
  pitchDeg: number;
  /** clockwise from north, 0 <= heading < 360 degrees */
  headingDeg: number;
}

const DEG = 180 / Math.PI;

/** [roll, pitch, yaw] degrees of a wxyz quaternion, z-y'-x'' (as voliro_core.so3). */
export function eulerZyxDeg(q: readonly number[]): [number, number, number] {
  const [w, x, y, z] = q;
  const roll = Math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y));
  const pitch = Math.asin(Math.max(-1, Math.min(1, 2 * (w * y - z * x))));
  const yaw = Math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z));
  return [roll * DEG, pitch * DEG, yaw * DEG];
}

export function wrap360(deg: number): number {
  const d = deg % 360;
  return d < 0 ? d + 360 : d === 0 ? 0 : d; // never -0
}

/** b - a on the circle, in (-180, 180]. */
export function headingDiff(aDeg: number, bDeg: number): number {
  const d = wrap360(bDeg - aDeg);
  return d > 180 ? d - 360 : d;
}

/** Aviation angles of the state's ENU/FLU euler_deg [roll, pitch, yaw]. */
export function hudAngles(eulerEnuFluDeg: readonly number[]): HudAngles {
  const [roll, pitch, yaw] = eulerEnuFluDeg;
  return { rollDeg: roll, pitchDeg: pitch === 0 ? 0 : -pitch, headingDeg: wrap360(90 - yaw) };
}

export function hudAnglesOfQuat(qWxyz: readonly number[]): HudAngles {
  return hudAngles(eulerZyxDeg(qWxyz));
}

/** SVG transform of the horizon group in an instrument centred on (0, 0), y down: the world
 * turns against the vehicle's roll and drops as the nose rises. */
export function horizonTransform(a: HudAngles, pxPerDeg: number): string {
  return `rotate(${fix(-a.rollDeg)}) translate(0 ${fix(a.pitchDeg * pxPerDeg)})`;
}

/** Ticks of a heading tape centred on headingDeg: {deg, x} every stepDeg within ±halfDeg. */
export function headingTicks(headingDeg: number, halfDeg: number, stepDeg: number, pxPerDeg: number): { deg: number; x: number }[] {
  const out: { deg: number; x: number }[] = [];
  const first = Math.ceil((headingDeg - halfDeg) / stepDeg) * stepDeg;
  for (let d = first; d <= headingDeg + halfDeg + 1e-9; d += stepDeg) out.push({ deg: wrap360(d), x: (d - headingDeg) * pxPerDeg });
  return out;
}

/** Compass name of a tick ("N", "E", ...) or its number. */
export function headingLabel(deg: number): string {
  const names: Record<number, string> = { 0: "N", 90: "E", 180: "S", 270: "W" };
  const r = Math.round(wrap360(deg));
  return names[r % 360] ?? String(r % 360);
}

function fix(v: number): string {
  const s = v.toFixed(2);
  return s === "-0.00" ? "0.00" : s;
}
