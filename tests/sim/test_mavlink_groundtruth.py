"""HIL_STATE_QUATERNION: the endpoint's simulation-only ground truth, over real UDP.

The simulator is stepped in this thread (lockstep) with the endpoint's on_tick, so each
received message can be checked against the true state recorded at its time_usec.
"""

from __future__ import annotations

import math
import socket
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
from voliro_core.mavlink import frames
from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_core.model import VehicleModel
from voliro_core.so3 import quat_to_euler_zyx
from voliro_sim.flight import Simulator
from voliro_sim.mavlink.endpoint import EndpointConfig, MavlinkEndpoint

GCS_SYSID, GCS_COMPID = 255, 190
HIL_ID = mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION


@dataclass
class Rig:
    sim: Simulator
    endpoint: MavlinkEndpoint
    sock: socket.socket
    mav: Any
    truth: dict[int, Any]  # boot_time_us -> (true state, estimate)

    def run(self, duration_s: float) -> list[Any]:
        """Step the simulation, recording states, and return the messages received."""
        end = self.sim.time_s + duration_s
        out: list[Any] = []
        while self.sim.time_s < end:
            self.sim.step_control_period()
            snap = self.sim.snapshot()
            self.truth[snap.boot_time_us] = (snap.true_state, snap.estimate)
            self.endpoint.on_tick(self.sim)
            self._drain(out, 0.0)  # as we go: all streams together overflow a socket buffer
        self._drain(out, 0.2)
        return out

    def _drain(self, out: list[Any], timeout_s: float) -> None:
        self.sock.settimeout(timeout_s)
        while True:
            try:
                data, _ = self.sock.recvfrom(65535)
            except (TimeoutError, BlockingIOError):
                return
            out.extend(m for m in self.mav.parse_buffer(data) or [] if m.get_type() != "BAD_DATA")

    def send(self, msg: Any) -> None:
        self.sock.sendto(msg.pack(self.mav), self.endpoint.gcs_address)


@pytest.fixture
def rig() -> Iterator[Rig]:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sim = Simulator(VehicleModel.default(), seed=5)
    config = EndpointConfig(
        gcs_port=sock.getsockname()[1], api_port=0, gcs_bind_port=0, api_bind_port=0
    )
    endpoint = MavlinkEndpoint(sim, config)
    endpoint.start()
    mav = mavlink.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
    mav.robust_parsing = True
    try:
        yield Rig(sim, endpoint, sock, mav, {})
    finally:
        endpoint.stop()
        sock.close()


def _hil(msgs: list[Any]) -> list[Any]:
    return [m for m in msgs if m.get_type() == "HIL_STATE_QUATERNION"]


def test_mavlink_groundtruth_hil_state_quaternion_is_the_true_state(rig: Rig) -> None:
    # In flight, pushed by a torque so that attitude, rates and position are not trivial.
    rig.sim.run_for(0.1)
    assert rig.sim.arm().accepted and rig.sim.takeoff(1.0).accepted
    rig.run(4.0)
    rig.sim.add_external_wrench((0.0, 0.0, 0.0), (0.0, 2.0, 0.0))
    msgs = _hil(rig.run(2.0))
    assert len(msgs) >= 45  # 25 Hz default over 2 s
    home = rig.endpoint.config.home
    differs_from_estimate = False
    for m in msgs:
        true, est = rig.truth[m.time_usec]
        q_true = frames.quat_enu_flu_to_ned_frd_array(true.quat_wxyz)
        q_msg = np.asarray(m.attitude_quaternion, dtype=np.float64)
        q_msg *= math.copysign(1.0, float(q_msg @ q_true))
        np.testing.assert_allclose(q_msg, q_true, atol=1e-6)  # float32 on the wire
        np.testing.assert_allclose(
            [m.rollspeed, m.pitchspeed, m.yawspeed],
            frames.flu_to_frd_array(true.angular_velocity_rad_s),
            atol=1e-5,
        )
        lat, lon, alt = frames.local_ned_to_global(
            frames.enu_to_ned_array(true.position_m), home.lat_deg, home.lon_deg, home.alt_amsl_m
        )
        assert (m.lat, m.lon, m.alt) == (round(lat * 1e7), round(lon * 1e7), round(alt * 1e3))
        v_ned = frames.enu_to_ned_array(true.velocity_m_s)
        assert [m.vx, m.vy, m.vz] == [round(float(v) * 100) for v in v_ned]
        q_est = frames.quat_enu_flu_to_ned_frd_array(est.quat_wxyz)
        differs_from_estimate |= abs(abs(float(q_est @ q_true)) - 1.0) > 1e-9
    assert differs_from_estimate, "HIL_STATE_QUATERNION should be the truth, not the estimate"
    pitch = [quat_to_euler_zyx(np.asarray(m.attitude_quaternion))[1] for m in msgs]
    assert max(abs(p) for p in pitch) > math.radians(0.5)
    assert min(m.alt for m in msgs) > round((home.alt_amsl_m + 0.5) * 1e3)  # flying


def test_mavlink_groundtruth_rate_set_by_set_message_interval(rig: Rig) -> None:
    n_default = len(_hil(rig.run(2.0)))
    assert 45 <= n_default <= 55  # PX4 SITL's 25 Hz
    rig.send(
        mavlink.MAVLink_command_long_message(
            1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, HIL_ID, 10_000.0, 0, 0, 0, 0, 0
        )
    )
    msgs = rig.run(2.0)
    acks = [m for m in msgs if m.get_type() == "COMMAND_ACK"]
    assert acks and acks[0].result == mavlink.MAV_RESULT_ACCEPTED
    assert len(_hil(rig.run(2.0))) >= 190  # 100 Hz
    rig.send(
        mavlink.MAVLink_command_long_message(
            1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, HIL_ID, -1.0, 0, 0, 0, 0, 0
        )
    )
    rig.run(0.5)
    assert _hil(rig.run(2.0)) == []
