"""The navigator's modes in lockstep through the Simulator facade: geofence breach actions
(GF_ACTION hold, land, terminate; GF_MAX_HOR_DIST / GF_MAX_VER_DIST), a return that stays at
RTL_DESCEND_ALT (RTL_LAND_DELAY -1), DO_JUMP repeats, a mission started on the ground without a
take-off item (PX4's implicit take-off), and the 6-DOF waypoint's attitude in ENU/FLU."""

from __future__ import annotations

import math

import numpy as np
import pytest
from voliro_core.mavlink import frames
from voliro_core.model import VehicleModel
from voliro_core.so3 import quat_from_euler_zyx, quat_to_rot, rotation_angle_rad
from voliro_sim.flight import FlightMode, Simulator
from voliro_sim.flight.navigator import NavCommand, NavItem

MODEL = VehicleModel.default()
NAN3 = np.full(3, math.nan)


def flying(alt_m: float = 1.5) -> Simulator:
    sim = Simulator(MODEL, seed=3)
    sim.run_for(0.05)
    assert sim.arm().accepted and sim.takeoff(alt_m).accepted
    sim.run_for(4.0)
    assert sim.mode == FlightMode.HOLD
    return sim


def run_until(sim: Simulator, pred: object, timeout_s: float) -> None:
    assert callable(pred)
    for _ in range(round(timeout_s / 0.1)):
        if pred():
            return
        sim.run_for(0.1)
    raise AssertionError(f"not within {timeout_s} s of simulated time")


def texts(sim: Simulator) -> str:
    return " | ".join(t for _, t in sim.pop_status_texts())


@pytest.mark.parametrize(("action", "mode"), [(2, FlightMode.HOLD), (5, FlightMode.LAND)])
def test_geofence_horizontal_limit_breach_holds_or_lands(action: int, mode: FlightMode) -> None:
    sim = flying()
    assert sim.params.set("GF_MAX_HOR_DIST", 2.0) is None
    assert sim.params.set("GF_ACTION", action) is None
    assert sim.goto([6.0, 0.0, 1.5]).accepted
    said: list[str] = []
    run_until(sim, lambda: said.append(texts(sim)) or "Geofence breached" in " ".join(said),
              20.0)
    assert "Geofence breached: more than 2 m from home" in " ".join(said)
    sim.run_for(3.0)
    assert sim.mode == mode and sim.fsw.nav.goto is None
    assert sim.estimate.position_m[0] < 3.0  # stopped near the fence, not at the target


def test_geofence_vertical_limit_terminates_the_flight() -> None:
    sim = flying()
    assert sim.params.set("GF_MAX_VER_DIST", 2.0) is None
    assert sim.params.set("GF_ACTION", 4) is None
    assert sim.goto([0.0, 0.0, 4.0]).accepted
    run_until(sim, lambda: not sim.armed, 20.0)
    assert "flight termination" in texts(sim)


def test_return_with_land_delay_minus_one_stays_at_descend_altitude() -> None:
    sim = flying(2.0)
    for name, value in (("RTL_RETURN_ALT", 3.0), ("RTL_DESCEND_ALT", 2.5),
                        ("RTL_LAND_DELAY", -1.0)):
        assert sim.params.set(name, value) is None
    assert sim.goto([3.0, 1.0, 2.0]).accepted
    sim.run_for(6.0)
    assert sim.return_to_launch().accepted
    run_until(sim, lambda: np.linalg.norm(sim.estimate.position_m - [0, 0, 2.5]) < 0.05, 30.0)
    sim.run_for(5.0)
    assert sim.mode == FlightMode.RTL and sim.armed
    assert sim.estimate.position_m[2] == pytest.approx(2.5, abs=0.05)


def test_mission_on_the_ground_takes_off_first_and_do_jump_repeats() -> None:
    sim = Simulator(MODEL, seed=4)
    sim.run_for(0.05)
    wp = NavItem(NavCommand.WAYPOINT, np.array([1.0, 0.0, 2.0]), acceptance_m=0.2)
    back = NavItem(NavCommand.WAYPOINT, np.array([0.0, 0.0, 2.0]), acceptance_m=0.2)
    jump = NavItem(NavCommand.DO_JUMP, NAN3, jump_to=0, repeat=1)
    sim.load_mission([wp, back, jump, NavItem(NavCommand.LAND, NAN3)])
    assert sim.arm().accepted and sim.set_mode(FlightMode.MISSION).accepted
    sim.run_for(1.0)
    assert sim.estimate.position_m[2] > 0.1  # climbing to MIS_TAKEOFF_ALT first
    seen: list[int] = []

    def _landed() -> bool:
        p = sim.mission_progress()
        if not seen or seen[-1] != p.current:
            seen.append(p.current)
        return not sim.armed

    run_until(sim, _landed, 60.0)
    # The jump (instant, item 2) flew 0-1 once more, then the land item and the end.
    assert seen == [0, 1, 0, 1, 3, 4]
    assert sim.mission_progress().finished


def test_six_dof_waypoint_attitude_is_the_mavlink_euler_angles_in_enu_flu() -> None:
    sim = flying()
    roll, pitch, yaw_ned = math.radians(12.0), math.radians(-7.0), math.radians(30.0)
    # The MAVLink layer's conversion (mission.py): roll, -pitch, pi/2 - yaw.
    item = NavItem(NavCommand.WAYPOINT_6DOF, np.array([0.0, 0.0, 1.5]),
                   yaw_rad=math.pi / 2 - yaw_ned, roll_rad=roll, pitch_rad=-pitch)
    sim.load_mission([item])
    assert sim.set_mode(FlightMode.MISSION).accepted
    sim.run_for(6.0)
    q_ned_frd = frames.quat_enu_flu_to_ned_frd(sim.estimate.quat_wxyz)
    want = frames.quat_enu_flu_to_ned_frd(
        quat_from_euler_zyx(roll, -pitch, math.pi / 2 - yaw_ned))
    expected_ned = quat_from_euler_zyx(roll, pitch, yaw_ned)  # FRD Euler in NED
    assert rotation_angle_rad(quat_to_rot(np.array(want)), quat_to_rot(expected_ned)) < 1e-9
    assert rotation_angle_rad(quat_to_rot(np.array(q_ned_frd)), quat_to_rot(expected_ned)) < 0.01


def test_return_started_at_cruise_speed_brakes_smoothly_and_lands_at_home() -> None:
    sim = flying()
    for name, value in (("RTL_RETURN_ALT", 2.0), ("RTL_DESCEND_ALT", 2.0)):
        assert sim.params.set(name, value) is None
    assert sim.goto([12.0, 0.0, 1.5]).accepted
    sim.run_for(2.5)  # mid-leg, near MPC_XY_CRUISE
    assert np.linalg.norm(sim.estimate.velocity_m_s) > 2.0
    assert sim.return_to_launch().accepted
    jumps = []
    last = sim.fsw.status.setpoint
    assert last is not None
    while sim.armed and sim.time_s < 60.0:
        sim.step_control_period()
        sp = sim.fsw.status.setpoint
        if sp is not None and not sim.fsw.auto.landing:  # (the descent starts at its speed)
            jumps.append(float(np.linalg.norm(sp.velocity_m_s - last.velocity_m_s)))
            last = sp
    assert not sim.armed and not sim.snapshot().crashed
    assert np.linalg.norm(sim.estimate.position_m[:2]) < 0.05
    # No velocity step: at most MPC_ACC_HOR-ish per 4 ms control period (3 m/s^2 -> 0.012).
    assert max(jumps) < 0.05


def test_mission_of_instant_items_in_the_air_holds_where_it_is() -> None:
    sim = flying()
    sim.load_mission([NavItem(NavCommand.DO_CHANGE_SPEED, NAN3, speed_m_s=2.0)])
    assert sim.set_mode(FlightMode.MISSION).accepted
    sim.run_for(2.0)
    assert sim.mission_progress().finished and sim.armed
    assert sim.estimate.position_m == pytest.approx([0.0, 0.0, 1.5], abs=0.02)
