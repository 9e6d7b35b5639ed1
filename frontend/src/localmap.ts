// Local map maths (GPS flights): metres east/north of home to picture pixels, the scale bar, the
// track. Pure, no DOM (tests/localmap.test.ts). No tiles: no network.

export interface EN { e: number; n: number }
export interface MapView { ce: number; cn: number; halfSpanM: number }

export const MIN_HALF_SPAN_M = 5; // the map never zooms in closer than ±5 m around what it shows
export const MARGIN = 1.2; // the outermost point sits inside 1/1.2 of the half span

/** The square view showing home (0, 0) and every point, centred on their bounding box. */
export function mapView(points: readonly EN[], minHalfSpanM = MIN_HALF_SPAN_M): MapView {
  let minE = 0, maxE = 0, minN = 0, maxN = 0;
  for (const p of points) {
    minE = Math.min(minE, p.e); maxE = Math.max(maxE, p.e);
    minN = Math.min(minN, p.n); maxN = Math.max(maxN, p.n);
  }
  const half = Math.max(minHalfSpanM, (MARGIN * Math.max(maxE - minE, maxN - minN)) / 2);
  return { ce: (minE + maxE) / 2, cn: (minN + maxN) / 2, halfSpanM: half };
}

/** Pixel of a point in a sizePx square picture, y down, north up. */
export function toPx(p: EN, v: MapView, sizePx: number): { x: number; y: number } {
  const k = sizePx / (2 * v.halfSpanM);
  return { x: sizePx / 2 + (p.e - v.ce) * k, y: sizePx / 2 - (p.n - v.cn) * k };
}

/** The longest 1-2-5 × 10^k metres not above maxM (a scale bar's length). */
export function niceLength(maxM: number): number {
  if (!(maxM > 0) || !Number.isFinite(maxM)) return 0;
  const p = 10 ** Math.floor(Math.log10(maxM));
  for (const m of [5, 2, 1]) if (m * p <= maxM) return m * p;
  return p;
}

export function fmtMetres(m: number): string {
  return m >= 1000 ? `${m / 1000} km` : m >= 1 ? `${m} m` : `${Math.round(m * 100)} cm`;
}

/** A track of points at least minStepM apart, the last maxPoints kept. */
export class Track {
  readonly points: EN[] = [];
  constructor(readonly minStepM = 0.2, readonly maxPoints = 2000) {}
  /** true when the point was kept */
  push(p: EN): boolean {
    const last = this.points[this.points.length - 1];
    if (last && Math.hypot(p.e - last.e, p.n - last.n) < this.minStepM) return false;
    this.points.push({ e: p.e, n: p.n });
    if (this.points.length > this.maxPoints) this.points.shift();
    return true;
  }
  clear(): void { this.points.length = 0; }
}
