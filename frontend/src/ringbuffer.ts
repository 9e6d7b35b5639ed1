// Fixed-capacity time series for the live plots: O(1) push, no allocation per sample, read
// back oldest -> newest in uPlot's column layout ([t[], s1[], s2[], ...]); NaN marks "not
// reported" and reads back as null so uPlot draws a gap.

export class SeriesRing {
  readonly capacity: number;
  readonly columns: number;
  private readonly data: Float64Array[];
  private head = 0; // index of the next write
  private count = 0;

  /** `columns` value columns besides time. */
  constructor(capacity: number, columns: number) {
    if (!Number.isInteger(capacity) || capacity < 1) throw new RangeError(`capacity must be a positive integer, got ${capacity}`);
    if (!Number.isInteger(columns) || columns < 0) throw new RangeError(`columns must be >= 0, got ${columns}`);
    this.capacity = capacity;
    this.columns = columns;
    this.data = Array.from({ length: columns + 1 }, () => new Float64Array(capacity));
  }

  get length(): number {
    return this.count;
  }

  clear(): void {
    this.head = 0;
    this.count = 0;
  }

  /** Append one sample; a time earlier than the last one (vehicle reboot) restarts the buffer,
   * the same time again (a frozen state while the link is lost) replaces the last sample. */
  push(t: number, values: ArrayLike<number | null | undefined>): void {
    if (values.length !== this.columns) throw new RangeError(`expected ${this.columns} values, got ${values.length}`);
    if (this.count > 0) {
      const last = this.lastTime();
      if (t < last) this.clear();
      else if (t === last) {
        this.head = (this.head - 1 + this.capacity) % this.capacity;
        this.count--;
      }
    }
    this.data[0][this.head] = t;
    for (let c = 0; c < this.columns; c++) {
      const v = values[c];
      this.data[c + 1][this.head] = v == null || !Number.isFinite(v) ? NaN : v;
    }
    this.head = (this.head + 1) % this.capacity;
    if (this.count < this.capacity) this.count++;
  }

  lastTime(): number {
    if (this.count === 0) return NaN;
    return this.data[0][(this.head - 1 + this.capacity) % this.capacity];
  }

  /** Columns oldest -> newest, time first; NaN values as null. */
  toColumns(): (number | null)[][] {
    const start = (this.head - this.count + this.capacity) % this.capacity;
    return this.data.map((col, ci) => {
      const out: (number | null)[] = new Array(this.count);
      for (let i = 0; i < this.count; i++) {
        const v = col[(start + i) % this.capacity];
        out[i] = ci > 0 && Number.isNaN(v) ? null : v;
      }
      return out;
    });
  }
}
