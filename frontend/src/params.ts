// Client-side check of a parameter value before PUT /api/params/{name}; the vehicle still
// decides (its ranges live in its parameter store) and the reason it gives is shown as is.

export type ParamCheck = { ok: true; value: number } | { ok: false; error: string };

const INT32_MIN = -(2 ** 31);
const INT32_MAX = 2 ** 31 - 1;

export function checkParamInput(text: string, type: "float" | "int32"): ParamCheck {
  const s = text.trim();
  if (s === "") return { ok: false, error: "Enter a value." };
  if (!/^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$/.test(s)) return { ok: false, error: `"${s}" is not a number.` };
  const v = Number(s);
  if (!Number.isFinite(v)) return { ok: false, error: `"${s}" is not a finite number.` };
  if (type === "int32") {
    if (!Number.isInteger(v)) return { ok: false, error: `This parameter is an integer; "${s}" is not.` };
    if (v < INT32_MIN || v > INT32_MAX) return { ok: false, error: `${s} is outside the int32 range.` };
  } else if (Math.abs(v) > 3.4028234663852886e38) {
    return { ok: false, error: `${s} does not fit in a 32-bit float.` };
  }
  return { ok: true, value: v };
}

// --- display of values and metadata (PX4's parameter metadata, GET /api/params/metadata) ---

/** The metadata fields the editor uses (generated ParamMeta, repeated so this module stays
 * free of the generated types for its unit tests). */
export interface ParamMetaLike {
  name: string;
  shortDesc?: string;
  longDesc?: string;
  units?: string;
  min?: number | null;
  max?: number | null;
  default?: number | null;
  group?: string;
  decimalPlaces?: number | null;
  values?: { value: number; description: string }[];
  bitmask?: { index: number; description: string }[];
}

/** The shortest decimal that reads back as the same float32: 0.07, not 0.07000000029802322
 * (what a float32 0.07 is as a double). Integers and non-finite values as they are. */
export function float32Text(v: number): string {
  if (!Number.isFinite(v) || Number.isInteger(v)) return String(v);
  const f = Math.fround(v);
  for (let p = 1; p <= 9; p++) { // 9 significant digits always identify a float32
    const s = Number(f.toPrecision(p));
    if (Math.fround(s) === f) return String(s);
  }
  return String(f);
}

export function paramValueText(value: number, type: "float" | "int32"): string {
  return type === "int32" ? String(Math.trunc(value)) : float32Text(value);
}

/** Differs from the metadata's default, compared at float32 (what the vehicle stores). */
export function isModified(value: number, meta: ParamMetaLike | undefined): boolean {
  if (meta?.default == null) return false;
  return Math.fround(value) !== Math.fround(meta.default);
}

export function rangeText(meta: ParamMetaLike | undefined, type: "float" | "int32"): string {
  if (!meta || (meta.min == null && meta.max == null)) return "";
  const lo = meta.min == null ? "" : paramValueText(meta.min, type);
  const hi = meta.max == null ? "" : paramValueText(meta.max, type);
  return `${lo} … ${hi}`;
}

/** Every word of the query in the name, the short or the long description (any case). */
export function paramMatches(name: string, meta: ParamMetaLike | undefined, query: string): boolean {
  const words = query.toLowerCase().split(/\s+/).filter(Boolean);
  if (!words.length) return true;
  const hay = `${name} ${meta?.shortDesc ?? ""} ${meta?.longDesc ?? ""}`.toLowerCase();
  return words.every((w) => hay.includes(w));
}

/** Parameters by metadata group (unknown ones in "Other"), groups and names sorted. */
export function groupParams<T extends { name: string }>(params: T[], meta: Map<string, ParamMetaLike>): [string, T[]][] {
  const groups = new Map<string, T[]>();
  for (const p of params) {
    const g = meta.get(p.name)?.group || "Other";
    const list = groups.get(g) ?? [];
    list.push(p);
    groups.set(g, list);
  }
  return [...groups.entries()]
    .sort(([a], [b]) => a.localeCompare(b))
    .map(([g, list]) => [g, list.sort((a, b) => a.name.localeCompare(b.name))]);
}

/** ``value`` with bit ``index`` set or cleared (a bitmask parameter, int32). */
export function withBit(value: number, index: number, on: boolean): number {
  const bit = 2 ** index;
  const has = Math.floor(value / bit) % 2 === 1;
  if (on === has) return value;
  return on ? value + bit : value - bit;
}

export function hasBit(value: number, index: number): boolean {
  return Math.floor(value / 2 ** index) % 2 === 1;
}

/** One row of a loaded .params file's difference (POST /api/params/file/diff). */
export interface FileChange { line: number; name: string; type: "float" | "int32"; current: number; file_value: number }

/** The changes to apply: those ticked, in file order. */
export function selectedChanges(changes: FileChange[], ticked: ReadonlySet<string>): FileChange[] {
  return changes.filter((c) => ticked.has(c.name)).sort((a, b) => a.line - b.line);
}
