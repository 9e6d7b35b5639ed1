"""Acceptance, end to end over UDP with the real simulator (`voliro-sim run` as a subprocess).

Flight: connect, arm, take off, execute an uploaded trajectory, land; the MCAP opens with the
mcap reader with the documented topics and schemas and as many raw MAVLink messages as the link
received while recording; the report's tracking errors equal those recomputed from the raw
MAVLink streams. The errors themselves are not asserted here: in real time they depend on the
machine's load (measured 2026-12-17 with other test runs on both cores: 5.4-7.0 cm / 2.5-3.4
deg max idle, 25-40 cm / 17-40 deg with the busy threads, before and after the core split; fly
gives 1.7 cm / 0.77 deg). The paper's bounds are asserted where timing cannot move them, on
the headless lockstep flights of tests/sim/test_paper_experiments.py, and the real-time
figures against `voliro-sim fly` are benchmarks/bench_e2e_vs_fly.py's.
Link loss: the simulator killed mid-trajectory -> link lost within 2 s, executor stopped,
recording closed cleanly; a restarted simulator is reconnected.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from _support.gcs_server import AUTH, GcsServer
from _support.sim_flight import (
    SIM_START_TIMEOUT_S,
    TRACKING_KEYS,
    TRAJECTORY_CSV,
    TRAJECTORY_NAME,
    Sim,
    gil_contention,
    land_and_disarm,
    sim_and_gcs,
    state,
    take_off,
    upload,
    wait_executor_end,
)
from _support.waiting import wait_for

pytestmark = pytest.mark.slow
# These fly the simulator: a ground-station-only install (core + backend) has none.
pytest.importorskip("voliro_sim", reason="voliro_sim is not installed (ground station only)")

LINK_LOST_WITHIN_S = 2.0  # the acceptance figure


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
    with sim_and_gcs(tmp_path) as pair:
        yield pair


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


# The second flight repeats the first with two GIL-hungry threads next to the executor: the
# flight completes, is recorded whole and reported as flown however starved the executor is;
# how well it tracks is benchmarks/bench_e2e_vs_fly.py's figure.
@pytest.mark.parametrize("busy_threads", [0, 2], ids=["idle", "gil-contention"])
def test_e2e_sim_flight_recorded_and_report_equals_raw_streams(
    stack: tuple[GcsServer, Sim], tmp_path: Path, busy_threads: int
) -> None:
    with gil_contention(busy_threads):
        _fly_record_and_check(stack, tmp_path)


def _fly_record_and_check(stack: tuple[GcsServer, Sim], tmp_path: Path) -> None:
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
        status = wait_executor_end(c)
        assert status["state"] == "done", status
        assert status["progress"] == pytest.approx(1.0)
        assert status["message"] == "trajectory complete; holding", status
        # in the air, wherever it got to: a starved setpoint stream lags (10-20 cm measured
        # under load with the busy threads), which is the benchmark's business
        assert state(c)["landed"] is False

        land_and_disarm(c, gcs)

        flights = {f["id"]: f for f in c.get("/api/flights").json()}
        assert flights[flight_id]["status"] == "complete"
        assert flights[flight_id]["trajectory"] == TRAJECTORY_NAME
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

    # The report is the raw streams paired by vehicle time: recomputed here from the raw
    # MAVLink with each stream on its own clock, they agree to rounding.
    m = report["metrics"]
    assert m["attitude_source"] == "ground_truth"  # the simulator streams HIL_STATE_QUATERNION
    aligned = aligned_tracking_errors(mcap_path)
    compared = {k: {"report": m[k], "raw_aligned": aligned[k]} for k in TRACKING_KEYS}
    print(f"tracking report vs raw: {compared}")  # -s shows the figures
    for k in TRACKING_KEYS:
        assert m[k] == pytest.approx(aligned[k], rel=0.02, abs=1e-4), (k, compared)


def test_e2e_sim_link_loss_stops_executor_keeps_one_recording_then_reconnects(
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

        # One flight, one recording: a link gap does not end it (docs/operations.md).
        assert state(c)["recording"]["active"] and state(c)["recording"]["flight_id"] == flight_id

    # The simulator returns (a new process, as after a reboot): the link comes back, and the
    # restarted vehicle's disarmed HEARTBEAT ends the same recording.
    sim.start()
    gcs.wait_link("connected", timeout_s=SIM_START_TIMEOUT_S)
    with gcs.client() as c:
        wait_for(lambda: state(c)["position_m"] is not None, 10.0, "telemetry after reconnect")
        wait_for(lambda: not state(c)["recording"]["active"], 30.0, "recording end")
        gcs.services.recorder.wait_idle()
        flight = c.get(f"/api/flights/{flight_id}").json()
        assert flight["status"] == "complete"
        data = c.get(f"/api/flights/{flight_id}/mcap").content
    path = tmp_path / "lost.mcap"
    path.write_bytes(data)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        link_events = [
            json.loads(m.data)["event"] for _, _, m in reader.iter_messages(["/gcs/link"])
        ]
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count > 0
    assert "lost" in link_events and link_events.index("lost") < len(link_events) - 1, link_events
