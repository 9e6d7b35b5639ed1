"""`voliro-sim campaign report DIR`: a campaign's results summarised with DuckDB.

Per metric: count, mean, std, p5/p50/p95, min, max over the flights that produced metrics;
the flights by status with the failures' reasons; and the Pareto front of the campaign's two
objectives (default tracking RMS against energy; crashed flights excluded).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from voliro_core.analysis.pareto import OBJECTIVES, pareto_axes, pareto_front

from voliro_sim.campaign.flight import METRICS
from voliro_sim.campaign.store import MANIFEST, PARTS, StoreError

SUMMARY_METRICS = tuple(m for m in METRICS if m != "wall_time_s")


def summarise(out_dir: Path) -> dict[str, Any]:
    import duckdb

    manifest_path = out_dir / MANIFEST
    try:
        manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise StoreError(f"{out_dir} is not a campaign results directory "
                         f"(cannot read {manifest_path}: {exc})") from exc
    parts = sorted((out_dir / PARTS).glob("flight-*.parquet"))
    summary: dict[str, Any] = {"name": manifest["name"], "spec_hash": manifest["spec_hash"],
                               "flights": manifest["flights"], "finished": len(parts),
                               "status": {}, "failures": [], "metrics": {}, "pareto": None}
    if not parts:
        return summary
    con = duckdb.connect()
    files = ", ".join("'" + str(p).replace("'", "''") + "'" for p in parts)
    con.execute(f"CREATE VIEW f AS SELECT * FROM read_parquet([{files}])")
    summary["status"] = dict(con.execute(
        "SELECT status, count(*) FROM f GROUP BY status ORDER BY status").fetchall())
    summary["failures"] = [
        {"index": i, "status": s, "trajectory": t, "reason": r}
        for i, s, t, r in con.execute(
            'SELECT "index", status, trajectory, failure FROM f WHERE status <> \'ok\' '
            'ORDER BY "index" LIMIT 20').fetchall()]
    for m in SUMMARY_METRICS:
        row = con.execute(
            f'SELECT count("{m}"), avg("{m}"), stddev_samp("{m}"), '
            f'quantile_cont("{m}", 0.05), median("{m}"), quantile_cont("{m}", 0.95), '
            f'min("{m}"), max("{m}") FROM f WHERE isfinite("{m}")').fetchone()
        assert row is not None
        keys = ("n", "mean", "std", "p5", "p50", "p95", "min", "max")
        summary["metrics"][m] = dict(zip(keys, row, strict=True))
    a, b = pareto_axes(manifest.get("objectives") or [])
    pts = [(int(i), float(x), float(y)) for i, x, y in con.execute(
        f'SELECT "index", CAST("{a}" AS DOUBLE), CAST("{b}" AS DOUBLE) FROM f '
        f'WHERE status = \'ok\' AND "{a}" IS NOT NULL AND "{b}" IS NOT NULL').fetchall()]
    front = pareto_front(pts, (OBJECTIVES[a], OBJECTIVES[b]))
    summary["pareto"] = {"x": a, "y": b,
                         "points": [{"index": i, a: x, b: y} for i, x, y in front]}
    return summary


def format_summary(s: dict[str, Any]) -> str:
    def num(v: Any) -> str:
        return f"{v:.4g}" if isinstance(v, float) and math.isfinite(v) else str(v)

    lines = [f"campaign {s['name']}  (spec {s['spec_hash'][:12]})",
             f"flights   {s['finished']}/{s['flights']} finished; "
             + ", ".join(f"{k} {v}" for k, v in s["status"].items())]
    if s["metrics"]:
        lines.append(f"{'metric':26}{'n':>5}{'mean':>11}{'std':>11}{'p5':>11}{'p50':>11}"
                     f"{'p95':>11}{'min':>11}{'max':>11}")
        for m, st in s["metrics"].items():
            lines.append(f"{m:26}{st['n']:>5}" + "".join(
                f"{num(st[k]):>11}" for k in ("mean", "std", "p5", "p50", "p95", "min", "max")))
    for f in s["failures"]:
        reason = (f["reason"] or "").splitlines()[0] if f["reason"] else ""
        lines.append(f"flight {f['index']} ({f['trajectory']}): {f['status']}: {reason}")
    if s["pareto"]:
        p = s["pareto"]
        lines.append(f"Pareto front, {p['x']} vs {p['y']} ({len(p['points'])} flights):")
        for pt in p["points"]:
            lines.append(f"  flight {pt['index']}: {p['x']} {num(pt[p['x']])}, "
                         f"{p['y']} {num(pt[p['y']])}")
    return "\n".join(lines)
