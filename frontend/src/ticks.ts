// Axis ticks for the plots drawn on plain canvases (path views): round steps of 1, 2 or 5
// times a power of ten, as uPlot and most plotting libraries choose them.

/** The smallest step of 1, 2 or 5 x 10^k that puts at most `maxTicks` ticks on [lo, hi]. */
export function niceStep(lo: number, hi: number, maxTicks = 5): number {
  const span = Math.abs(hi - lo);
  if (!Number.isFinite(span) || span === 0) return 1;
  const raw = span / Math.max(1, maxTicks - 1);
  const mag = 10 ** Math.floor(Math.log10(raw));
  for (const m of [1, 2, 5, 10]) if (m * mag >= raw) return m * mag;
  return 10 * mag;
}

/** Tick values on [lo, hi] at a nice step, rounded to the step's decimals (no float noise). */
export function niceTicks(lo: number, hi: number, maxTicks = 5): number[] {
  const a = Math.min(lo, hi), b = Math.max(lo, hi);
  const step = niceStep(a, b, maxTicks);
  const decimals = Math.max(0, -Math.floor(Math.log10(step) + 1e-9));
  const out: number[] = [];
  for (let k = Math.ceil(a / step - 1e-9); k * step <= b + step * 1e-9; k++) {
    const v = Number((k * step).toFixed(decimals));
    out.push(Object.is(v, -0) ? 0 : v);
  }
  return out;
}
