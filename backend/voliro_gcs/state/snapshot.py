"""The typed view of the vehicle state: ``build_snapshot`` turns a ``VehicleStateTracker``'s
numbers into the ``VehicleState`` (pydantic) the API, the WebSocket and the 3D view read, with
the derived values (``state.derived``: power, efficiency), the tracking error, Euler angles,
what the vehicle does not report (``not_reported``) and what is stale. Built on demand, at the
rate someone reads it, never at the message rate; reads only, never writes the tracker.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from voliro_core.mavlink import frames
from voliro_core.model import N_ARMS, N_ROTORS
from voliro_core.so3 import quat_angle_rad, quat_to_euler_zyx

from voliro_gcs.state import decode
from voliro_gcs.state.derived import efficiency, rotor_power_w, total_power_w
from voliro_gcs.state.models import (
    ArmState,
    BatteryState,
    GlobalPositionState,
    LinkInfo,
    RotorState,
    SetpointState,
    TrackingState,
    VehicleState,
    WrenchState,
)

if TYPE_CHECKING:
    from voliro_gcs.state.tracker import VehicleStateTracker

# The latest vehicle messages in every state frame (the rest: GET /api/messages?since=).
FRAME_MESSAGES = 5


def build_snapshot(tr: VehicleStateTracker, now_s: float | None) -> VehicleState:
    """The typed view of ``tr`` now (its lock held by the caller); ``now_s`` monotonic seconds
    for the heartbeat's age."""
    missing: list[str] = []

    def check(name: str, value: object) -> None:
        if value is None:
            missing.append(name)

    hb_age = None
    if now_s is not None and tr.last_heartbeat_monotonic_s is not None:
        hb_age = max(0.0, now_s - tr.last_heartbeat_monotonic_s)
    power = rotor_power_w(tr)
    rotors = [
        RotorState(
            index=j + 1,
            rpm=tr.rotor_rpm[j],
            voltage_v=tr.rotor_voltage_v[j],
            current_a=tr.rotor_current_a[j],
            power_w=power[j],
        )
        for j in range(N_ROTORS)
    ]
    arms = [
        ArmState(index=i + 1, tilt_cmd_rad=tr.tilt_cmd_rad[i], tilt_meas_rad=tr.tilt_meas_rad[i])
        for i in range(N_ARMS)
    ]
    for field, values in (
        ("rotors.rpm", tr.rotor_rpm),
        ("rotors.voltage_v", tr.rotor_voltage_v),
        ("rotors.current_a", tr.rotor_current_a),
        ("rotors.power_w", power),
        ("arms.tilt_cmd_rad", tr.tilt_cmd_rad),
        ("arms.tilt_meas_rad", tr.tilt_meas_rad),
    ):
        if any(v is None for v in values):
            missing.append(field)
    for name, value in (
        ("mode", tr.mode),
        ("landed", tr.landed),
        ("position_m", tr.position_m),
        ("velocity_m_s", tr.velocity_m_s),
        ("quat_wxyz", tr.quat_wxyz),
        ("angular_velocity_rad_s", tr.angular_velocity_rad_s),
        ("battery.voltage_v", tr.battery_voltage_v),
        ("battery.current_a", tr.battery_current_a),
        ("battery.remaining", tr.battery_remaining),
        ("battery.energy_used_j", tr.battery_energy_used_j),
    ):
        check(name, value)
    total_power = total_power_w(tr)
    check("total_power_w", total_power)
    setpoint = None
    if tr.sp_position_m is not None and tr.sp_quat_wxyz is not None:
        setpoint = SetpointState(
            position_m=list(tr.sp_position_m),
            quat_wxyz=list(tr.sp_quat_wxyz),
            velocity_m_s=list(tr.sp_velocity_m_s or (0.0, 0.0, 0.0)),
        )
    check("setpoint", setpoint)
    wrench = None
    if tr.wrench_desired_b is not None and tr.wrench_achieved_b is not None:
        wrench = WrenchState(
            desired_b=list(tr.wrench_desired_b), achieved_b=list(tr.wrench_achieved_b)
        )
    check("wrench", wrench)
    eff = efficiency(tr)
    if eff is None or eff.eta_p is None:
        missing.append("efficiency.eta_p")
    if eff is None or eff.eta_f is None:
        missing.append("efficiency.eta_f")
    tracking = None
    if setpoint is not None and tr.position_m is not None and tr.quat_wxyz is not None:
        tracking = TrackingState(
            pos_err_m=math.dist(tr.position_m, setpoint.position_m),
            att_err_deg=math.degrees(quat_angle_rad(tr.quat_wxyz, setpoint.quat_wxyz)),
        )
    check("tracking", tracking)
    return VehicleState(
        time_s=tr.boot_time_ms / 1000.0,
        boot_time_ms=tr.boot_time_ms,
        link=LinkInfo(
            state=tr.link_state,
            url=tr.link_url,
            last_heartbeat_s=hb_age,
            autopilot=tr.autopilot,
        ),
        mode=tr.mode,
        armed=tr.armed,
        landed=tr.landed,
        position_m=list(tr.position_m) if tr.position_m else None,
        velocity_m_s=list(tr.velocity_m_s) if tr.velocity_m_s else None,
        global_position=global_position_state(tr),
        quat_wxyz=list(tr.quat_wxyz) if tr.quat_wxyz else None,
        euler_deg=[math.degrees(a) for a in quat_to_euler_zyx(tr.quat_wxyz)]
        if tr.quat_wxyz
        else None,
        angular_velocity_rad_s=list(tr.angular_velocity_rad_s)
        if tr.angular_velocity_rad_s
        else None,
        battery=BatteryState(
            voltage_v=tr.battery_voltage_v,
            current_a=tr.battery_current_a,
            remaining=tr.battery_remaining,
            energy_used_j=tr.battery_energy_used_j,
        ),
        rotors=rotors,
        arms=arms,
        total_power_w=total_power,
        setpoint=setpoint,
        wrench=wrench,
        efficiency=eff,
        tracking=tracking,
        recording=tr.recording.model_copy(),
        executor=tr.executor.model_copy(),
        not_reported=missing,
        stale=sorted({f for k in tr.stale_streams for f in decode.STALE_FIELDS[k]}),
        rejected_messages=dict(tr.rejected_messages),
        armed_since_unix_s=tr.clock.armed_at_unix_s,
        flight_time_s=tr.clock.flight_time_s(tr.boot_time_ms),
        clock=tr.clock.state(),
        messages_seq=tr.messages.latest_seq,
        messages=tr.messages.since(0, limit=FRAME_MESSAGES),
    )


def global_position_state(tr: VehicleStateTracker) -> GlobalPositionState | None:
    """The GNSS position, with east/north of home once HOME_POSITION is known."""
    gp, home = tr.global_position, tr.home
    if gp is None:
        return None
    state = GlobalPositionState(lat_deg=gp.lat_deg, lon_deg=gp.lon_deg, alt_amsl_m=gp.alt_amsl_m)
    if home is not None:
        north, east, _ = frames.global_to_local_ned(
            gp.lat_deg, gp.lon_deg, gp.alt_amsl_m,
            home.lat_deg, home.lon_deg, home.alt_amsl_m,
        )  # fmt: skip
        state.home_lat_deg, state.home_lon_deg = home.lat_deg, home.lon_deg
        state.home_alt_amsl_m = home.alt_amsl_m
        state.east_m, state.north_m = east, north
    return state
