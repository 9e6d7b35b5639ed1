"""Offboard setpoints dated by arrival and carried forward to each control period.

A 250 Hz setpoint stream and the 250 Hz control loop are not phase-locked: with sender
jitter a poll sees two setpoints, the next none, and a setpoint taken as "now" when read turns
the reference into a jittered staircase. The endpoint dates each datagram with the kernel's
receive time (``UdpLink.receive``), maps it to simulated time (``Runner.sim_time_at``), and the
flight software carries the setpoint forward from then by its own derivatives
(``Setpoint.advanced``), bounded by ``OFFBOARD_EXTRAPOLATION_MAX_S``.
"""

from __future__ import annotations

import math
import select
import socket
import sys
import time

import numpy as np
import pytest
from voliro_core.mavlink import frames
from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_core.model import VehicleModel
from voliro_core.so3 import quat_from_axis_angle
from voliro_core.trajectory import Trajectory, parse_trajectory
from voliro_core.types import Setpoint
from voliro_sim.flight import FlightMode, Runner, Simulator
from voliro_sim.flight.firmware import OFFBOARD_EXTRAPOLATION_MAX_S
from voliro_sim.flight.headless import TrackingMetrics, fly_trajectory
from voliro_sim.mavlink.link import UdpLink
from voliro_sim.mavlink.offboard import (
    FEEDFORWARD_GAP_PERIODS,
    SLOWEST_SETPOINT_PERIOD_S,
    OffboardAssembler,
    RateDifferentiator,
    max_angular_acceleration_rad_s2,
)

MODEL = VehicleModel.default()
HOVER_Z_M = 1.5
# The ground station e2e's trajectory (tests/backend/test_e2e_sim.py): brisk translation,
# 90 deg yaw and a 60 deg roll in 6 s.
TRAJECTORY_CSV = """t,x,y,z,qw,qx,qy,qz
0,0,0,1.5,1,0,0,0
2,0.8,0,1.5,0.70710678,0,0,0.70710678
4,0.8,0.8,1.8,0.8660254,0.5,0,0
6,0,0,1.5,1,0,0,0
"""
STREAM_PERIOD_S = 0.004  # the ground station executor's 250 Hz
NEAR_PLAYBACK = 0.10  # dated stream vs in-process playback, every tracking figure


def test_setpoint_advanced_is_exact_for_constant_acceleration_and_fixed_axis() -> None:
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    q0 = quat_from_axis_angle([0.0, 0.0, 1.0], 0.4)
    sp = Setpoint(
        position_m=np.array([1.0, -2.0, 1.5]),
        velocity_m_s=np.array([0.5, 0.1, -0.2]),
        acceleration_m_s2=np.array([-1.0, 0.3, 2.0]),
        quat_wxyz=q0,
        angular_velocity_rad_s=1.2 * axis,
        angular_acceleration_rad_s2=-3.0 * axis,
    )
    dt = 0.03
    out = sp.advanced(dt)
    np.testing.assert_allclose(
        out.position_m, sp.position_m + sp.velocity_m_s * dt + 0.5 * sp.acceleration_m_s2 * dt**2
    )
    np.testing.assert_allclose(out.velocity_m_s, sp.velocity_m_s + sp.acceleration_m_s2 * dt)
    np.testing.assert_allclose(out.angular_velocity_rad_s, (1.2 - 3.0 * dt) * axis)
    # About a fixed body axis the angle is 1.2 dt - 1.5 dt^2, applied on the right (body).
    from voliro_core.so3 import quat_mul

    expected = quat_mul(q0, quat_from_axis_angle(axis, 1.2 * dt - 1.5 * dt**2))
    np.testing.assert_allclose(out.quat_wxyz, expected, atol=1e-12)
    # dt = 0 changes nothing; the input is not modified.
    np.testing.assert_allclose(sp.advanced(0.0).quat_wxyz, q0)
    np.testing.assert_allclose(sp.position_m, [1.0, -2.0, 1.5])


def _airborne() -> Simulator:
    sim = Simulator(MODEL, seed=0)
    sim.run_for(0.048)  # a whole number of control periods: each step then starts one
    assert sim.arm().accepted
    assert sim.takeoff(HOVER_Z_M).accepted
    sim.run_for(5.0)
    assert sim.mode == FlightMode.HOLD
    return sim


def test_firmware_carries_offboard_setpoint_forward_and_bounds_it() -> None:
    sim = _airborne()
    moving = Setpoint(
        position_m=np.array([0.0, 0.0, HOVER_Z_M]), velocity_m_s=np.array([0.2, 0.0, 0.0])
    )
    sim.set_offboard_setpoint(moving, valid_at_s=sim.time_s - 0.01)
    assert sim.set_mode(FlightMode.OFFBOARD).accepted
    t_valid = sim.time_s - 0.01
    sim.set_offboard_setpoint(moving, valid_at_s=t_valid)
    sim.step_control_period()
    used = sim.fsw.status.setpoint
    assert used is not None
    ahead = sim.time_s - sim.fsw.dt_s - t_valid  # the period just computed started then
    assert used.position_m[0] == pytest.approx(0.2 * ahead, abs=1e-9)
    # A stream that stops is carried forward at most OFFBOARD_EXTRAPOLATION_MAX_S, then held.
    sim.run_for(0.2)
    used = sim.fsw.status.setpoint
    assert used is not None and sim.mode == FlightMode.OFFBOARD
    assert used.position_m[0] == pytest.approx(0.2 * OFFBOARD_EXTRAPOLATION_MAX_S, abs=1e-9)
    # Without a date the setpoint is taken as valid when it is handed over.
    sim.set_offboard_setpoint(moving)
    sim.step_control_period()
    used = sim.fsw.status.setpoint
    assert used is not None and used.position_m[0] == pytest.approx(0.0, abs=1e-9)


def _target_messages(sp: Setpoint) -> tuple[object, object]:
    p, v, a = (frames.enu_to_ned_array(x) for x in (sp.position_m, sp.velocity_m_s,
                                               sp.acceleration_m_s2))  # fmt: skip
    q = frames.quat_enu_flu_to_ned_frd_array(sp.quat_wxyz)
    w = frames.flu_to_frd_array(sp.angular_velocity_rad_s)
    pos = mavlink.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 0b110000000000, *p, *v, *a, 0.0, 0.0
    )
    att = mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 0b01000000, list(q), *w, 0.0)
    return pos, att


def _fly_jittered_stream(traj: Trajectory, dated: bool, seed: int = 1) -> dict[str, float]:
    """Fly ``traj`` offboard in lockstep from a stream sent with an executor's wake-up jitter
    (up to 0.6 ms, and every 50th setpoint 6 ms late), read by the endpoint's 4 ms poll.
    ``dated``: each target carries its arrival time (as the endpoint does), else the poll's."""
    sim = _airborne()
    rng = np.random.default_rng(seed)
    asm = OffboardAssembler(
        RateDifferentiator(
            max_angular_acceleration_rad_s2(MODEL),
            FEEDFORWARD_GAP_PERIODS * SLOWEST_SETPOINT_PERIOD_S,
            SLOWEST_SETPOINT_PERIOD_S,
        )
    )
    first = traj.sample(0.0)
    sim.set_offboard_setpoint(first)
    assert sim.set_mode(FlightMode.OFFBOARD).accepted
    # The stream's phase: sent 0.3 ms before a poll, so the jitter moves setpoints across
    # polls (0, 1 or 2 per poll), as in the e2e flights that showed the problem.
    t0 = sim.time_s + STREAM_PERIOD_S - 0.0003
    n = int(traj.duration_s / STREAM_PERIOD_S) + 1
    late = rng.uniform(0.0, 0.0006, n)
    late[::50] = 0.006
    sent_s = t0 + np.arange(n) * STREAM_PERIOD_S + late
    metrics = TrackingMetrics(model=MODEL)
    j = 0
    while sim.time_s < t0 + traj.duration_s:
        now = sim.time_s
        while j < n and sent_s[j] <= now:  # what this poll reads
            sp = traj.sample(min(sent_s[j] - t0, traj.duration_s))
            arrived = float(sent_s[j]) if dated else now
            pos, att = _target_messages(sp)
            est, held = sim.snapshot().estimate, sim.fsw.status.setpoint
            asm.position_target(pos, est, held, arrived)
            sim.set_offboard_setpoint(asm.attitude_target(att, est, held, arrived), arrived)
            j += 1
        sim.step_control_period()
        if sim.time_s > sent_s[0]:
            metrics.add_sim(sim)
    assert sim.mode == FlightMode.OFFBOARD and not sim.engine.crashed
    return metrics.result()


def test_offboard_jittered_stream_dated_by_arrival_tracks_like_playback() -> None:
    traj = parse_trajectory(TRAJECTORY_CSV, "csv", name="e2e")
    playback = fly_trajectory(MODEL, traj).metrics
    dated = _fly_jittered_stream(traj, dated=True)
    undated = _fly_jittered_stream(traj, dated=False)
    keys = ("pos_err_rms_m", "pos_err_max_m", "att_err_rms_deg", "att_err_max_deg")
    off = {k: (dated[k], playback[k]) for k in keys
           if dated[k] != pytest.approx(playback[k], rel=NEAR_PLAYBACK)}  # fmt: skip
    assert not off, f"dated stream vs playback beyond {NEAR_PLAYBACK:.0%}: {off}"
    # The same stream taken as valid when polled: the staircase shows in the attitude max
    # (if it did not, this jitter model would not test anything).
    assert undated["att_err_max_deg"] > (1.0 + 2 * NEAR_PLAYBACK) * playback["att_err_max_deg"]


@pytest.mark.skipif(sys.platform != "linux", reason="kernel receive timestamps: Linux")
def test_link_dates_datagrams_with_their_kernel_arrival_time() -> None:
    link = UdpLink("test", "127.0.0.1", 0, None)
    link.open()
    try:
        sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        mav = mavlink.MAVLink(None, 255, 190)
        sent = time.perf_counter()
        sender.sendto(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mav),
                      link.local_address)  # fmt: skip
        # Queued (and stamped by the kernel) before the socket reads ready; on a loaded machine
        # loopback delivery can lag the sendto call, so the bracket ends here, not at sendto.
        assert link._sock is not None
        select.select([link._sock], [], [], 10.0)
        queued_by = time.perf_counter()
        time.sleep(0.05)
        received = link.receive()
        read = time.perf_counter()
        sender.close()
    finally:
        link.close()
    assert len(received) == 1
    _msg, _addr, arrived = received[0]
    # when it came (bracketed by the send and the socket reading ready), not when it was read
    assert sent - 0.002 <= arrived <= queued_by + 0.002
    assert read - arrived >= 0.045


def test_runner_maps_wall_time_to_its_schedule() -> None:
    sim = Simulator(MODEL, seed=0)
    runner = Runner(sim, speed=2.0)
    runner.run(0.1)
    mapped = runner.sim_time_at(runner._wall0 + 0.05)
    assert mapped == pytest.approx(runner._sim0 + 0.1)
    assert Runner(sim, speed=None).sim_time_at(time.perf_counter()) is None
    assert math.isfinite(mapped)


def test_sender_clock_dates_a_delayed_setpoint_by_its_stamp() -> None:
    """The least delayed message sets the offset; a setpoint that waited in the sender is
    dated when it was sampled, not when it came."""
    from voliro_sim.mavlink.offboard import SenderClock

    clock = SenderClock(window_s=1.0, max_lag_s=0.1)
    latency_s = 0.0004  # loopback
    offset_s = 100.0  # our clock minus the sender's
    for k in range(50):  # a regular stream, stamped at 4 ms
        stamp_ms = 1000 + 4 * k
        arrival = stamp_ms * 1e-3 + offset_s + latency_s + (0.002 if k % 7 == 3 else 0.0)
        valid = clock.valid_at(stamp_ms, arrival)
        assert valid <= arrival
    # One that waited 30 ms in its sender (a thread waiting for the GIL)
    stamp_ms = 1000 + 4 * 50
    valid = clock.valid_at(stamp_ms, stamp_ms * 1e-3 + offset_s + latency_s + 0.030)
    assert valid == pytest.approx(stamp_ms * 1e-3 + offset_s + latency_s, abs=1e-9)
    # Never more than max_lag_s before the arrival
    stamp_ms += 4
    arrival = stamp_ms * 1e-3 + offset_s + 0.5
    assert clock.valid_at(stamp_ms, arrival) == pytest.approx(arrival - 0.1)
    # No stamp (0) or a stamp going back (the sender restarted): dated by the arrival
    assert clock.valid_at(0, 123.0) == 123.0
    assert clock.valid_at(5000, 200.0) == 200.0  # silent longer than the window: starts anew
    assert clock.valid_at(10, 200.004) == 200.004  # back in time: history dropped
