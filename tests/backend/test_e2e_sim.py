"""Acceptance, end to end over UDP with the real simulator (`voliro-sim run` as a subprocess).

Flight: connect, arm, take off, execute an uploaded trajectory, land; the MCAP opens with the
mcap reader with the documented topics and schemas and as many raw MAVLink messages as the link
received while recording; the report's tracking errors (RMS and max) agree with
`voliro-sim fly` on the same trajectory within 20 %.
Link loss: the simulator killed mid-trajectory -> link lost within 2 s, executor stopped,
recording closed cleanly; a restarted simulator is reconnected.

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
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from test_api_support import AUTH, GcsServer, free_udp_port, make_settings

pytestmark = pytest.mark.slow
# These fly the simulator: a ground-station-only install (core + backend) has none.
pytest.importorskip("voliro_sim", reason="voliro_sim is not installed (ground station only)")

# 6 s: 0.8 m east with a 90 deg yaw, 0.8 m north and 0.3 m up rolling to 60 deg, back to the
# hover point at rest. Brisk on purpose: the errors compared must be well above the estimate's
# noise (mocap ~1 mm, 0.1 deg); here ~1 cm and ~0.5 deg RMS.
TRAJECTORY_CSV = """t,x,y,z,qw,qx,qy,qz
0,0,0,1.5,1,0,0,0
2,0.8,0,1.5,0.70710678,0,0,0.70710678
4,0.8,0.8,1.8,0.8660254,0.5,0,0
6,0,0,1.5,1,0,0,0
"""
LINK_LOST_WITHIN_S = 2.0  # the acceptance figure
TRACKING_KEYS = ("pos_err_rms_m", "pos_err_max_m", "att_err_rms_deg", "att_err_max_deg")
TAKEOFF_ALTITUDE_M = 1.5  # the built-ins' and this trajectory's start height
SIM_START_TIMEOUT_S = 120.0  # first start compiles the numba kernels


def sim_command(gcs_port: int, log_dir: Path) -> list[str]:
    return [
        sys.executable, "-m", "voliro_sim.cli", "run",
        "--host", "127.0.0.1",
        "--gcs-port", str(gcs_port),
        "--api-port", str(free_udp_port()),
        "--gcs-bind-port", "0",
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


def wait_for(
    predicate: Callable[[], bool], timeout_s: float, what: str, poll_s: float = 0.05
) -> float:
    """Poll until ``predicate()``; returns the time it took. TimeoutError names ``what``."""
    start = time.monotonic()
    while time.monotonic() - start < timeout_s:
        if predicate():
            return time.monotonic() - start
        time.sleep(poll_s)
    raise TimeoutError(f"{what} not within {timeout_s} s")


class RawCounter:
    """Counts what the link receives, with receive times (a listener, like the recorder)."""

    def __init__(self) -> None:
        self.times_ns: list[int] = []
        self._lock = threading.Lock()

    def __call__(self, msg: Any, log_time_ns: int) -> None:
        if msg.get_type() == "BAD_DATA":
            return
        with self._lock:
            self.times_ns.append(log_time_ns)

    def count_between(self, start_ns: int, end_ns: int) -> int:
        with self._lock:
            return sum(1 for t in self.times_ns if start_ns <= t <= end_ns)


@pytest.fixture
def stack(tmp_path: Path) -> Iterator[tuple[GcsServer, Sim]]:
    gcs_port = free_udp_port()
    gcs = GcsServer(make_settings(tmp_path / "gcs", gcs_port)).start()
    sim = Sim(gcs_port, tmp_path / "sim-logs").start()
    try:
        try:
            gcs.wait_link("connected", timeout_s=SIM_START_TIMEOUT_S)
        except TimeoutError:
            sim.stop()
            pytest.fail(f"the simulator never connected; its stderr: {sim.stderr()}")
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


def upload(c: httpx.Client, text: str, name: str = "e2e.csv") -> str:
    r = c.post("/api/trajectories", headers=AUTH, files={"file": (name, text.encode())})
    assert r.status_code == 201, r.text
    traj_id: str = r.json()["id"]
    return traj_id


def fly_reference(traj_path: Path) -> dict[str, Any]:
    out = subprocess.run(
        [sys.executable, "-m", "voliro_sim.cli", "fly", str(traj_path), "--json"],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    result: dict[str, Any] = json.loads(out.stdout)
    return result


def aligned_tracking_errors(mcap_path: Path) -> dict[str, float]:
    """Tracking errors recomputed from the raw MAVLink channel, each stream on its own clock.

    Every pose message (LOCAL_POSITION_NED; HIL_STATE_QUATERNION, else ATTITUDE_QUATERNION)
    is compared with the vehicle's
    setpoint (POSITION_TARGET_LOCAL_NED, ATTITUDE_TARGET) linearly interpolated to the pose's
    vehicle time, while the executor reported "running". Frames do not matter for a distance
    and a geodesic angle, so the NED/FRD values are used as they are.
    """
    from mcap.reader import make_reader
    from voliro_gcs.link.dialect import make_mav
    from voliro_gcs.recorder import schemas

    mav = make_mav(None, 255, 190)
    series: dict[str, list[tuple[float, ...]]] = {
        "LOCAL_POSITION_NED": [],
        "ATTITUDE_QUATERNION": [],
        "POSITION_TARGET_LOCAL_NED": [],
        "ATTITUDE_TARGET": [],
        "HIL_STATE_QUATERNION": [],
    }
    running: list[tuple[int, bool]] = []
    with open(mcap_path, "rb") as f:
        for _s, ch, m in make_reader(f).iter_messages(
            topics=[schemas.TOPIC_RAW, schemas.TOPIC_EXECUTOR]
        ):
            if ch.topic == schemas.TOPIC_EXECUTOR:
                running.append((m.log_time, json.loads(m.data)["state"] == "running"))
                continue
            for msg in mav.parse_buffer(m.data) or []:
                kind = msg.get_type()
                if kind in ("LOCAL_POSITION_NED", "POSITION_TARGET_LOCAL_NED"):
                    series[kind].append((m.log_time, msg.time_boot_ms, msg.x, msg.y, msg.z))
                elif kind == "ATTITUDE_QUATERNION":
                    q = (msg.q1, msg.q2, msg.q3, msg.q4)
                    series[kind].append((m.log_time, msg.time_boot_ms, *q))
                elif kind == "ATTITUDE_TARGET":
                    series[kind].append((m.log_time, msg.time_boot_ms, *msg.q))
                elif kind == "HIL_STATE_QUATERNION":  # the simulator's ground truth
                    q = tuple(msg.attitude_quaternion)
                    series[kind].append((m.log_time, msg.time_usec / 1000.0, *q))
    np = pytest.importorskip("numpy")
    arr = {k: np.asarray(v, dtype=np.float64) for k, v in series.items()}
    t_run = [t for t, r in running if r]
    t_a, t_b = min(t_run), max(t for t, _r in running)

    def window(a: Any) -> Any:
        return a[(a[:, 0] >= t_a) & (a[:, 0] <= t_b)]

    def interp(src: Any, t_boot: Any) -> Any:
        cols = range(2, src.shape[1])
        return np.stack([np.interp(t_boot, src[:, 1], src[:, k]) for k in cols], axis=1)

    pose_p = window(arr["LOCAL_POSITION_NED"])
    sp_p = interp(arr["POSITION_TARGET_LOCAL_NED"], pose_p[:, 1])
    pos_err = np.linalg.norm(pose_p[:, 2:] - sp_p, axis=1)
    # The attitude as the report scores it: the ground truth when streamed, else the estimate.
    truth = arr["HIL_STATE_QUATERNION"]
    pose_q = window(truth if len(truth) else arr["ATTITUDE_QUATERNION"])
    sp_q = arr["ATTITUDE_TARGET"].copy()
    sp_q[1:, 2:] *= np.sign(np.sum(sp_q[1:, 2:] * sp_q[:-1, 2:], axis=1))[:, None]  # q ~ -q
    q_sp = interp(sp_q, pose_q[:, 1])
    q_sp /= np.linalg.norm(q_sp, axis=1)[:, None]
    dot = np.clip(np.abs(np.sum(pose_q[:, 2:] * q_sp, axis=1)), 0.0, 1.0)
    att_err = np.degrees(2.0 * np.arccos(dot))
    return {
        "pos_err_rms_m": float(np.sqrt(np.mean(pos_err**2))),
        "pos_err_max_m": float(pos_err.max()),
        "att_err_rms_deg": float(np.sqrt(np.mean(att_err**2))),
        "att_err_max_deg": float(att_err.max()),
    }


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


# The second flight repeats the first with two GIL-hungry threads next to the executor:
# without the setpoints' sample-time stamps (and the vehicle dating them by the stamp) it
# tracked at 1.4-3.3 deg max (fly 0.77); measured with them: within 4-7 % of fly.
@pytest.mark.parametrize("busy_threads", [0, 2], ids=["idle", "gil-contention"])
def test_e2e_sim_flight_recorded_and_report_matches_fly(
    stack: tuple[GcsServer, Sim], tmp_path: Path, busy_threads: int
) -> None:
    with gil_contention(busy_threads):
        _fly_record_and_compare(stack, tmp_path)


def _fly_record_and_compare(stack: tuple[GcsServer, Sim], tmp_path: Path) -> None:
    from mcap.reader import make_reader
    from voliro_gcs.recorder import schemas

    gcs, _sim = stack
    counter = RawCounter()
    gcs.services.link.add_listener(counter)
    with gcs.client() as c:
        traj_id = upload(c, TRAJECTORY_CSV)
        take_off(c)
        flight_id = state(c)["recording"]["flight_id"]
        assert flight_id, "recording did not start on arm"

        r = c.post(f"/api/trajectories/{traj_id}/execute", headers=AUTH)
        assert r.status_code == 200, r.text
        assert r.json()["state"] == "running"
        # a second execute while running is refused
        assert c.post(f"/api/trajectories/{traj_id}/execute", headers=AUTH).status_code == 409
        wait_for(lambda: c.get("/api/executor").json()["state"] != "running", 60.0, "executor end")
        status = c.get("/api/executor").json()
        assert status["state"] == "done", status
        assert status["progress"] == pytest.approx(1.0)
        end = state(c)["position_m"]
        assert end == pytest.approx([0.0, 0.0, 1.5], abs=0.1)

        assert command(c, "land").status_code == 200
        wait_for(lambda: state(c)["landed"] is True, 40.0, "landing")
        if state(c)["armed"]:
            assert command(c, "disarm", retry_s=10.0).status_code == 200
        wait_for(lambda: not state(c)["recording"]["active"], 10.0, "recording stop on disarm")
        gcs.services.recorder.wait_idle()

        flights = {f["id"]: f for f in c.get("/api/flights").json()}
        assert flights[flight_id]["status"] == "complete"
        assert flights[flight_id]["trajectory"] == "e2e"
        mcap_bytes = c.get(f"/api/flights/{flight_id}/mcap").content
        part = c.get(f"/api/flights/{flight_id}/mcap", headers={"Range": "bytes=0-7"})
        assert part.status_code == 206
        assert part.content == mcap_bytes[:8]
        report = c.get(f"/api/flights/{flight_id}/report").json()

    # The MCAP: documented topics with their schemas, raw MAVLink as received.
    mcap_path = tmp_path / "flight.mcap"
    mcap_path.write_bytes(mcap_bytes)
    with open(mcap_path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None, "MCAP has no summary section (not closed cleanly)"
        channels = {ch.topic: ch for ch in summary.channels.values()}
        for topic, (schema_name, _schema) in schemas.TOPIC_SCHEMAS.items():
            if topic in (schemas.TOPIC_LOG,):
                continue  # only written when the vehicle sends STATUSTEXT
            assert topic in channels, f"topic {topic} missing"
            assert summary.schemas[channels[topic].schema_id].name == schema_name, topic
        raw = channels[schemas.TOPIC_RAW]
        assert raw.message_encoding == schemas.RAW_MAVLINK_ENCODING
        counts = summary.statistics.channel_message_counts if summary.statistics else {}
        raw_times = [m.log_time for _s, ch, m in reader.iter_messages(topics=[schemas.TOPIC_RAW])]
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert counts[raw.id] == len(raw_times) > 1000
    received = counter.count_between(min(raw_times), max(raw_times))
    assert counts[raw.id] == received, "recorded raw messages differ from what the link received"
    assert metadata["trajectory"]["id"] == traj_id
    assert "0.8,0.8,1.8" in metadata["trajectory"]["text"]
    assert "vehicle_config" in metadata and "parameters" in metadata

    # The report agrees with the headless simulator on the same trajectory (the issue's
    # acceptance: position and attitude error, RMS and max, within 20 %).
    traj_path = tmp_path / "e2e.csv"
    traj_path.write_text(TRAJECTORY_CSV)
    reference = fly_reference(traj_path)
    m = report["metrics"]
    # Like for like. Attitude: the simulator streams its ground truth (HIL_STATE_QUATERNION)
    # and the report scores the attitude on it, as fly scores the true state. Position:
    # HIL_STATE_QUATERNION's 1e-7 deg lat/lon (~1 cm) is too coarse, so the report scores the
    # vehicle's estimate (LOCAL_POSITION_NED), and fly's errors of its estimate are the match
    # (mocap noise and 5 ms latency: RMS -12 %, max +11 % against the true errors).
    assert m["attitude_source"] == "ground_truth"
    fly_key = {
        "pos_err_rms_m": "estimate_pos_err_rms_m",
        "pos_err_max_m": "estimate_pos_err_max_m",
        "att_err_rms_deg": "att_err_rms_deg",
        "att_err_max_deg": "att_err_max_deg",
    }
    # Ours recomputed from the raw MAVLink with each stream on its own clock, in the message:
    # it tells a report problem (report != raw) from a link/executor one (raw != fly).
    aligned = aligned_tracking_errors(mcap_path)
    compared = {
        k: {"report": m[k], "raw_aligned": aligned[k], "fly": reference[fly_key[k]]}
        for k in TRACKING_KEYS
    }
    print(f"tracking report vs raw vs fly: {compared}")  # -s shows the figures
    for k in TRACKING_KEYS:
        # the report is the raw streams paired by vehicle time: agreement to rounding
        assert m[k] == pytest.approx(aligned[k], rel=0.02, abs=1e-4), (k, compared)
    # The maxima follow setpoint timing: the endpoint dates each setpoint by its kernel
    # arrival time and the flight software carries it forward to each control period, so a
    # jittered 250 Hz stream is not a staircase (tests/sim/test_offboard_timing.py). Measured
    # 2026-12-13 over 5 runs, 2 of them with both cores saturated by other processes: attitude
    # RMS and max within 4 %, position RMS within 1 %, position max -3..-9 % of fly (before
    # the dating: attitude max 0.73-0.96 deg vs 0.77, up to 2.5 deg under load).
    off = {
        k: v for k, v in compared.items() if v["report"] != pytest.approx(v["fly"], rel=0.20)
    }
    assert not off, f"report differs from voliro-sim fly beyond 20 %: {off}"


def test_e2e_sim_link_loss_stops_executor_and_recording_then_reconnects(
    stack: tuple[GcsServer, Sim], tmp_path: Path
) -> None:
    from mcap.reader import make_reader

    gcs, sim = stack
    with gcs.client() as c:
        take_off(c)
        flight_id = state(c)["recording"]["flight_id"]
        r = c.post("/api/trajectories/hover/execute", headers=AUTH)
        assert r.status_code == 200, r.text
        wait_for(lambda: c.get("/api/executor").json()["message"] == "flying", 10.0, "flying phase")
        time.sleep(1.0)
        sent_before = gcs.services.executor.setpoints_sent

        sim.kill()
        killed = time.monotonic()
        wait_for(
            lambda: c.get("/api/health").json()["link"]["state"] == "lost",
            LINK_LOST_WITHIN_S,
            "link shown lost",
            poll_s=0.02,
        )
        assert time.monotonic() - killed <= LINK_LOST_WITHIN_S

        wait_for(lambda: c.get("/api/executor").json()["state"] != "running", 2.0, "executor")
        status = c.get("/api/executor").json()
        assert status["state"] == "failed"
        assert "link lost" in status["message"]
        sent_after = gcs.services.executor.setpoints_sent
        time.sleep(0.2)
        assert gcs.services.executor.setpoints_sent == sent_after > sent_before

        wait_for(lambda: not state(c)["recording"]["active"], 5.0, "recording end")
        gcs.services.recorder.wait_idle()
        flight = c.get(f"/api/flights/{flight_id}").json()
        assert flight["status"] == "complete"
        data = c.get(f"/api/flights/{flight_id}/mcap").content
    path = tmp_path / "lost.mcap"
    path.write_bytes(data)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count > 0

    # The simulator returns (a new process, as after a reboot): the link comes back.
    sim.start()
    gcs.wait_link("connected", timeout_s=SIM_START_TIMEOUT_S)
    with gcs.client() as c:
        wait_for(lambda: state(c)["position_m"] is not None, 10.0, "telemetry after reconnect")
