// Units at the user-facing edge: SI inside, labelled text out. null = "not reported".

export const NOT_REPORTED = "n/a";

export function fmtNum(v: number | null | undefined, digits = 2, unit = ""): string {
  if (v == null || !Number.isFinite(v)) return NOT_REPORTED;
  const s = v.toFixed(digits);
  // "-0.00" reads as a sign error
  const clean = /^-0(\.0+)?$/.test(s) ? s.slice(1) : s;
  return unit ? `${clean} ${unit}` : clean;
}

export const radToDeg = (rad: number): number => (rad * 180) / Math.PI;

export function fmtDeg(rad: number | null | undefined, digits = 1): string {
  return rad == null ? NOT_REPORTED : fmtNum(radToDeg(rad), digits, "°");
}

export function fmtPower(w: number | null | undefined): string {
  if (w == null || !Number.isFinite(w)) return NOT_REPORTED;
  return Math.abs(w) >= 1000 ? fmtNum(w / 1000, 2, "kW") : fmtNum(w, 1, "W");
}

export function fmtEnergy(j: number | null | undefined): string {
  if (j == null || !Number.isFinite(j)) return NOT_REPORTED;
  const wh = j / 3600;
  const main = Math.abs(j) >= 1000 ? fmtNum(j / 1000, 1, "kJ") : fmtNum(j, 0, "J");
  return `${main} (${fmtNum(wh, wh < 10 ? 2 : 1, "Wh")})`;
}

/** m:ss below an hour, h:mm:ss above. */
export function fmtDuration(s: number | null | undefined): string {
  if (s == null || !Number.isFinite(s) || s < 0) return NOT_REPORTED;
  const total = Math.floor(s);
  const h = Math.floor(total / 3600);
  const m = Math.floor((total % 3600) / 60);
  const sec = total % 60;
  const pad = (n: number) => String(n).padStart(2, "0");
  return h > 0 ? `${h}:${pad(m)}:${pad(sec)}` : `${m}:${pad(sec)}`;
}

export function fmtBytes(n: number | null | undefined): string {
  if (n == null || !Number.isFinite(n) || n < 0) return NOT_REPORTED;
  if (n < 1024) return `${n} B`;
  const units = ["KiB", "MiB", "GiB"];
  let v = n / 1024;
  let i = 0;
  while (v >= 1024 && i < units.length - 1) { v /= 1024; i++; }
  return `${v.toFixed(v < 10 ? 1 : 0)} ${units[i]}`;
}

/** A fraction 0..1 as a percentage. */
export function fmtPercent(frac: number | null | undefined, digits = 0): string {
  if (frac == null || !Number.isFinite(frac)) return NOT_REPORTED;
  return `${(frac * 100).toFixed(digits)} %`;
}

/** ISO 8601 time as local "YYYY-MM-DD HH:MM:SS". */
export function fmtDate(iso: string | null | undefined): string {
  if (!iso) return NOT_REPORTED;
  const d = new Date(iso);
  if (Number.isNaN(d.getTime())) return iso;
  const pad = (n: number) => String(n).padStart(2, "0");
  return `${d.getFullYear()}-${pad(d.getMonth() + 1)}-${pad(d.getDate())} ${pad(d.getHours())}:${pad(d.getMinutes())}:${pad(d.getSeconds())}`;
}

/** A number with at most `maxDecimals` decimals and no trailing zeros or float noise:
 * 2.7560000000000002 -> "2.756", 1.5 -> "1.5", 10 -> "10". */
export function fmtTrim(v: number | null | undefined, maxDecimals = 3): string {
  if (v == null || !Number.isFinite(v)) return NOT_REPORTED;
  const n = Number(v.toFixed(maxDecimals));
  return String(Object.is(n, -0) ? 0 : n);
}
