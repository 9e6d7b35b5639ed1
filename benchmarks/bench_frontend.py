"""Browser app speed in Debian's headless Chromium against the real simulator + ground station.

Prints one JSON object per line, each with its figure and a baseline measured in the same run:
- first_telemetry_ms: page load to the first telemetry frame painted on Live; baseline: load
  of an empty page from the same origin.
- live_plot_fps: redraws per second of the Live plots (position, tracking, six tilt plots) at
  50 Hz telemetry; baseline: a blank-canvas requestAnimationFrame loop (the display's rate).
- report_draw_ms: load to all 7 plots and 7 maps painted for a 10-minute flight report at the
  backend's 2,000-point cap; baseline: the same page with an empty series (fixed cost: maps
  from the backend, layout). The report is built here (600 s of smooth signals) because
  recording a real 10-minute flight takes 10 minutes at speed 1; its size and shape are what
  the backend sends, and it is answered inside the page (fetch shim) so that its 1.5 MB do not
  cross Playwright's driver.

Run: `uv run python benchmarks/bench_frontend.py` (needs frontend/dist built and Chromium).
"""

from __future__ import annotations

import json
import math
import signal
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _support.browser_stack import browser_context, missing_piece, start_stack, wait_for

REPEATS = 5
FPS_WINDOW_S = 5.0
REPORT_POINTS = 2000  # the backend's downsampling cap (docs/api.md)
REPORT_DURATION_S = 600.0
EMPTY_HTML = "<!doctype html><html><head><title>empty</title></head><body></body></html>"
BLANK_CANVAS_LOOP = """async (ms) => {
  const c = document.createElement('canvas'); c.width = 600; c.height = 200;
  document.body.appendChild(c);
  const ctx = c.getContext('2d');
  let n = 0; const t0 = performance.now();
  await new Promise((done) => {
    const f = () => { ctx.clearRect(0, 0, 600, 200); n++;
      if (performance.now() - t0 < ms) requestAnimationFrame(f); else done(); };
    requestAnimationFrame(f);
  });
  return n / ((performance.now() - t0) / 1000);
}"""


def emit(**fields: Any) -> None:
    print(json.dumps({"benchmark": "frontend", **fields}), flush=True)


def marks(page: Any) -> dict[str, Any]:
    return dict(page.evaluate("() => ({...window.__voliroPerf, now: performance.now()})"))


def empty_load_ms(page: Any, base: str) -> float:
    page.goto(f"{base}/__bench_empty")
    return float(page.evaluate("() => performance.getEntriesByType('navigation')[0].loadEventEnd"))


def first_telemetry_ms(ctx: Any, base: str, query: str) -> tuple[list[float], list[float]]:
    page = ctx.new_page()
    page.route(
        f"{base}/__bench_empty", lambda r: r.fulfill(body=EMPTY_HTML, content_type="text/html")
    )
    app, empty = [], []
    for _ in range(REPEATS):
        empty.append(empty_load_ms(page, base))
        page.goto("about:blank")
        page.goto(f"{base}/{query}#/live")
        page.wait_for_function(
            "() => window.__voliroPerf && window.__voliroPerf.firstTelemetryMs !== null",
            timeout=30_000,
        )
        app.append(float(marks(page)["firstTelemetryMs"]))
        page.goto("about:blank")
    page.close()
    return app, empty


def bench_first_telemetry(ctx: Any, base: str) -> None:
    app, empty = first_telemetry_ms(ctx, base, "?view3d=0")
    with_3d, _ = first_telemetry_ms(ctx, base, "")
    emit(
        name="first_telemetry_ms",
        value=round(statistics.median(app), 1),
        with_3d_view_software_gl=round(statistics.median(with_3d), 1),
        baseline_name="empty_page_load_ms",
        baseline=round(statistics.median(empty), 1),
        runs=REPEATS,
        unit="ms",
    )


def live_fps(ctx: Any, base: str, query: str) -> tuple[float, float]:
    page = ctx.new_page()
    page.goto(f"{base}/?rate_hz=50{query}#/live")
    page.wait_for_function("() => window.__voliroPerf.telemetryFrames > 20", timeout=60_000)
    time.sleep(1.0)  # plots filled, ResizeObserver settled
    a = marks(page)
    time.sleep(FPS_WINDOW_S)
    b = marks(page)
    dt_s = (b["now"] - a["now"]) / 1000
    page.close()
    fps = (b["liveFrames"] - a["liveFrames"]) / dt_s
    return fps, (b["telemetryFrames"] - a["telemetryFrames"]) / dt_s


def bench_live_fps(ctx: Any, base: str) -> None:
    page = ctx.new_page()
    page.route(
        f"{base}/__bench_empty", lambda r: r.fulfill(body=EMPTY_HTML, content_type="text/html")
    )
    page.goto(f"{base}/__bench_empty")
    baseline = float(page.evaluate(BLANK_CANVAS_LOOP, FPS_WINDOW_S * 1000))
    page.close()
    fps, tel_hz = live_fps(ctx, base, "&view3d=0")
    # with the 3D view, viser's WebGL renders in software here (no GPU) in the page's process
    fps_3d, tel_hz_3d = live_fps(ctx, base, "")
    emit(
        name="live_plot_fps",
        value=round(fps, 1),
        telemetry_hz=round(tel_hz, 1),
        plots=8,
        with_3d_view_software_gl=round(fps_3d, 1),
        telemetry_hz_with_3d_view=round(tel_hz_3d, 1),
        baseline_name="blank_canvas_raf_fps",
        baseline=round(baseline, 1),
        window_s=FPS_WINDOW_S,
        unit="fps",
    )


def synthetic_report(flight_id: str, n: int, duration_s: float) -> dict[str, Any]:
    """A report of the shape the backend sends; smooth signals so the plots do real work."""
    t = [duration_s * i / max(n - 1, 1) for i in range(n)]
    circ = [
        [0.8 * math.cos(x / 20), 0.8 * math.sin(x / 20), 1.5 + 0.2 * math.sin(x / 7)] for x in t
    ]
    att = [[20 * math.sin(x / 15), 10 * math.cos(x / 11), (x * 3) % 360 - 180] for x in t]
    tilt = [[0.6 * math.sin(x / 9 + i) for i in range(6)] for x in t]
    return {
        "flight_id": flight_id,
        "duration_s": duration_s,
        "metrics": {
            "pos_err_rms_m": 0.02,
            "pos_err_max_m": 0.08,
            "att_err_rms_deg": 0.8,
            "att_err_max_deg": 3.1,
            "energy_j": 2.9e5,
            "eta_p_mean": 0.95,
            "eta_f_mean": 0.97,
            "time_near_singularity_s": 4.0,
        },
        "series": {
            "t_s": t,
            "position_m": circ,
            "setpoint_position_m": [[p[0] + 0.01, p[1], p[2]] for p in circ],
            "euler_deg": att,
            "setpoint_euler_deg": att,
            "tilt_meas_rad": tilt,
            "tilt_cmd_rad": [[a + 0.01 for a in row] for row in tilt],
            "rotor_power_w": [[40 + 5 * math.sin(x / 13 + j) for j in range(12)] for x in t],
            "battery_voltage_v": [25.2 - 3 * x / duration_s for x in t],
            "battery_remaining": [1 - 0.8 * x / duration_s for x in t],
            "eta_p": [0.95 + 0.03 * math.sin(x / 30) for x in t],
            "eta_f": [0.97 + 0.02 * math.cos(x / 30) for x in t],
            "pos_err_m": [0.02 + 0.01 * abs(math.sin(x)) for x in t],
            "att_err_deg": [0.8 + 0.5 * abs(math.sin(x / 3)) for x in t],
        },
        "hover_points": {
            "force_dir_b": [[math.sin(k / 10), 0.0, math.cos(k / 10)] for k in range(60)],
            "eta_p": [0.9] * 60,
            "eta_f": [0.95] * 60,
            "power_w": [450.0] * 60,
        },
    }


FETCH_SHIM = """(() => {
  const path = %s, body = %s, orig = window.fetch.bind(window);
  const headers = {"Content-Type": "application/json"};
  window.fetch = (input, init) => String(input).endsWith(path)
    ? Promise.resolve(new Response(body, {status: 200, headers}))
    : orig(input, init);
})();"""


def report_draw_ms(ctx: Any, base: str, flight_id: str, body: str) -> tuple[float, int]:
    """Load to drawn; the report is answered inside the page (an in-page fetch shim), so its
    1.5 MB do not cross Playwright's driver, and the maps come from the real backend."""
    page = ctx.new_page()
    page.add_init_script(
        FETCH_SHIM % (json.dumps(f"/api/flights/{flight_id}/report"), json.dumps(body))
    )
    page.goto(f"{base}/#/flights/{flight_id}")
    page.wait_for_function("() => window.__voliroPerf.reportDrawnMs !== null", timeout=60_000)
    ms = float(marks(page)["reportDrawnMs"])
    n_maps = page.locator("figure.map canvas").count()
    page.close()
    return ms, n_maps


def bench_report(ctx: Any, base: str) -> None:
    full = json.dumps(synthetic_report("bench-10min", REPORT_POINTS, REPORT_DURATION_S))
    empty = json.dumps(synthetic_report("bench-empty", 0, 0.0))
    report_draw_ms(ctx, base, "bench-warm", full)  # warm the backend's map cache and the JIT
    fig = [report_draw_ms(ctx, base, "bench-10min", full) for _ in range(REPEATS)]
    base_ms = [report_draw_ms(ctx, base, "bench-empty", empty) for _ in range(REPEATS)]
    emit(
        name="report_draw_ms",
        value=round(statistics.median(m for m, _ in fig), 1),
        flight_s=REPORT_DURATION_S,
        points=REPORT_POINTS,
        # 7 when GET /api/analysis/maps works; fewer means the figure lacks the maps' cost
        maps_drawn=min(n for _, n in fig),
        baseline_name="report_empty_series_ms",
        baseline=round(statistics.median(m for m, _ in base_ms), 1),
        runs=REPEATS,
        unit="ms",
    )


def main() -> int:
    # SIGTERM (make, CI) must still stop the services in the finally below
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    why = missing_piece()
    if why:
        emit(name="skipped", reason=why)
        return 0
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory(prefix="bench_frontend_") as tmp:
        stack = start_stack(Path(tmp), speed=1.0)
        try:
            wait_for(lambda: stack.state()["time_s"] > 0, 30, "vehicle time", stack)
            with sync_playwright() as pw, browser_context(pw, Path(tmp) / "profile") as ctx:
                base = stack.api_url
                bench_first_telemetry(ctx, base)
                bench_live_fps(ctx, base)
                bench_report(ctx, base)
        finally:
            stack.stop_all()
    return 0


if __name__ == "__main__":
    sys.exit(main())
