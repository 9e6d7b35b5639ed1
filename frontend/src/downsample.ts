// Largest-Triangle-Three-Buckets (Steinarsson 2013): keeps the visual shape of a series with
// far fewer points, so a long flight draws fast. Indices are shared across series so all plots
// of a report use the same time samples.

/** Indices (ascending) chosen by LTTB on (x, y); null/NaN y count as 0 for the choice only. */
export function lttbIndices(x: ArrayLike<number>, y: ArrayLike<number | null>, threshold: number): number[] {
  const n = x.length;
  if (threshold >= n || threshold < 3) return Array.from({ length: n }, (_, i) => i);
  const val = (i: number) => {
    const v = y[i];
    return v == null || !Number.isFinite(v) ? 0 : v;
  };
  const out: number[] = [0];
  const bucket = (n - 2) / (threshold - 2);
  let a = 0;
  for (let b = 0; b < threshold - 2; b++) {
    // mean of the next bucket
    const nStart = Math.floor((b + 1) * bucket) + 1;
    const nEnd = Math.min(Math.floor((b + 2) * bucket) + 1, n);
    let ax = 0;
    let ay = 0;
    for (let i = nStart; i < nEnd; i++) { ax += x[i]; ay += val(i); }
    const cnt = Math.max(nEnd - nStart, 1);
    ax /= cnt;
    ay /= cnt;
    const start = Math.floor(b * bucket) + 1;
    const end = Math.floor((b + 1) * bucket) + 1;
    let best = start;
    let bestArea = -1;
    for (let i = start; i < end; i++) {
      const area = Math.abs((x[a] - ax) * (val(i) - val(a)) - (x[a] - x[i]) * (ay - val(a)));
      if (area > bestArea) { bestArea = area; best = i; }
    }
    out.push(best);
    a = best;
  }
  out.push(n - 1);
  return out;
}

/** Uniform stride indices, first and last included. */
export function strideIndices(n: number, maxPoints: number): number[] {
  if (n <= maxPoints) return Array.from({ length: n }, (_, i) => i);
  const step = (n - 1) / (maxPoints - 1);
  return Array.from({ length: maxPoints }, (_, k) => Math.round(k * step));
}

export function pick<T>(values: ArrayLike<T>, idx: number[]): T[] {
  return idx.map((i) => values[i]);
}
