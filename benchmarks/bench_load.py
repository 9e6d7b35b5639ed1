"""Load benchmark: the ground station serving many clients while a trajectory flies.

Real services on loopback: `voliro-sim run` (real time) -> a relay process that stamps the
setpoints as the vehicle receives them (loadgen.SetpointRelay) -> `voliro-gcs serve` (its own
process, 3D view on). After take-off the same trajectory is flown twice; while each flies,
a load generator in a process of its own runs for ``LOAD_S``, then the run is aborted:
- baseline: 1 telemetry WebSocket client at 20 Hz + 5 REST ``/api/state`` per s (the app);
- loaded: 50 WebSocket clients at 20 Hz + 50 REST ``/api/state`` per s (issue 11).
Figures (one JSON line each, the loaded case with the same run's baseline):
- ``/api/state`` latency p99 (target < 50 ms);
- the slowest WebSocket client's frames per second (target >= 19);
- the gaps between setpoints arriving at the vehicle, p99 (target <= 8 ms; the stream is
  250 Hz, a gap of 4 ms), with the sender's own record of the same setpoints (the ground
  station's ``setpoint_trace_path``: gaps between its sends, and how late each send was
  against its deadline), so the figure says whether jitter arises in the sender or on the way.
``VOLIRO_LOAD_S`` shortens the loaded window (default 30 s); ``VOLIRO_LOAD_STREAM=thread``
streams from a thread of the ground station instead of its setpoint process (the A/B).
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx
import numpy as np
from loadgen import (
    AUTH,
    GcsProcess,
    LoadProcess,
    LoadResult,
    LoadSpec,
    SetpointRelay,
    cpu_s,
    emit,
    gaps_ms,
    pct,
    summary_ms,
)

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _support.sim_flight import Sim, command, take_off, upload
from _support.waiting import wait_for
from voliro_gcs.offboard.trace import read_trace

LOAD_S = float(os.environ.get("VOLIRO_LOAD_S", "30"))
STREAM = os.environ.get("VOLIRO_LOAD_STREAM", "process")
WS_RATE_HZ = 20.0
BASELINE = {"ws_clients": 1, "rest_per_s": 5.0}
LOADED = {"ws_clients": 50, "rest_per_s": 50.0}
TARGET_STATE_P99_MS = 50.0
TARGET_FRAMES_PER_S = 19.0
TARGET_GAP_P99_MS = 8.0
# Around the hover point (0, 0, 1.5 m): a slow loop with yaw, back to rest at the start; long
# enough for the load generator's start (~10 s, more on a loaded server) and its window; each
# run is aborted (HOLD) once its load is done.
TRAJECTORY_S = LOAD_S + 120.0


def loop_csv(duration_s: float) -> str:
    """A 0.5 m loop with +-45 deg yaw, keyframes every 5 s, starting and ending at rest."""
    n = max(2, round(duration_s / 5.0))
    rows = ["t,x,y,z,qw,qx,qy,qz"]
    for k in range(n + 1):
        phase = 2 * math.pi * k / n
        x, y = 0.5 * math.sin(phase), 0.5 * (1 - math.cos(phase))
        yaw = math.radians(45.0) * math.sin(phase)
        if k in (0, n):
            x = y = yaw = 0.0
        rows.append(
            f"{duration_s * k / n:.3f},{x:.4f},{y:.4f},1.5,"
            f"{math.cos(yaw / 2):.8f},0,0,{math.sin(yaw / 2):.8f}"
        )
    return "\n".join(rows) + "\n"


def sender_side(trace: Path, start: float, end: float) -> dict[str, Any]:
    """The sender's record inside the window: gaps between its sends, lateness, ms."""
    sent, late_s = (np.asarray(v) for v in read_trace(trace))
    inside = (sent >= start) & (sent <= end)
    return {
        "send_gap": summary_ms(np.diff(np.sort(sent[inside])) * 1000.0),
        "send_late": summary_ms(late_s[inside] * 1000.0),
    }


def stream_pid(gcs_pid: int) -> int | None:
    """The ground station's setpoint stream process (`python -m voliro_gcs.offboard.child`)."""
    children = Path(f"/proc/{gcs_pid}/task/{gcs_pid}/children").read_text().split()
    for pid in children:
        with contextlib.suppress(OSError):
            if b"voliro_gcs.offboard.child" in Path(f"/proc/{pid}/cmdline").read_bytes():
                return int(pid)
    return None


def fly_under(
    c: httpx.Client,
    gcs: GcsProcess,
    relay: SetpointRelay,
    traj_id: str,
    load: dict[str, Any],
    pids: dict[str, int],
) -> tuple[LoadResult, list[float], dict[str, Any]]:
    """Execute the trajectory; once it flies, run the load: its result, the setpoint gaps and
    the CPU share (cores) of each process in ``pids`` and of the load generator."""
    if not c.get("/api/state").json()["armed"]:  # the last run's abort landed it (failsafe)
        take_off(c)
    r = c.post(f"/api/trajectories/{traj_id}/execute", headers=AUTH)
    assert r.status_code == 200, r.text
    wait_for(
        lambda: c.get("/api/executor").json()["message"] == "flying"
        or c.get("/api/executor").json()["state"] != "running",
        60.0,
        "the trajectory to start flying",
    )
    relay.take()
    spec = LoadSpec(gcs.url, load["ws_clients"], WS_RATE_HZ, load["rest_per_s"], LOAD_S)
    child = stream_pid(gcs.pid)  # spawned with the first trajectory
    if child is not None:
        pids = {**pids, "stream": child}
    cpu0 = {name: cpu_s(pid) for name, pid in pids.items()}
    t0 = time.monotonic()
    result = LoadProcess(spec).result()
    arrivals = relay.take()
    span_s = time.monotonic() - t0
    cpu: dict[str, Any] = {
        name: round((cpu_s(pid) - cpu0[name]) / span_s, 2) for name, pid in pids.items()
    }
    cpu["load_generator"] = round(result.cpu_s / result.wall_s, 2)
    status = c.get("/api/executor").json()
    cpu["flight"] = f"{status['state']}: {status['message']}"  # running, unless it broke off
    r = c.post("/api/executor/abort", headers=AUTH)  # holds where it is; the next run approaches
    assert r.status_code == 200, r.text
    # the gaps while the stream ran (it stops if the flight broke off: then "flight" says why)
    gaps = gaps_ms(arrivals, result.window_start, result.window_end)
    return result, gaps.tolist(), cpu


def main() -> int:
    workdir = Path(tempfile.mkdtemp(prefix="bench-load-"))
    trace = workdir / "setpoint-trace.bin"
    gcs = GcsProcess(workdir / "gcs", extra_env={
        "VOLIRO_GCS_SETPOINT_TRACE_PATH": str(trace),
        "VOLIRO_GCS_SETPOINT_PROCESS": "false" if STREAM == "thread" else "true",
    })  # fmt: skip
    relay = SetpointRelay(gcs.link_port)
    sim = Sim(relay.port, workdir / "sim-logs").start()
    try:
        gcs.wait_up()
        gcs.wait_link()
        with gcs.client() as c:
            traj_id = upload(c, loop_csv(TRAJECTORY_S), name="load-loop.csv")
            take_off(c)
            assert sim.proc is not None
            pids = {"gcs": gcs.pid, "sim": sim.proc.pid}
            base, base_gaps, base_cpu = fly_under(c, gcs, relay, traj_id, BASELINE, pids)
            loaded, loaded_gaps, loaded_cpu = fly_under(c, gcs, relay, traj_id, LOADED, pids)
            command(c, "land")
    finally:
        sim.stop()
        gcs.stop()
        relay.stop()
    common = {
        "stream": STREAM,
        "cpu_cores": loaded_cpu, "baseline_cpu_cores": base_cpu,
        "load_s": LOAD_S, "ws_rate_hz": WS_RATE_HZ, "loaded": LOADED, "light": BASELINE,
    }  # fmt: skip
    state, state_base = summary_ms(loaded.rest_latency_ms), summary_ms(base.rest_latency_ms)
    emit({
        "benchmark": "load_api_state_latency",
        **state, "rest_errors": loaded.rest_errors,
        "baseline": state_base,
        "target_p99_ms_max": TARGET_STATE_P99_MS,
        "pass": state["p99_ms"] < TARGET_STATE_P99_MS and loaded.rest_errors == 0,
        **common,
    })  # fmt: skip
    fps, fps_base = loaded.frames_per_s(), base.frames_per_s()
    emit({
        "benchmark": "load_ws_frames_per_s",
        "min": round(min(fps), 2), "median": round(pct(fps, 50), 2),
        "clients": len(fps), "ws_errors": loaded.ws_errors[:5],
        "baseline_min": round(min(fps_base), 2),
        "target_min": TARGET_FRAMES_PER_S,
        "pass": min(fps) >= TARGET_FRAMES_PER_S and not loaded.ws_errors,
        **common,
    })  # fmt: skip
    gaps, gaps_base = summary_ms(loaded_gaps), summary_ms(base_gaps)
    emit({
        "benchmark": "load_setpoint_gap",
        **gaps, "baseline": gaps_base,
        "sender": sender_side(trace, loaded.window_start, loaded.window_end),
        "baseline_sender": sender_side(trace, base.window_start, base.window_end),
        "setpoints_per_s": round((gaps["n"] + 1) / (loaded.window_end - loaded.window_start), 1),
        "target_p99_ms_max": TARGET_GAP_P99_MS,
        "pass": gaps["p99_ms"] <= TARGET_GAP_P99_MS,
        **common,
    })  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
