"""A real flight through the ground station's API against `voliro-sim run` (no tests here).

Used by tests/backend/test_e2e_sim.py (what must hold on every run) and by
benchmarks/bench_e2e_vs_fly.py (how close the real-time flight comes to `voliro-sim fly`).
The simulator runs in real time (speed 1): the executor's setpoint stream is paced by the wall
clock, so any other speed would fly the trajectory slower or faster than `voliro-sim fly` does.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx

from _support.gcs_server import AUTH, GcsServer, make_settings
from _support.ports import free_udp_port
from _support.waiting import wait_for

# 6 s: 0.8 m east with a 90 deg yaw, 0.8 m north and 0.3 m up rolling to 60 deg, back to the
# hover point at rest. Brisk on purpose: the errors must be well above the estimate's noise
# (mocap ~1 mm, 0.1 deg); `voliro-sim fly` gives ~1 cm and ~0.5 deg RMS.
TRAJECTORY_CSV = """t,x,y,z,qw,qx,qy,qz
0,0,0,1.5,1,0,0,0
2,0.8,0,1.5,0.70710678,0,0,0.70710678
4,0.8,0.8,1.8,0.8660254,0.5,0,0
6,0,0,1.5,1,0,0,0
"""
TRAJECTORY_NAME = "e2e"
TRACKING_KEYS = ("pos_err_rms_m", "pos_err_max_m", "att_err_rms_deg", "att_err_max_deg")
# The report's metric -> `voliro-sim fly --json`'s like for like. Attitude: the simulator
# streams its ground truth (HIL_STATE_QUATERNION) and the report scores the attitude on it, as
# fly scores the true state. Position: HIL_STATE_QUATERNION's 1e-7 deg lat/lon (~1 cm) is too
# coarse, so the report scores the vehicle's estimate (LOCAL_POSITION_NED), and fly's errors
# of its estimate are the match.
FLY_KEY = {
    "pos_err_rms_m": "estimate_pos_err_rms_m",
    "pos_err_max_m": "estimate_pos_err_max_m",
    "att_err_rms_deg": "att_err_rms_deg",
    "att_err_max_deg": "att_err_max_deg",
}
TAKEOFF_ALTITUDE_M = 1.5  # the built-ins' and this trajectory's start height
SIM_START_TIMEOUT_S = 120.0  # first start compiles the numba kernels


def sim_command(gcs_port: int, log_dir: Path) -> list[str]:
    return [
        sys.executable, "-m", "voliro_sim.cli", "run",
        "--host", "127.0.0.1",
        "--gcs-port", str(gcs_port),
        "--api-port", str(free_udp_port()),
        "--gcs2-port", "0", "--gcs-bind-port", "0",
        "--api-bind-port", "0",
        "--speed", "1",
        "--log-dir", str(log_dir),
    ]  # fmt: skip


class Sim:
    """`voliro-sim run` in a subprocess sending to the ground station's port."""

    def __init__(self, gcs_port: int, log_dir: Path) -> None:
        self.cmd = sim_command(gcs_port, log_dir)
        self.proc: subprocess.Popen[bytes] | None = None

    def start(self) -> Sim:
        self.proc = subprocess.Popen(
            self.cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=os.environ.copy()
        )
        return self

    def kill(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
            self.proc.wait(10)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)

    def stderr(self) -> str:
        if self.proc is None or self.proc.stderr is None or self.proc.poll() is None:
            return ""
        return self.proc.stderr.read().decode(errors="replace")[-2000:]


@contextlib.contextmanager
def sim_and_gcs(workdir: Path, **settings: Any) -> Iterator[tuple[GcsServer, Sim]]:
    """A ground station (in this process) linked to a new simulator; both stopped on exit.
    ``settings`` override the ground station's. RuntimeError with the simulator's stderr if
    it never connects."""
    gcs_port = free_udp_port()
    gcs = GcsServer(make_settings(workdir / "gcs", gcs_port, **settings)).start()
    sim = Sim(gcs_port, workdir / "sim-logs").start()
    try:
        try:
            gcs.wait_link("connected", timeout_s=SIM_START_TIMEOUT_S)
        except TimeoutError:
            sim.stop()
            raise RuntimeError(
                f"the simulator never connected; its stderr: {sim.stderr()}"
            ) from None
        yield gcs, sim
    finally:
        sim.stop()
        gcs.stop()


def state(c: httpx.Client) -> dict[str, Any]:
    body: dict[str, Any] = c.get("/api/state").json()
    return body


def command(c: httpx.Client, name: str, retry_s: float = 0.0, **body: Any) -> httpx.Response:
    """POST a command; with ``retry_s``, retry refusals (arming checks settle after boot)."""
    deadline = time.monotonic() + retry_s
    while True:
        r = c.post(f"/api/commands/{name}", headers=AUTH, json=body or None)
        if r.status_code == 200 or time.monotonic() > deadline:
            return r
        time.sleep(0.5)


def take_off(c: httpx.Client) -> None:
    r = command(c, "arm", retry_s=30.0)
    assert r.status_code == 200, r.text
    r = command(c, "takeoff", altitude_m=TAKEOFF_ALTITUDE_M)
    assert r.status_code == 200, r.text

    def airborne_holding() -> bool:
        s = state(c)
        pos = s["position_m"]
        return bool(
            s["mode"] == "HOLD"
            and s["landed"] is False
            and pos is not None
            and abs(pos[2] - TAKEOFF_ALTITUDE_M) < 0.1
        )

    wait_for(airborne_holding, 30.0, "take-off to a steady hover")


def upload(c: httpx.Client, text: str, name: str = f"{TRAJECTORY_NAME}.csv") -> str:
    r = c.post("/api/trajectories", headers=AUTH, files={"file": (name, text.encode())})
    assert r.status_code == 201, r.text
    traj_id: str = r.json()["id"]
    return traj_id


def wait_executor_end(c: httpx.Client, timeout_s: float = 60.0) -> dict[str, Any]:
    """The executor's status once it stops running."""
    wait_for(lambda: c.get("/api/executor").json()["state"] != "running", timeout_s, "executor end")
    status: dict[str, Any] = c.get("/api/executor").json()
    return status


def land_and_disarm(c: httpx.Client, gcs: GcsServer) -> None:
    """Land, disarm if the vehicle did not, and wait until the recording is written."""
    r = command(c, "land")
    assert r.status_code == 200, r.text
    wait_for(lambda: state(c)["landed"] is True, 40.0, "landing")
    if state(c)["armed"]:
        r = command(c, "disarm", retry_s=10.0)
        assert r.status_code == 200, r.text
    wait_for(lambda: not state(c)["recording"]["active"], 10.0, "recording stop on disarm")
    gcs.services.recorder.wait_idle()


def fly_and_report(gcs: GcsServer) -> dict[str, Any]:
    """Upload and fly TRAJECTORY_CSV from a hover, land; the flight's report (API JSON)."""
    with gcs.client() as c:
        traj_id = upload(c, TRAJECTORY_CSV)
        take_off(c)
        flight_id = state(c)["recording"]["flight_id"]
        r = c.post(f"/api/trajectories/{traj_id}/execute", headers=AUTH)
        assert r.status_code == 200, r.text
        status = wait_executor_end(c)
        assert status["state"] == "done", status
        land_and_disarm(c, gcs)
        report: dict[str, Any] = c.get(f"/api/flights/{flight_id}/report").json()
    return report


def fly_reference(traj_path: Path) -> dict[str, Any]:
    """`voliro-sim fly --json` of the trajectory file: the headless simulator's figures."""
    out = subprocess.run(
        [sys.executable, "-m", "voliro_sim.cli", "fly", str(traj_path), "--json"],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    if out.returncode != 0:
        raise RuntimeError(f"voliro-sim fly failed: {out.stdout}{out.stderr}")
    result: dict[str, Any] = json.loads(out.stdout)
    return result


@contextlib.contextmanager
def gil_contention(threads: int) -> Iterator[None]:
    """``threads`` pure-Python busy loops in this process, where the ground station (and so
    its executor thread) runs: each wants the GIL all the time, as a report computed or a
    busy WebSocket would. A `make test` run once had the executor starved like this."""
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set():
            sum(range(20_000))

    workers = [threading.Thread(target=spin, daemon=True) for _ in range(threads)]
    for w in workers:
        w.start()
    try:
        yield
    finally:
        stop.set()
        for w in workers:
            w.join(5.0)
