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
